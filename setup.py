"""ament_python package `hct_rov`: `colcon build --paths . msg_defs` on a ROS 2 Jazzy install."""

import os
import site
import sysconfig
from glob import glob
from pathlib import Path

from pybind11.setup_helpers import ParallelCompile, Pybind11Extension, build_ext
from setuptools import find_packages, setup

PACKAGE = 'hct_rov'

# Node executables: `ros2 run hct_rov <name>`. The launcher's node table
# (hct_rov_control/launcher.py) and launch/hct_rov.launch.py refer to these names.
NODES = {
    'allocator_node': 'hct_rov_control.nodes.allocator_node:main',
    'trajectory_node': 'hct_rov_control.nodes.trajectory_node:main',
    'estimator_node': 'hct_rov_control.nodes.estimator_node:main',
    'mock_hardware_node': 'hct_rov_sim.mock_hardware_node:main',
    'recorder_node': 'hct_rov_control.nodes.recorder_node:main',
    # estimator_node, allocator_node and trajectory_node in one process (ROS 2 composition).
    'control_container': 'hct_rov_control.nodes.control_container:main',
}


def native_include_dirs() -> list[str]:
    """Eigen, pinocchio and proxsuite headers for the compiled core (header-only use: nothing
    is linked): HCT_ROV_INCLUDE_DIRS (os.pathsep-separated) first, then the prefix that the pip
    wheels (cmeel) of this Python install into, then a ROS 2 install's and the system's
    (ros-$ROS_DISTRO-pinocchio, ros-$ROS_DISTRO-proxsuite, libeigen3-dev)."""
    dirs = [d for d in os.environ.get('HCT_ROV_INCLUDE_DIRS', '').split(os.pathsep) if d]
    sites = [sysconfig.get_paths()['purelib'], *site.getsitepackages(), site.getusersitepackages()]
    cmeel = [Path(s) / 'cmeel.prefix' / 'include' for s in dict.fromkeys(sites)]
    ros = Path('/opt/ros') / os.environ.get('ROS_DISTRO', 'jazzy') / 'include'
    for candidate in (*cmeel, *(c / 'eigen3' for c in cmeel), ros, Path('/usr/include/eigen3')):
        if candidate.is_dir():
            dirs.append(str(candidate))
    return dirs


#: header -> where to get it, for the error when it is missing.
NATIVE_HEADERS = {
    'Eigen/Dense': 'pip install cmeel-eigen, or apt install libeigen3-dev',
    'pinocchio/spatial.hpp': 'pip install pin, or apt install ros-$ROS_DISTRO-pinocchio',
    'proxsuite/proxqp/dense/dense.hpp': 'pip install proxsuite, or apt install ros-$ROS_DISTRO-proxsuite',
}


class BuildNative(build_ext):
    """pybind11's build_ext, after checking that every header the core includes is found."""

    def run(self) -> None:
        dirs = [d for ext in self.extensions for d in ext.include_dirs]
        missing = [f'{h} ({how})' for h, how in NATIVE_HEADERS.items()
                   if not any((Path(d) / h).is_file() for d in dirs)]
        if missing:
            raise SystemExit('hct_rov: the compiled core needs headers not found in '
                             f'{dirs or "any include directory"}: ' + '; '.join(missing) +
                             '. Or point HCT_ROV_INCLUDE_DIRS at them.')
        super().run()


# The translation units compile in parallel (HCT_ROV_BUILD_JOBS, default: every core).
ParallelCompile('HCT_ROV_BUILD_JOBS', default=0).install()

NATIVE = Pybind11Extension(
    'hct_rov_control._native',
    sources=sorted(glob('hct_rov_control/native/*.cpp')),
    depends=glob('hct_rov_control/native/*.hpp'),
    include_dirs=native_include_dirs(),
    cxx_std=17,
    extra_compile_args=['-O3'],
)
# The simulated hardware's inner step (it shares the wrench matrix of the control core).
NATIVE_SIM = Pybind11Extension(
    'hct_rov_sim._native',
    sources=sorted(glob('hct_rov_sim/native/*.cpp')),
    depends=glob('hct_rov_sim/native/*.hpp') + glob('hct_rov_control/native/kinematics.hpp') +
    glob('hct_rov_control/native/arrays.hpp'),
    include_dirs=['hct_rov_control/native', *native_include_dirs()],
    cxx_std=17,
    extra_compile_args=['-O3'],
)

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['hct_rov_control', 'hct_rov_control.*',
                                    'hct_rov_sim', 'hct_rov_sim.*']),
    package_data={'hct_rov_control': ['parameters.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')
         + glob('config/*.rviz') + glob('config/*.json')),
        (f'share/{PACKAGE}/config/missions', glob('config/missions/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    ext_modules=[NATIVE, NATIVE_SIM],
    cmdclass={'build_ext': BuildNative},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='hct_rov maintainers',
    maintainer_email='hct-rov@example.org',
    description='Hybrid cable-thruster ROV: planning, QP allocation, estimation, mock hardware.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hct-rov = hct_rov_control.cli:main',
            *(f'{name} = {target}' for name, target in NODES.items()),
        ],
    },
)

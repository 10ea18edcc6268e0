"""ament_python package `hct_rov`: `colcon build --paths . msg_defs` on a ROS 2 Jazzy install."""

import os
import sysconfig
from glob import glob
from pathlib import Path

from pybind11.setup_helpers import ParallelCompile, Pybind11Extension, build_ext
from setuptools import find_packages, setup

PACKAGE = 'hct_rov'

# Node executables: `ros2 run hct_rov <name>`. The launcher's node table
# (hct_rov_control/launcher/nodes.py) and launch/hct_rov.launch.py refer to these names.
NODES = {
    'allocator_node': 'hct_rov_control.nodes.allocator_node:main',
    'trajectory_node': 'hct_rov_control.nodes.trajectory_node:main',
    'estimator_node': 'hct_rov_control.nodes.estimator_node:main',
    'mock_hardware_node': 'hct_rov_sim.mock_hardware_node:main',
    'recorder_node': 'hct_rov_control.nodes.recorder_node:main',
}



def native_include_dirs() -> list[str]:
    """Eigen, pinocchio and proxsuite headers for the compiled core: HCT_ROV_INCLUDE_DIRS
    (os.pathsep-separated) first, then the pip wheels' (cmeel) prefix of this Python, then a
    ROS 2 install's and the system's (ros-$ROS_DISTRO-pinocchio, -proxsuite, libeigen3-dev)."""
    dirs = [d for d in os.environ.get('HCT_ROV_INCLUDE_DIRS', '').split(os.pathsep) if d]
    cmeel = Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix' / 'include'
    ros = Path('/opt/ros') / os.environ.get('ROS_DISTRO', 'jazzy') / 'include'
    for candidate in (cmeel, cmeel / 'eigen3', ros, Path('/usr/include/eigen3')):
        if candidate.is_dir():
            dirs.append(str(candidate))
    return dirs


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

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['hct_rov_control', 'hct_rov_control.*',
                                    'hct_rov_sim', 'hct_rov_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/missions', glob('config/missions/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    ext_modules=[NATIVE],
    cmdclass={'build_ext': build_ext},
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

"""ament_python package `hct_rov`: `colcon build --paths . msg_defs` on a ROS 2 Jazzy install."""

from glob import glob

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
    install_requires=['setuptools'],
    zip_safe=True,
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

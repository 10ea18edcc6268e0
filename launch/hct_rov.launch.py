"""ros2 launch hct_rov hct_rov.launch.py [use_mock_hardware:=true] [params_file:=...]
[namespace:=/hct_rov] [mission_file:=...] [use_sim_time:=false] [compose:=false] [rviz:=false]

rviz:=true starts RViz 2 with the shipped view (config/hct_rov.rviz) where rviz2 is
installed, and says so where it is not.

compose:=true runs estimator_node, allocator_node and trajectory_node in one process
(control_container): the same nodes and topics, a fraction of the CPU and latency.

The node table is hct_rov_control.launcher.NODES, the one `hct-rov launch` uses.
"""

import os

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from hct_rov_control.launcher import (COMPOSED, CONTAINER, NODES, composed_parameters,
                                      node_parameters)


def _nodes(context):
    config = LaunchConfiguration('params_file').perform(context)
    mock = LaunchConfiguration('use_mock_hardware').perform(context).lower() == 'true'
    mission = LaunchConfiguration('mission_file').perform(context) or None
    sim_time = LaunchConfiguration('use_sim_time').perform(context).lower() == 'true'
    namespace = LaunchConfiguration('namespace').perform(context)
    compose = LaunchConfiguration('compose').perform(context).lower() == 'true'
    specs = [spec for spec in NODES if (mock or not spec.mock_hardware)
             and not (compose and spec.executable in COMPOSED)] + ([CONTAINER] if compose else [])
    nodes = [Node(package='hct_rov', executable=spec.executable, namespace=namespace,
                  parameters=[config, node_parameters(spec, mission, sim_time, specs)],
                  output='screen',
                  respawn=True, respawn_delay=1.0) for spec in specs if spec is not CONTAINER]
    if compose:
        shared = composed_parameters({spec.executable: node_parameters(spec, mission, sim_time)
                                      for spec in NODES if spec.executable in COMPOSED})
        nodes.append(Node(package='hct_rov', executable=CONTAINER.executable,
                          namespace=namespace, parameters=[config, shared], output='screen',
                          respawn=True, respawn_delay=1.0))
    return nodes


def _rviz(context):
    if LaunchConfiguration('rviz').perform(context).lower() != 'true':
        return []
    view = os.path.join(get_package_share_directory('hct_rov'), 'config', 'hct_rov.rviz')
    try:
        get_package_share_directory('rviz2')
    except PackageNotFoundError:
        return [LogInfo(msg=f'rviz:=true, but rviz2 is not installed: open {view} in RViz 2 '
                            'where it is')]
    return [Node(package='rviz2', executable='rviz2', arguments=['-d', view], output='log')]


def generate_launch_description():
    share = get_package_share_directory('hct_rov')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, 'config', 'lirmm_pool.yaml')),
        DeclareLaunchArgument('use_mock_hardware', default_value='true'),
        DeclareLaunchArgument('mission_file', default_value=''),
        DeclareLaunchArgument('use_sim_time', default_value='false'),
        DeclareLaunchArgument('namespace', default_value='/hct_rov'),
        DeclareLaunchArgument('compose', default_value='false'),
        DeclareLaunchArgument('rviz', default_value='false'),
        OpaqueFunction(function=_nodes),
        OpaqueFunction(function=_rviz),
    ])

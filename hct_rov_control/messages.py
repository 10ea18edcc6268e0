"""Reading the suite's messages into the model's order (no rclpy).

Duck-typed: the same functions read rclpy's messages in the nodes and a bag reader's in
`hct-rov replay`, so that both compute on the same numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hct_rov_control.exceptions import ModelError

FloatArray = np.ndarray

#: The node graph's topics (relative to its namespace, or absolute) and their types: what a
#: recorder subscribes to before the nodes start, so that a bag holds a run from its first
#: message (`hct-rov replay` needs the estimator's first inputs).
GRAPH_TOPICS: dict[str, str] = {
    'winches/encoders': 'sensor_msgs/msg/JointState',
    'winches/load_cells': 'sensor_msgs/msg/JointState',
    'imu': 'sensor_msgs/msg/Imu',
    'pressure': 'sensor_msgs/msg/FluidPressure',
    'thrusters/state': 'sensor_msgs/msg/JointState',
    'thrusters/command': 'hct_rov_msgs/msg/ThrusterCommand',
    'winches/command': 'hct_rov_msgs/msg/WinchCommand',
    'reference': 'hct_rov_msgs/msg/TrajectorySetpoint',
    'payload': 'std_msgs/msg/Float64',
    'estimated_pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    'odom': 'nav_msgs/msg/Odometry',
    'allocation': 'hct_rov_msgs/msg/AllocationResult',
    'wrench_command': 'geometry_msgs/msg/WrenchStamped',
    'ground_truth': 'nav_msgs/msg/Odometry',
    'ground_truth/actuators': 'sensor_msgs/msg/JointState',
    '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}


def absolute_topic(topic: str, namespace: str) -> str:
    return topic if topic.startswith('/') else f'{namespace.rstrip("/")}/{topic}'


def by_name(msg, field: str, names: Sequence[str], topic: str) -> FloatArray:
    """`field` of a JointState (`name`) or a ThrusterCommand (`names`) in the model's order.

    Raises:
        ModelError: the message's names are not the model's, or `field` does not have one value
            per name (names the topic).
    """
    order = list(msg.name) if hasattr(msg, 'name') else list(msg.names)
    values = list(getattr(msg, field))
    if sorted(order) != sorted(names) or len(values) != len(names):
        raise ModelError(topic, order, f'expected {field} for {list(names)}')
    return np.array([values[order.index(n)] for n in names], dtype=float)

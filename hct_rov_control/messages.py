"""Reading the suite's messages into the model's order (no rclpy).

Duck-typed: the same functions read rclpy's messages in the nodes and a bag reader's in
`hct-rov replay`, so that both compute on the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from hct_rov_control.dynamics import max_lift_kg
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import rotation_from_quaternion

FloatArray = np.ndarray

#: The tilt beyond which an IMU attitude is no reading of this vehicle [rad]: hung by its top
#: from its cables, it cannot turn past its side (a valid quaternion at roll pi was taken for
#: the attitude, and the estimate diverged).
MAX_PLAUSIBLE_TILT = math.pi / 2
#: How far above the water's surface, or below the pool floor (the world's z = 0), a pressure
#: may put its sensor [m] (0 Pa read as 11.3 m high, and the estimate diverged).
PRESSURE_HEIGHT_MARGIN = 2.0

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
    'filter_state': 'hct_rov_msgs/msg/FilterState',
    'allocation': 'hct_rov_msgs/msg/AllocationResult',
    'payload_estimate': 'hct_rov_msgs/msg/PayloadEstimate',
    'wrench_command': 'geometry_msgs/msg/WrenchStamped',
    'ground_truth': 'nav_msgs/msg/Odometry',
    'ground_truth/actuators': 'sensor_msgs/msg/JointState',
    'robot_description': 'std_msgs/msg/String',
    '/tf': 'tf2_msgs/msg/TFMessage',
    '/tf_static': 'tf2_msgs/msg/TFMessage',
    '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}


#: The graph's latched topics (reliable, transient local: published once, kept for late
#: joiners): a recorder subscribes to them alike, or it misses what went out before it
#: matched (rosbag2 adapts to the offered QoS the same way).
LATCHED_TOPICS = ('robot_description', '/tf_static')


def is_latched(topic: str) -> bool:
    """Whether an absolute `topic` is one of LATCHED_TOPICS (in any namespace)."""
    return any(topic == name or topic.endswith('/' + name) for name in LATCHED_TOPICS)


def absolute_topic(topic: str, namespace: str) -> str:
    return topic if topic.startswith('/') else f'{namespace.rstrip("/")}/{topic}'


def by_name(msg, field: str, names: Sequence[str], topic: str) -> FloatArray:
    """`field` of a JointState (`name`) or a ThrusterCommand (`names`) in the model's order.

    Raises:
        ModelError: the message's names are not the model's, or `field` does not have one value
            per name (names the topic).
    """
    order = list(msg.name) if hasattr(msg, 'name') else list(msg.names)
    values = getattr(msg, field)
    if len(values) == len(names) and order == list(names):  # the usual case: the model's order
        return np.array(values, dtype=float)
    values = list(values)
    if sorted(order) != sorted(names) or len(values) != len(names):
        raise ModelError(topic, order, f'expected {field} for {list(names)}')
    return np.array([values[order.index(n)] for n in names], dtype=float)


#: topic -> the StateEstimator channel its messages feed (estimator_node, `hct-rov replay`).
STATE_CHANNELS = {'thrusters/command': 'thrusts', 'winches/command': 'released',
                  'reference': 'payload', 'payload_estimate': 'weighed_payload',
                  'winches/encoders': 'encoders',
                  'winches/load_cells': 'load_cells', 'imu': 'imu', 'pressure': 'depth'}
#: The channels whose message may say nothing (a plan without a payload, a bad mass).
PAYLOAD_CHANNELS = ('payload', 'weighed_payload')
_MODE_SLACK = 3  # hct_rov_msgs/WinchCommand.MODE_SLACK


def payload_fraction(reference) -> float:
    """The plan's share [0, 1] of its object at the gripper a TrajectorySetpoint carries, or -1
    (no payload events)."""
    f = reference.payload_fraction
    return float(f) if math.isfinite(f) and 0.0 <= f <= 1.0 else -1.0


def payload_rates(reference) -> tuple[float, float]:
    """The plan's payload ramp rates a TrajectorySetpoint carries [kg/s, 1/s] (0 when not
    finite, or absent: a bag recorded before the fields existed)."""
    rates = (getattr(reference, 'payload_kg_rate', 0.0),
             getattr(reference, 'payload_fraction_rate', 0.0))
    kg, fraction = (float(v) if math.isfinite(v) else 0.0 for v in rates)
    return kg, fraction


def planned_payload(reference) -> float | None:
    """The plan's mass in water [kg] a TrajectorySetpoint carries, or None (it has none)."""
    kg = reference.payload_kg
    return float(kg) if math.isfinite(kg) and kg >= 0 else None


def implausible_attitude(R: FloatArray) -> str:
    """Why the rotation oRb is no attitude of this vehicle (tilted beyond
    MAX_PLAUSIBLE_TILT), or ''."""
    tilt = math.acos(max(-1.0, min(1.0, float(R[2, 2]))))
    if tilt <= MAX_PLAUSIBLE_TILT:
        return ''
    return (f'imu: an attitude tilted {math.degrees(tilt):.0f} deg, beyond the '
            f'{math.degrees(MAX_PLAUSIBLE_TILT):.0f} deg a hung vehicle can reach: implausible')


def plausible_height(model, pressure: float) -> float:
    """The height [m] of an absolute `pressure` [Pa] (NaN stays NaN: the estimator leaves it
    out).

    Raises:
        ValueError: the height is more than PRESSURE_HEIGHT_MARGIN above the surface or below
            the floor.
    """
    height = model.water.height(pressure)
    top = model.water.surface_height + PRESSURE_HEIGHT_MARGIN
    if math.isfinite(height) and not -PRESSURE_HEIGHT_MARGIN <= height <= top:
        raise ValueError(f'pressure: {pressure:g} Pa puts the sensor at z = {height:.2f} m, '
                         f'outside the pool ({-PRESSURE_HEIGHT_MARGIN:g} to {top:g} m): '
                         'implausible')
    return height


def state_input(model, topic: str, msg) -> Any:
    """The value a message of `topic` gives its StateEstimator channel (`STATE_CHANNELS`):
    lengths [m], tensions [N], oRb (None: no rotation), the height of a pressure [m], thrusts
    [N], the cables commanded slack, the plan's or the weighed payload [kg] (None: none).

    Raises:
        ModelError: the message's names are not the model's (names the topic).
        ValueError: an implausible IMU attitude, pressure or payload estimate
            (`implausible_attitude`, `plausible_height`, `max_lift_kg`): the caller drops the
            sample.
    """
    cables, thrusters = model.cables.names, model.thrusters.names
    if topic == 'winches/encoders':
        return by_name(msg, 'position', cables, topic)
    if topic == 'winches/load_cells':
        return by_name(msg, 'effort', cables, topic)
    if topic == 'imu':
        q = msg.orientation
        R = rotation_from_quaternion(q.x, q.y, q.z, q.w)
        reason = '' if R is None else implausible_attitude(R)
        if reason:
            raise ValueError(reason)
        if R is None or msg.angular_velocity_covariance[0] < 0:  # REP 145: -1 = no rate
            return R
        w = msg.angular_velocity
        return R, np.array([w.x, w.y, w.z])
    if topic == 'pressure':
        return plausible_height(model, msg.fluid_pressure)
    if topic == 'thrusters/command':
        return by_name(msg, 'force', thrusters, topic)
    if topic == 'winches/command':
        return by_name(msg, 'mode', cables, topic) == _MODE_SLACK
    if topic == 'reference':
        return planned_payload(msg)
    if topic == 'payload_estimate':
        kg = msg.mass_in_water
        if not (math.isfinite(kg) and kg >= 0):
            return None
        lift = max_lift_kg(model)
        if kg > lift:
            raise ValueError(f'payload_estimate: {kg:g} kg, beyond the {lift:.0f} kg every '
                             'actuator could lift pulling straight up: implausible')
        return float(kg)
    raise ModelError('topic', topic, 'no estimator input; expected one of '
                     + ', '.join(STATE_CHANNELS))


def fill_filter_state(msg, checkpoint) -> None:
    """Write a `state.FilterCheckpoint` into a hct_rov_msgs/FilterState (estimator_node)."""
    # float64 arrays of the fields' sizes go in as they are (lists are checked value by value).
    msg.bias = np.array(checkpoint.bias, dtype=float)
    msg.covariance = np.array(checkpoint.covariance, dtype=float)
    msg.kinetostatic_pose = np.array(checkpoint.measured_pose, dtype=float)


def filter_checkpoint(msg):
    """The `state.FilterCheckpoint` a hct_rov_msgs/FilterState carries (`hct-rov replay`).

    Raises:
        ModelError: a field of the wrong size or not finite (names the field).
    """
    from hct_rov_control.state import FilterCheckpoint
    parts = {}
    for field, size in (('bias', 6), ('covariance', 54), ('kinetostatic_pose', 6)):
        value = np.asarray(getattr(msg, field), dtype=float)
        if value.shape != (size,) or not np.all(np.isfinite(value)):
            raise ModelError(f'filter_state.{field}', value.tolist(),
                             f'expected {size} finite numbers')
        parts[field] = value
    return FilterCheckpoint(parts['bias'], parts['covariance'], parts['kinetostatic_pose'])

"""What every hct_rov node shares: parameter declaration, message conversions, diagnostics.

Nodes stay thin: they declare parameters here, hand the values to the core, and convert
between ROS messages and numpy arrays with the functions below.
"""

from __future__ import annotations

import array
import os
import signal
import sys
from pathlib import Path
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, Twist, Wrench
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hct_rov_control.arrays import Vector
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.nodes import callback_cpu, stop
from hct_rov_control.rosenv import die_with_parent
from hct_rov_control.kinematics import quaternion_from_rotation, se3_from_pose_message
from hct_rov_control.parameter_ranges import range_of
from hct_rov_control.model import (MODEL_PARAMETERS, HctRovModel, default_config_path,
                                   model_from_parameters)

FloatArray = np.ndarray

#: The nodes' subscriptions: reliable, the last 10 kept (a node that falls behind works on
#: its latest inputs, not on a backlog).
INPUT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: How many samples the nodes' publishers keep for resending in simulated time. A subscriber
#: that stalls (a recorder on a loaded machine) overflows its shared-memory queue within a
#: fraction of a second; DDS then resends what it missed from the writer's history, so that
#: history is what a stall may last: 10 s at 100 Hz. With 10 kept, the bag of two lockstep
#: graphs at once on two cores missed 0.35 s of every topic.
PUBLISH_HISTORY = 1000
#: ... and on the wall clock, where a resent sample is a stale one: with PUBLISH_HISTORY there,
#: `hct-rov check-driver` under two CPU hogs measured sample ages of 87-166 ms at p99 (5-32 ms
#: with 10), and a control node would act on them alike.
WALL_CLOCK_HISTORY = 10


def output_qos(simulated_time: bool) -> QoSProfile:
    """The nodes' publishers: reliable, keeping PUBLISH_HISTORY samples for resending in
    simulated time (lockstep: nothing is late, and a bag must miss nothing), and
    WALL_CLOCK_HISTORY on the wall clock (fresh data first)."""
    return QoSProfile(depth=PUBLISH_HISTORY if simulated_time else WALL_CLOCK_HISTORY,
                      reliability=ReliabilityPolicy.RELIABLE)


def listened(publisher: Publisher) -> bool:
    """Whether anyone subscribes to `publisher` now. Telemetry that nothing in the control
    chain reads (the allocation, the commanded wrench, the ground truth, the markers, the
    filter's checkpoints, the periodic diagnostics) is neither built nor sent without a
    subscriber: on these volatile topics a subscriber that joins later gets the next message,
    as it would anyway, while each message built and sent to nobody cost its node 0.1-0.3 ms
    (2 us for this question). Never for TRANSIENT_LOCAL topics, whose history is for late
    joiners."""
    return publisher.get_subscription_count() > 0


def reporting(publisher: Publisher, level: bytes, tick: int, every: int) -> bool:
    """Whether a node's status at its `tick`-th step goes to /diagnostics on `publisher`: a
    warning or an error at once, OK at every `every`-th step, and only to a listener."""
    return (level != OK or tick % every == 0) and listened(publisher)


#: What a recorder subscribes with: every sample kept until taken, so that the resent backlog
#: of a stall is not overwritten before the recorder has written it.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: A latched topic's (messages.LATCHED_TOPICS): what was published before the recorder joined.
LATCHED_RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A latched publisher's (robot_state_publisher's and tf2's static broadcaster's): published
#: once, the last message kept for whoever joins later.
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def log_at(node: Node, level: bytes, message: str) -> None:
    """Log `message` at the severity of a diagnostic `level` (a bytes constant: b'\\x00' is
    truthy, so `if level` would take OK for a warning). One call site per severity: rclpy
    raises when one site changes severity between calls."""
    if level == OK:
        node.get_logger().info(message)
    elif level == WARN:
        node.get_logger().warning(message)
    else:
        node.get_logger().error(message)


# -- parameters ------------------------------------------------------------------------------


def _ros_value(value: Any) -> Any:
    # ROS parameters are typed: YAML ints in float lists must become floats.
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) \
                and any(isinstance(v, float) for v in value):
            return [float(v) for v in value]
        return list(value)
    return value


def declare(node: Node, name: str, default: Any, description: str, *,
            read_only: bool = False, dynamic_typing: bool = False,
            bounds: tuple[float, float] | None = None) -> Any:
    """Declare one parameter with a default and a description; return its value. A scalar
    number has a range, `bounds` [low, high] or its entry in `parameter_ranges.RANGES`:
    `ros2 param describe` shows it, and rclpy refuses a value outside it (at start, from the
    file, too).

    Raises:
        ModelError: a scalar number with no range (a parameter added without one).
    """
    number = isinstance(default, (int, float)) and not isinstance(default, bool)
    if bounds is None and number:
        bounds = range_of(name)
        if bounds is None:
            raise ModelError(name, default, 'a number declared without a range: add one to '
                             'hct_rov_control/parameter_ranges.py')
    floats, ints = [], []
    if bounds is not None and isinstance(default, int) and not isinstance(default, bool):
        ints = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=0)]
    elif bounds is not None:
        floats = [FloatingPointRange(from_value=float(bounds[0]), to_value=float(bounds[1]),
                                     step=0.0)]
    descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                     dynamic_typing=dynamic_typing,
                                     floating_point_range=floats, integer_range=ints)
    return node.declare_parameter(name, _ros_value(default), descriptor).value


def declare_model(node: Node) -> HctRovModel:
    """Declare the shared model (read-only, no defaults) and validate it with the rules of
    `hct-rov model`: a model key missing from the parameters file is refused by name, never
    filled in from the bundled LIRMM file (the optional ones take the loader's defaults).

    Raises:
        ModelError: naming the first bad parameter; the node must not start half-configured.
    """
    values = {}
    for spec in MODEL_PARAMETERS:
        bounds = range_of(spec.name)
        descriptor = ParameterDescriptor(
            description=spec.description, read_only=True, dynamic_typing=True,
            floating_point_range=[] if bounds is None else [
                FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)])
        value = node.declare_parameter(spec.name, None, descriptor).value
        if value is not None:
            values[spec.name] = value
    try:
        return model_from_parameters(values)
    except ModelError as exc:
        if exc.reason == 'missing':
            raise ModelError(exc.parameter, None, 'missing from the parameters: pass the shared '
                             f'model with --ros-args --params-file (e.g. '
                             f'{default_config_path()})') from None
        raise


def parameter_values(node: Node, prefix: str) -> dict[str, Any]:
    """Every declared parameter under `prefix.` as {dotted name: value}."""
    return {f'{prefix}.{k}': v.value for k, v in  # type: ignore[union-attr]
            node.get_parameters_by_prefix(prefix).items()}


def all_parameters(node: Node) -> dict[str, Any]:
    """Every declared parameter of `node` as {name: value}."""
    names = node.list_parameters([], 0).names
    return {p.name: p.value for p in node.get_parameters(names)}


def refuse_unknown_parameters(node: Node) -> None:
    """Refuse a parameter given to `node` (by a file or `-p`) that no node of the suite
    declares: rclpy would ignore it without a word.

    Raises:
        ModelError: naming it and the nearest known one (parameter_schema).
    """
    from hct_rov_control import parameter_schema

    # (rclpy keeps the overrides its context gave the node here, Humble to Jazzy.)
    given = getattr(node, '_parameter_overrides', {})
    parameter_schema.check({name: p.value for name, p in given.items()},
                           where='the parameters given to ' + node.get_name())


def validated_update(node: Node, apply: Callable[[Mapping[str, Any]], Callable[[], None]]
                     ) -> None:
    """Install parameter callbacks: `apply(new values)` validates and returns a commit step.

    The change is rejected with the error's text (naming the parameter and value) when `apply`
    raises HctRovError or ValueError, and nothing changes; otherwise the commit step runs after
    the parameters are set.
    """
    pending: list[Callable[[], None]] = []

    def on_set(params: list[Parameter]) -> SetParametersResult:
        merged = all_parameters(node)
        merged.update({p.name: p.value for p in params})
        try:
            pending.append(apply(merged))
        except (HctRovError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def on_post_set(_params: list[Parameter]) -> None:
        while pending:
            pending.pop(0)()

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(on_post_set)


def die_with_launcher() -> None:
    """Started by `hct-rov launch`: get SIGINT when the launcher dies, however it dies (SIGKILL
    included), so that no node outlives it and keeps talking on its domain. Linux only; done
    here rather than in a preexec_fn, which is unsafe in the threaded launcher."""
    launcher = os.environ.get('HCT_ROV_LAUNCHER_PID')
    if not launcher:
        return
    if not die_with_parent(signal.SIGINT):
        return
    if os.getppid() != int(launcher):  # it died before the prctl took hold
        raise SystemExit('the launcher that started this node is gone: not starting')


#: HCT_ROV_EXECUTOR: "events" (rclpy's EventsExecutor), "single" (SingleThreadedExecutor) or
#: "auto" (the default: events).
EXECUTORS = ('auto', 'events', 'single')


def _executor(single: type):
    """The executor the nodes spin on: rclpy's EventsExecutor, on the wall clock and under
    use_sim_time alike. Measured with `hct-rov bench graph` at 100 Hz on the wall clock, the
    graph's CPU fell from 98 % to 77 % of one core and the sensor-to-command latency from 4.9
    to 4.0 ms (p50); in lockstep, one short mission through the graph (estimator included)
    took 28 s instead of 41 s of wall time and half the CPU, with the same summary to the last
    digit. The SingleThreadedExecutor's wait set is rebuilt in Python for every callback: the
    recorder, with a subscription per topic, spent three quarters of its time there."""
    choice = os.environ.get('HCT_ROV_EXECUTOR', 'auto')
    if choice not in EXECUTORS:
        raise ModelError('HCT_ROV_EXECUTOR', choice, 'expected one of ' + ', '.join(EXECUTORS))
    if choice in ('auto', 'events'):
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return single()


def run(node_class: Callable[[], Node] | Sequence[Callable[[], Node]],
        args: list[str] | None = None) -> None:
    """The console-script body of every node: spin until Ctrl-C or shutdown, then clean up.

    `node_class`: one node, or several in one process on one executor (control_container).

    SIGINT and SIGTERM only ask the spin loop to stop: it stops between two callbacks, never
    inside one. (With rclpy's own handler the signal shut the context down, or raised
    KeyboardInterrupt, wherever the node was: measured, "publisher's context is invalid" from a
    timer, "Unable to convert call argument" from take_message, and "Exception ignored in
    Future.__del__" from a task half-built when the interrupt hit.)

    A configuration error (a `ModelError`, or a parameter of the wrong type) is logged with the
    parameter's name and ends the process with exit code 2: no node runs half-configured.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from hct_rov_control.exceptions import GoalRejected

    classes = list(node_class) if isinstance(node_class, Sequence) else [node_class]

    def name_of(cls) -> str:
        return getattr(cls, 'NODE_NAME', getattr(cls, '__name__', 'node'))

    def process_name() -> str:
        return nodes[0].get_name() if len(nodes) == 1 else 'control_container'

    die_with_launcher()
    stop.catch_stop_signals()  # again: main() may be called without the module's early catch
    if stop.requested():
        return  # asked to stop during the imports: nothing to start, nothing to clean up
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's own error: a params file it cannot parse
        print(f'[FATAL] [{name_of(classes[0])}]: configuration error: the ROS arguments were '
              f'refused: {str(exc).strip().splitlines()[0]}', file=sys.stderr)
        raise SystemExit(2) from None
    nodes: list[Node] = []
    starting = classes[0]
    accounting = None
    if os.environ.get(callback_cpu.ENV):  # a directory: each callback's CPU, written at exit
        accounting = callback_cpu.CallbackCpu(Path(os.environ[callback_cpu.ENV]))
    try:
        for starting in classes:
            nodes.append(starting())
            refuse_unknown_parameters(nodes[-1])
        executor = _executor(SingleThreadedExecutor)
        for node in nodes:
            executor.add_node(node)
        profile = os.environ.get('HCT_ROV_PROFILE')  # a directory: cProfile each process there
        if profile:
            import cProfile
            profiler = cProfile.Profile()
            profiler.enable()
        try:
            # A node ends itself with rclpy.try_shutdown() (trajectory_node after its mission).
            while not stop.requested() and rclpy.ok():
                executor.spin_once(timeout_sec=0.05)
        finally:
            if profile:
                profiler.disable()
                Path(profile).mkdir(parents=True, exist_ok=True)
                profiler.dump_stats(str(Path(profile) / f'{process_name()}.prof'))
    except (KeyboardInterrupt, ExternalShutdownException):
        # Stopping. A second Ctrl-C must not break the cleanup half-way: a terminal's reaches
        # every process of the group, and ros2 launch then forwards its own (measured: a
        # KeyboardInterrupt inside destroy_node(), a traceback and exit code -2).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ModelError, GoalRejected, InvalidParameterTypeException,
            InvalidParameterValueException) as exc:
        rclpy.logging.get_logger(name_of(starting)).fatal(f'configuration error: {exc}')
        raise SystemExit(2) from None
    except Exception:
        if rclpy.ok():
            raise
        # SIGINT shut the context down while the executor was inside a callback, which then
        # fails on it (measured under ros2 launch: "Unable to convert call argument" from
        # take_message, exit code 1). That is a stop, not a crash.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if accounting is not None and nodes:
            accounting.write(process_name())
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()


# -- conversions -----------------------------------------------------------------------------


def float64s(values: Vector) -> array.array:
    """`values` as the array.array('d') a float64[] message field holds, the very doubles:
    assigned as it is, where a list is checked value by value and then converted."""
    return array.array('d', np.ascontiguousarray(values, dtype=float).tobytes())


def pose_msg_to_se3(msg: Pose) -> pin.SE3:
    """oMb from a geometry_msgs/Pose (the quaternion is normalised)."""
    return se3_from_pose_message(msg)


def se3_to_pose_msg(oMb: pin.SE3, msg: Pose | None = None) -> Pose:
    msg = msg or Pose()
    t = oMb.translation
    msg.position.x, msg.position.y, msg.position.z = float(t[0]), float(t[1]), float(t[2])
    q = msg.orientation
    q.x, q.y, q.z, q.w = quaternion_from_rotation(oMb.rotation)
    return msg


def twist_to_array(msg: Twist) -> FloatArray:
    return np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                     msg.angular.x, msg.angular.y, msg.angular.z])


def array_to_twist(v: Vector, msg: Any | None = None) -> Any:
    """Fill a Twist or Accel (same field names) from [linear; angular]."""
    msg = msg if msg is not None else Twist()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(x) for x in v[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(x) for x in v[3:6])
    return msg


def array_to_wrench(w: Vector, msg: Wrench | None = None) -> Wrench:
    msg = msg or Wrench()
    msg.force.x, msg.force.y, msg.force.z = (float(x) for x in w[:3])
    msg.torque.x, msg.torque.y, msg.torque.z = (float(x) for x in w[3:6])
    return msg


class StartGate:
    """A start that waits, on the steady clock, until nothing is missing for `hold` [s] on end,
    or at most `limit` [s] from `since`: the mock's first step (the graph can hear it) and a
    lockstep recorder's /clock (it hears the graph)."""

    def __init__(self, hold: float, limit: float, since: float) -> None:
        self.hold, self.limit, self.since = hold, limit, since
        self._complete_since: float | None = None

    def poll(self, missing: Sequence[str], now: float) -> bool | None:
        """True: nothing was missing for `hold`; False: `limit` passed first (start anyway,
        naming `missing`); None: wait on."""
        if missing:
            self._complete_since = None
        elif self._complete_since is None:
            self._complete_since = now
        if self._complete_since is not None and now - self._complete_since >= self.hold:
            return True
        return None if now - self.since <= self.limit else False


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time as integer nanoseconds, what rclpy's `Time.from_msg` gives,
    without building a Time (a few microseconds a message on the hot path)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_msg(ns: int) -> TimeMsg:
    """The builtin_interfaces/Time of `ns` >= 0 [ns], what rclpy's `Time(nanoseconds=ns).to_msg()`
    gives, without building a Time.

    Raises:
        ValueError: ns < 0 (no stamp).
    """
    if ns < 0:
        raise ValueError(f'stamp: {ns} ns is before the epoch')
    sec, nanosec = divmod(ns, 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


#: How far ahead of a node's wall clock a sample may be stamped [s]. The graph's machines are
#: synchronised within 1 ms (docs/hardware.md); a stamp further ahead is not the sample's time,
#: and adopting it would make every genuine sample after it look old.
FUTURE_TOLERANCE = 0.1


def future_tolerance(node: Node) -> float | None:
    """FUTURE_TOLERANCE on the wall clock, None with use_sim_time (for StampGuard)."""
    return None if node.get_parameter('use_sim_time').value else FUTURE_TOLERANCE


class StampGuard:
    """Drops messages stamped before the last accepted one of their topic, and (with
    `future_tolerance` [s], on the wall clock) those stamped further ahead of the node's clock.

    A stray old sample (a replayed bag, a confused driver) must not pass for news. When such
    samples keep coming for twice `timeout` [s] of node time, the sender has restarted its
    clock: its new timeline is accepted from then on. Twice, so that a node whose inputs time
    out after `timeout` has held safely before it follows the new clock. A sample from the
    future is never a new timeline: one such `odom` was adopted, and the allocator flew on it
    for a second while it dropped the genuine estimates. (With use_sim_time a step's samples
    come before its /clock, and there is no future check.)
    """

    def __init__(self, timeout: float, future_tolerance: float | None = None) -> None:
        self.timeout = timeout
        self.future_tolerance = future_tolerance
        self._last: dict[str, int] = {}        # last accepted header stamp per topic [ns]
        self._refused_since: dict[str, int] = {}  # node time of the first refused one [ns]

    def check(self, topic: str, msg, now_ns: int) -> str:
        """'' when `msg` may be taken; else why it is dropped (for the log and /diagnostics).
        A message taken is `accept`ed: one dropped after this (malformed, implausible) leaves
        the topic's timeline as it was."""
        header = getattr(msg, 'header', None)
        if header is None:
            return ''
        stamp = stamp_ns(header.stamp)
        if self.future_tolerance is not None and stamp - now_ns > self.future_tolerance * 1e9:
            return (f'{topic}: stamped {(stamp - now_ns) * 1e-9:.3f} s ahead of this node\'s '
                    f'clock (beyond {self.future_tolerance:g} s); sample dropped')
        last = self._last.get(topic)
        if last is None or stamp >= last or \
                now_ns - self._refused_since.setdefault(topic, now_ns) > 2.0 * self.timeout * 1e9:
            return ''
        return (f'{topic}: stamp went back from {last * 1e-9:.3f} s to {stamp * 1e-9:.3f} s; '
                'sample dropped')

    def accept(self, topic: str, msg) -> None:
        """`msg` passed `check` and was taken: its stamp is now the topic's latest."""
        header = getattr(msg, 'header', None)
        if header is not None:
            self._last[topic] = stamp_ns(header.stamp)
            self._refused_since.pop(topic, None)


#: The actuators' command topics: one commander each (the allocator, or a driver check).
COMMAND_TOPICS = ('thrusters/command', 'winches/command')
#: How often a node looks at who publishes the topics it acts on [s, steady clock].
GRAPH_WATCH_PERIOD = 0.5


def publishers_of(node: Node, topic: str) -> list[str]:
    """The nodes that publish `topic` (resolved in `node`'s namespace), by fully qualified
    name, each once: a respawned node whose dead predecessor lingers in the graph until its
    lease runs out is still one commander. A publisher whose node is not known yet (DDS
    finds an endpoint before the name that goes with it) is left for the next look."""
    found = {f'{i.node_namespace.rstrip("/")}/{i.node_name}'
             for i in node.get_publishers_info_by_topic(node.resolve_topic_name(topic))
             if i.node_name != '_NODE_NAME_UNKNOWN_'}
    return sorted(found)


def second_commanders(node: Node, own: str | None = None) -> str:
    """'' when each command topic has one commander at most (besides `own`, the fully
    qualified name of the node that commands them); else which topic has whom."""
    said = []
    for topic in COMMAND_TOPICS:
        names = publishers_of(node, topic)
        others = [n for n in names if n != own]
        if (own is None and len(names) > 1) or (own is not None and others):
            said.append(f'{topic} is published by {", ".join(names)}')
    return '; '.join(said)


# -- diagnostics -----------------------------------------------------------------------------


def diagnostic(node: Node, level: bytes, message: str,
               values: Mapping[str, Any] | None = None) -> DiagnosticArray:
    """A one-status DiagnosticArray named after the node."""
    status = DiagnosticStatus(level=level, name=node.get_fully_qualified_name(),
                              message=message, hardware_id='hct_rov')
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    out = DiagnosticArray()
    out.header.stamp = node.get_clock().now().to_msg()
    out.status = [status]
    return out

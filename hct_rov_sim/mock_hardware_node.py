"""mock_hardware_node: the simulated vehicle, winches and T200s behind the hardware topics.

Subscribes: winches/command (hct_rov_msgs/WinchCommand), thrusters/command
            (hct_rov_msgs/ThrusterCommand), payload (std_msgs/Float64, mass in water [kg]:
            attaches or detaches the object at the gripper), gripper/release (std_msgs/Bool:
            true opens the gripper; the object stays where it was let go).
Publishes:  winches/encoders (sensor_msgs/JointState, position = paid-out length [m]),
            winches/load_cells (sensor_msgs/JointState, effort = tension [N]), imu
            (sensor_msgs/Imu), pressure (sensor_msgs/FluidPressure: absolute [Pa], at the body
            origin; environment.* turns it into a height),
            thrusters/state (sensor_msgs/JointState, effort = the force each ESC reports [N]),
            ground_truth (nav_msgs/Odometry, evaluation only), ground_truth/actuators
            (sensor_msgs/JointState, effort = the true tension [N] of each cable and force [N]
            of each thruster, evaluation only), /tf (pool -> base_link_truth, the truth,
            evaluation only), markers, /diagnostics; with `publish_clock`,
            /clock; with `publish_positioning`, estimated_pose and odom from the truth (a
            perfect external positioning system: motion capture, USBL) for graphs without
            estimator_node.

Time: by default the plant follows the node clock (wall time, or /clock with use_sim_time).
With `publish_clock` this node is the clock, as Gazebo is: it advances simulated time one
sensor period at a time, and only once both command topics have answered the last period
(lockstep), so the control loop runs at its nominal rate however loaded the machine is, and
as fast as the graph can go (or at most `real_time_factor` times real time).

Until the first command, or when commands stop for `command_timeout`, the winches hold and
the thrusters stay at zero. With `sim_duration` > 0 the node exits (code 0) when the simulated
time reaches it, which ends a launch that waits for the simulation.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'mock_hardware_node')

import math
import time

import numpy as np
import pinocchio as pin
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import FluidPressure, Imu, JointState
from std_msgs.msg import Bool, Float64
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from hct_rov_control.exceptions import ModelError
from hct_rov_control.messages import payload_fraction
from hct_rov_control.model import (default_config_path, positive_parameter,
                                   read_parameters_file)
from hct_rov_control.dynamics import max_lift_kg
from hct_rov_control.kinematics import quaternion_from_rotation
from hct_rov_control.nodes.common import (ERROR, GRAPH_WATCH_PERIOD, INPUT_QOS, OK, WARN,
                                          StartGate, array_to_twist, declare, declare_model,
                                          diagnostic, float64s, listened, output_qos, run,
                                          se3_to_pose_msg, second_commanders, stamp_msg,
                                          stamp_ns)
from hct_rov_control.nodes.frames import TF_QOS, fill_transform
from hct_rov_control.nodes.markers import actuator_markers
from hct_rov_msgs.msg import ThrusterCommand, TrajectorySetpoint, WinchCommand
from hct_rov_sim.faults import Fault
from hct_rov_sim.hardware import SimulatedHardware
from hct_rov_sim.truth import PREFIX as TRUTH_PREFIX
from hct_rov_sim.truth import Truth

#: At most this much simulated time per timer callback [s]: a stalled process catches up by
#: skipping, not by a burst of thousands of steps.
MAX_CATCH_UP = 0.1

#: What the clock can wait for (with publish_clock), and the message type of each.
LOCKSTEP_TYPES = {'thrusters/command': ThrusterCommand, 'winches/command': WinchCommand,
                  'reference': TrajectorySetpoint, 'estimated_pose': PoseWithCovarianceStamped,
                  'odom': Odometry}
LOCKSTEP_DEFAULT = ('thrusters/command', 'winches/command')
#: With publish_clock, how often the mock looks for the graph before its first step [s], and
#: how long the graph must have been there (the nodes' subscriptions, made just before their
#: publishers, are then matched too) [s, wall time].
START_POLL, START_MATCH = 0.02, 0.2
#: How long the first step waits for the graph at most, and then (with `clock_subscribers`)
#: for its answers [s, wall time].
START_LIMIT = 10.0
#: How long a step waits unanswered before its /clock goes out again [s, wall time]. rclpy
#: follows /clock best effort, one deep: a node that missed the tick (a loaded machine, its
#: reader not yet matched) would never answer it. The same time again changes nothing for a
#: node that had it (its timers fire when the time passes their due, once).
CLOCK_REPEAT = 0.5


class MockHardwareNode(Node):

    NODE_NAME = 'mock_hardware_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.model = declare_model(self)
        defaults = read_parameters_file(default_config_path())
        sim = {name: declare(self, name, value, f'Simulation parameter (docs/simulation.md); '
                             f'default {value!r}.', read_only=True, dynamic_typing=True)
               for name, value in defaults.items() if name.startswith('sim.')}
        # The world where it differs from the model ('' : as the model): hct_rov_sim.truth.
        sim.update({TRUTH_PREFIX + key: declare(
            self, TRUTH_PREFIX + key, '', f'The simulated world\'s {key} where it differs from '
            'the model (docs/simulation.md); "" for the model\'s.',
            read_only=True, dynamic_typing=True) for key in Truth.keys()})
        self.publish_rate = declare(self, 'publish_rate', 100.0, 'Sensor publication rate [Hz]; '
                                    'with publish_clock, the simulated-time step.', read_only=True)
        self.command_timeout = declare(self, 'command_timeout', 0.5, 'Commands older than this '
                                       'make the hardware hold [s].', read_only=True)
        self.command_max_age = declare(self, 'command_max_age', 0.1, 'A command answering a '
                                       'sample older than this on arrival (by its '
                                       'sample_stamp) is ignored [s]; a hold (sample_stamp 0) '
                                       'never is.', read_only=True)
        pose = declare(self, 'initial_pose', self.model.home.tolist(), 'Start pose [x, y, z, '
                       'roll, pitch, yaw] [m, rad].', read_only=True)
        self.publish_clock = declare(self, 'publish_clock', False, 'Be the /clock source, in '
                                     'lockstep with the commands (the other nodes then run with '
                                     'use_sim_time).', read_only=True)
        self.real_time_factor = declare(self, 'real_time_factor', 0.0, 'With publish_clock: at '
                                        'most this many simulated seconds per wall second; 0 for '
                                        'as fast as the graph answers.', read_only=True)
        self.lockstep_timeout = declare(self, 'lockstep_timeout', 0.25, 'With publish_clock: '
                                        'step anyway when the commands have not answered the '
                                        'last step within this wall time [s].', read_only=True)
        self.clock_subscribers = declare(
            self, 'clock_subscribers', 0, 'With publish_clock: the first step waits (at most '
            f'{START_LIMIT:g} s of wall time) until /clock has this many subscriptions, so that '
            'every node, a recorder included, hears the run from its first step (the launcher '
            'counts its nodes, and a recorder twice: it records /clock once it hears the graph); '
            '0 to wait only for a publisher of every lockstep topic.',
            read_only=True)
        self.sim_duration = declare(self, 'sim_duration', 0.0, 'Exit (code 0) once the '
                                    'simulated time reaches this [s]; 0 for never.',
                                    read_only=True)
        self.lockstep_topics = declare(self, 'lockstep_topics', list(LOCKSTEP_DEFAULT),
                                       'With publish_clock: the topics whose latest header stamp '
                                       'must reach the current step before the next one; any of '
                                       + ', '.join(LOCKSTEP_TYPES) + '.', read_only=True)
        unknown = [t for t in self.lockstep_topics if t not in LOCKSTEP_TYPES]
        if unknown or not self.lockstep_topics:
            raise ModelError('lockstep_topics', self.lockstep_topics,
                             'expected a non-empty list of ' + ', '.join(LOCKSTEP_TYPES))
        fault_specs = [f for f in declare(
            self, 'faults', [''], 'Faults to inject, KIND:INDEX@T (docs/faults.md), T from '
            'the mission start that reference.time_from_start gives; [""] for none.',
            read_only=True) if f]
        self.pending_faults = sorted((Fault.parse(f, self.model) for f in fault_specs),
                                     key=lambda f: f.t)
        self.mission_start: float | None = None
        self.publish_positioning = declare(self, 'publish_positioning', False, 'Also publish '
                                           'the true pose as estimated_pose and odom (a perfect '
                                           'external positioning system).', read_only=True)
        for name, value, low in (('publish_rate', self.publish_rate, 0.0),
                                 ('command_timeout', self.command_timeout, 0.0),
                                 ('command_max_age', self.command_max_age, 0.0),
                                 ('lockstep_timeout', self.lockstep_timeout, 0.0)):
            if not (isinstance(value, float) and math.isfinite(value) and value > low):
                raise ModelError(name, value, 'expected a finite number > 0')
        if not (isinstance(self.clock_subscribers, int) and self.clock_subscribers >= 0):
            raise ModelError('clock_subscribers', self.clock_subscribers,
                             'expected a count >= 0')
        for name, value in (('real_time_factor', self.real_time_factor),
                            ('sim_duration', self.sim_duration)):
            if not (isinstance(value, float) and math.isfinite(value) and value >= 0):
                raise ModelError(name, value, 'expected a finite number >= 0')
        if len(pose) != 6 or not all(math.isfinite(v) for v in pose):
            raise ModelError('initial_pose', pose, 'expected 6 finite numbers')
        # The plant's step: stiff cables (EA 1.2 MN over a few metres) need 1 ms or less.
        self.dt = positive_parameter(sim, 'sim.dt', 1e-3)
        self.steps_per_period = int(round(1.0 / (self.publish_rate * self.dt)))
        if self.publish_clock and (self.steps_per_period < 1 or abs(
                self.steps_per_period * self.dt * self.publish_rate - 1.0) > 1e-9):
            raise ModelError('publish_rate', self.publish_rate, f'with publish_clock the sensor '
                             f'period must be a whole number of sim.dt = {self.dt:g} s steps')
        # Start at rest: cables just taut (no tension to unbalance the neutral vehicle).
        self.hw = SimulatedHardware(self.model, sim, np.asarray(pose, dtype=float),
                                    np.zeros(self.model.m))
        self.hw.safe_state()
        self._diverged = False

        self.create_subscription(WinchCommand, 'winches/command', self._on_winches, INPUT_QOS)
        self.create_subscription(ThrusterCommand, 'thrusters/command', self._on_thrusters,
                                 INPUT_QOS)
        self._max_lift_kg = max_lift_kg(self.model)
        self.create_subscription(Float64, 'payload', self._on_payload, INPUT_QOS)
        self.create_subscription(Bool, 'gripper/release', self._on_release, INPUT_QOS)
        out = output_qos(self.publish_clock)
        self.pub_encoders = self.create_publisher(JointState, 'winches/encoders', out)
        self.pub_load_cells = self.create_publisher(JointState, 'winches/load_cells', out)
        self.pub_imu = self.create_publisher(Imu, 'imu', out)
        self.pub_pressure = self.create_publisher(FluidPressure, 'pressure', out)
        self.pub_truth = self.create_publisher(Odometry, 'ground_truth', out)
        self.pub_actuators = self.create_publisher(JointState, 'ground_truth/actuators', out)
        self.pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._tf_msg = TFMessage(transforms=[TransformStamped(child_frame_id='base_link_truth')])
        self._tf_msg.transforms[0].header.frame_id = self.model.frame_id
        self.pub_esc = self.create_publisher(JointState, 'thrusters/state', out)
        self.create_subscription(TrajectorySetpoint, 'reference', self._on_reference, INPUT_QOS)
        if self.publish_positioning:
            self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, 'estimated_pose', out)
            self.pub_odom = self.create_publisher(Odometry, 'odom', out)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', 10)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', out)
        # One message per sensor topic, refilled at each tick (publishing copies it): building
        # five a tick cost the mock about 0.1 ms.
        cables = list(self.model.cables.names)
        self._encoders_msg, self._load_cells_msg = JointState(name=cables), JointState(name=cables)
        self._esc_msg = JointState(name=list(self.model.thrusters.names))
        self._imu_msg, self._pressure_msg = Imu(), FluidPressure()
        self._imu_msg.header.frame_id = self._pressure_msg.header.frame_id = 'base_link'
        self._imu_msg.linear_acceleration_covariance[0] = -1.0  # not provided
        self._last_time: float | None = None
        self._pending = 0.0
        self._last_command: dict[str, float | None] = {'winches': None, 'thrusters': None}
        self._holding_reason = 'no command received yet'
        self._commanders = ''  #: which command topic has two commanders, and who ('' none)
        self.create_timer(GRAPH_WATCH_PERIOD, self._watch_commanders,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._ticks = 0
        if self.publish_clock:
            # The first step is one period in, not 0: a node's timers on the ROS clock were
            # made at time 0 (before any /clock) and tick one period later, so that is the
            # first step the reference, and the commands that wait for it, can answer. (From
            # 0, the first step was never answered and cost `lockstep_timeout`; worse, the
            # allocator answered the estimate of 0 with the reference of the next step, which
            # `hct-rov replay` cannot pair, once the recorder heard the run from its start.)
            self._sim_ns = int(round(1e9 / self.publish_rate))
            self._answered_ns = {topic: -1 for topic in self.lockstep_topics}
            self._positioning_due = False
            for topic in self.lockstep_topics:
                if topic not in ('winches/command', 'thrusters/command', 'reference'):
                    self.create_subscription(LOCKSTEP_TYPES[topic], topic,
                                             self._stamped(topic), INPUT_QOS)
            self._late_steps = 0
            self._step_wall = time.monotonic()
            self._wall0 = self._clock_wall = self._step_wall
            self.pub_clock = self.create_publisher(ClockMsg, '/clock', out)
            # The steady timer paces real_time_factor and steps when the commands are late.
            period = 1.0 / (self.publish_rate * self.real_time_factor) if \
                self.real_time_factor > 0 else self.lockstep_timeout / 5
            self.create_timer(period, self._clock_timer,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._started = False
            self._start_gate = StartGate(
                START_MATCH, START_LIMIT if self.clock_subscribers else self.lockstep_timeout,
                self._step_wall)
            self._start_timer = self.create_timer(
                START_POLL, self._start_when_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.create_timer(1.0 / self.publish_rate, self._tick)
        self.get_logger().info(
            f'mock hardware: {self.model.m} winches, {self.model.p} T200s, plant at '
            f'{1.0 / self.dt:g} Hz' + (', publishing /clock in lockstep with the commands'
                                       if self.publish_clock else ''))

    # -- commands -----------------------------------------------------------------------------

    def _now(self) -> float:
        if self.publish_clock:
            return self._sim_ns * 1e-9
        return self.get_clock().now().nanoseconds * 1e-9

    def _too_old(self, topic: str, msg) -> bool:
        """Whether the command answers a sample older than command_max_age (said)."""
        sample = stamp_ns(msg.sample_stamp)
        if sample <= 0:
            return False  # a hold, answering no sample
        age = self._now() - sample * 1e-9
        if age <= self.command_max_age:
            return False
        self._report(WARN, f'{topic} ignored: it answers a sample {1e3 * age:.0f} ms old '
                           f'(command_max_age {1e3 * self.command_max_age:.0f} ms)')
        return True

    def _on_winches(self, msg: WinchCommand) -> None:
        order = self._order(msg.names, self.model.cables.names, 'winches/command')
        if order is None or self._too_old('winches/command', msg):
            return
        if not len(msg.mode) == len(msg.length) == len(msg.tension) == len(order):
            self._report(WARN, f'winches/command ignored: {len(order)} names but '
                               f'{len(msg.mode)} modes, {len(msg.length)} lengths and '
                               f'{len(msg.tension)} tensions')
            return
        self.hw.command_winches(np.asarray(msg.mode)[order], np.asarray(msg.length)[order],
                                np.asarray(msg.tension)[order])
        self._commanded('winches', 'winches/command', msg)

    def _on_thrusters(self, msg: ThrusterCommand) -> None:
        order = self._order(msg.names, self.model.thrusters.names, 'thrusters/command')
        if order is None or self._too_old('thrusters/command', msg):
            return
        if len(msg.force) != len(order):
            self._report(WARN, f'thrusters/command ignored: {len(order)} names but '
                               f'{len(msg.force)} forces')
            return
        self.hw.command_thrusters(np.asarray(msg.force)[order])
        self._commanded('thrusters', 'thrusters/command', msg)

    def _commanded(self, kind: str, topic: str, msg) -> None:
        self._last_command[kind] = self._now()
        if self.publish_clock and topic in self._answered_ns:
            self._stamped(topic)(msg)

    def _stamped(self, topic: str):
        def answered(msg) -> None:
            if not self._started:
                return  # stamped before any /clock: a node's time is 0 until the first one
            self._answered_ns[topic] = stamp_ns(msg.header.stamp)
            self._maybe_publish_positioning()
            if self.real_time_factor == 0 and self._answered():
                self._advance()
        return answered

    def _order(self, names, known, topic: str):
        """Indices that put the message's entries in the model's order, or None (reported)."""
        if sorted(names) != sorted(known):
            self._report(WARN, f'{topic} ignored: names {list(names)} are not {list(known)}')
            return None
        return [list(names).index(n) for n in known]

    def _on_reference(self, msg: TrajectorySetpoint) -> None:
        fraction = payload_fraction(msg)
        if fraction >= 0.0 and self.hw.truth.payload_kg is not None:
            # The world's object, on the plan's schedule, whatever mass the plan believes.
            self.hw.set_payload(fraction * self.hw.truth.payload_kg)
        elif self._payload_ok(msg.payload_kg, 'reference'):
            self.hw.set_payload(float(msg.payload_kg))  # the plan's, in step with the others
        if msg.time_from_start >= 0.0:
            self.mission_start = stamp_ns(msg.header.stamp) * 1e-9 - \
                msg.time_from_start
        if self.publish_clock and 'reference' in self._answered_ns:
            self._stamped('reference')(msg)

    def _inject_due_faults(self) -> None:
        while self.pending_faults and self.mission_start is not None and \
                self._now() - self.mission_start >= self.pending_faults[0].t - 1e-9:
            fault = self.pending_faults.pop(0)
            self.hw.inject(fault)
            text = (f'fault injected at t = {fault.t:g} s from the mission start: '
                    f'{fault.kind} {fault.target(self.model)}')
            self.get_logger().warning(text)
            self._report(WARN, text)

    def _on_release(self, msg: Bool) -> None:
        if msg.data:  # the gripper opens: the object stays where it was let go
            self.hw.release()
            self._report(WARN, 'gripper/release: the object let go of')

    def _on_payload(self, msg: Float64) -> None:
        if self._payload_ok(msg.data, 'payload'):
            self.hw.set_payload(float(msg.data))

    def _payload_ok(self, kg: float, topic: str) -> bool:
        """A mass in water this vehicle could hold at all (what every actuator lifts pulling
        straight up, `dynamics.max_lift_kg`); else the message is refused, and said: a
        stranger's 5000 kg put the world's cables at 34.8 kN."""
        if math.isfinite(kg) and 0.0 <= kg <= self._max_lift_kg:
            return True
        if kg != -1.0:  # -1: a reference without a plan's payload
            self._report(WARN, f'{topic}: payload {kg:g} kg refused: expected a mass in water '
                               f'in [0, {self._max_lift_kg:.0f}] kg, what every actuator could '
                               'lift pulling straight up')
        return False

    # -- the loop, following the node clock -----------------------------------------------------

    def _tick(self) -> None:
        now = self._now()
        if self._last_time is None or now < self._last_time:
            self._last_time = now  # first tick, or the clock jumped back (a restarted /clock)
            return
        self._watchdog(now)
        # Simulated time owed to the clock, stepped in whole plant steps.
        self._pending = min(self._pending + now - self._last_time, MAX_CATCH_UP)
        self._last_time = now
        steps = int(self._pending / self.dt + 1e-9)
        self._pending -= steps * self.dt
        self._inject_due_faults()
        self.hw.step(self.dt, steps)
        self._publish()

    # -- the loop, as the clock -----------------------------------------------------------------

    def _answered(self) -> bool:
        """Every lockstep topic has answered the current step."""
        return min(self._answered_ns.values()) >= self._sim_ns

    def _answer_limit(self) -> float:
        """How long the current step waits for its answers [s, wall time]: lockstep_timeout,
        but START_LIMIT for the first answers of a graph we know (`clock_subscribers`). The
        nodes answer their first step after their first-call costs, which a loaded machine
        stretched past 2 s (two graphs at once: the run then stepped once without its
        answers, and its results moved by a fraction of a millimetre)."""
        if self.clock_subscribers and min(self._answered_ns.values()) < 0:
            return START_LIMIT
        return self.lockstep_timeout

    def _graph_missing(self) -> list[str]:
        """What the first step still waits for: a publisher of every lockstep topic (its node
        is then up: each node makes its subscriptions before its publishers), and
        `clock_subscribers` on /clock (every node that follows the clock, an estimator or a
        recorder that answers nothing included)."""
        missing = [f'a publisher of {t}' for t in self.lockstep_topics
                   if self.count_publishers(self.resolve_topic_name(t)) == 0]
        heard = self.pub_clock.get_subscription_count()
        if heard < self.clock_subscribers:
            missing.append(f'{self.clock_subscribers} subscriptions of /clock (has {heard})')
        return missing

    def _start_when_ready(self) -> None:
        """The first step, once the graph can hear it (`_graph_missing`) for START_MATCH.

        Published at once, it went out before the other nodes were matched: they missed the
        run's first steps, and so did the bag. Without the graph it goes out after
        START_LIMIT with `clock_subscribers`, after `lockstep_timeout` without."""
        now = time.monotonic()
        missing = self._graph_missing()
        matched = self._start_gate.poll(missing, now)
        if matched is None:
            return
        if not matched:
            self.get_logger().warning(f'starting the clock after {self._start_gate.limit:g} s '
                                      'without ' + ', '.join(missing or ['the matching time']))
        self._start_timer.cancel()
        self._started = True
        self._step_wall = now
        if self.real_time_factor > 0:  # paced from here, not from the node's construction
            self._wall0 = now - self._sim_ns * 1e-9 / self.real_time_factor
        self._publish_time()

    def _clock_timer(self) -> None:
        if not self._started:
            return
        now, limit = time.monotonic(), self._answer_limit()
        late = now - self._step_wall > limit
        if not late and now - self._clock_wall > CLOCK_REPEAT and not self._answered():
            self._publish_clock()
        if self.real_time_factor > 0:
            due = self._wall0 + (self._sim_ns * 1e-9 + 1.0 / self.publish_rate) / \
                self.real_time_factor
            if time.monotonic() < due or not (late or self._answered()):
                return
        elif not late:
            return
        if late:
            self._late_steps += 1
            if self._late_steps in (1, 10, 100) or self._late_steps % 1000 == 0:
                late_topics = [t for t, ns in self._answered_ns.items() if ns < self._sim_ns]
                self.get_logger().info(
                    f'{", ".join(late_topics)} did not answer t = {self._sim_ns * 1e-9:.2f} s '
                    f'within {limit:g} s of wall time: stepping without it '
                    f'({self._late_steps} such steps so far)')
        self._advance()

    def _advance(self) -> None:
        """One sensor period of simulated time: the plant, /clock, then the sensors."""
        self._watchdog(self._now())
        self._inject_due_faults()
        self.hw.step(self.dt, self.steps_per_period)
        self._sim_ns += int(round(1e9 / self.publish_rate))
        self._step_wall = time.monotonic()
        self._publish_time()

    def _publish_time(self) -> None:
        # Sensors before the clock: a node's timer for this step then finds this step's data.
        # The positioning after it: an allocator stepping on it then has this step's clock,
        # and the reference of this step follows it.
        self._publish()
        self._publish_clock()
        self._positioning_due = self.publish_positioning
        self._maybe_publish_positioning()

    def _publish_clock(self) -> None:
        self.pub_clock.publish(ClockMsg(clock=stamp_msg(self._sim_ns)))
        self._clock_wall = time.monotonic()

    def _maybe_publish_positioning(self) -> None:
        # The perfect fix goes out once this step's reference has (when the clock waits for
        # it), as estimator_node's estimate would: the allocator then works from the pose, the
        # reference and the payload of one instant, whatever order the topics arrive in.
        if self._positioning_due and self._answered_ns.get('reference', self._sim_ns) >= self._sim_ns:
            self._positioning_due = False
            self._publish_positioning()

    def _stamp(self):
        if self.publish_clock:
            return stamp_msg(self._sim_ns)
        return self.get_clock().now().to_msg()

    def _watchdog(self, now: float) -> None:
        stale = [name for name, t in self._last_command.items()
                 if t is None or now - t > self.command_timeout]
        reason = ''
        if self._commanders:
            # Two nodes command the actuators: neither's commands are the vehicle's, and a
            # driver cannot tell them apart message by message. Hold until one is left.
            reason = f'two commanders: {self._commanders}'
        elif stale:
            reason = ('no command received yet' if all(self._last_command[n] is None for n in stale)
                      else f'{" and ".join(stale)} commands older than {self.command_timeout:g} s')
        if reason:
            self.hw.safe_state()
        if reason != self._holding_reason:
            self._holding_reason = reason
            if reason:
                self.get_logger().warning(f'holding: {reason}')
                if self._commanders:
                    self._report(ERROR, f'holding: {reason}')
            else:
                self.get_logger().info('commands flowing: following them')

    def _watch_commanders(self) -> None:
        self._commanders = second_commanders(self)

    def _publish(self) -> None:
        self._ticks += 1
        if not np.all(np.isfinite(self.hw.plant.pose)):
            # A diverged simulation publishes nothing (the suite's watchdogs then hold), and
            # says so: it never reports "running" on NaN.
            if not self._diverged:
                self._diverged = True
                text = (f'the simulation diverged at t = {self._now():.3f} s (pose '
                        f'{self.hw.plant.pose.tolist()}): no more samples; restart the mock')
                self.get_logger().error(text)
                self._report(ERROR, text)
            return
        m = self.hw.measure()
        stamp = self._stamp()
        enc = self._encoders_msg
        enc.header.stamp, enc.position = stamp, float64s(m.encoders)
        self.pub_encoders.publish(enc)
        cells = self._load_cells_msg
        cells.header.stamp, cells.effort = stamp, float64s(m.load_cells)
        self.pub_load_cells.publish(cells)
        # ESC telemetry: the force each thruster reports (the actuator monitor's evidence).
        # With the load cells, before the IMU and pressure that complete the estimator's
        # sample: the monitor's evidence of a step is out before its estimate can be.
        esc = self._esc_msg
        esc.header.stamp, esc.effort = stamp, float64s(m.true_thrusts)
        self.pub_esc.publish(esc)
        imu = self._imu_msg
        imu.header.stamp = stamp
        q = pin.Quaternion(m.imu_rotation)
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
            float(q.x), float(q.y), float(q.z), float(q.w)
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = \
            (float(v) for v in m.imu_rate)
        self.pub_imu.publish(imu)
        water = self.model.water
        pressure = self._pressure_msg
        pressure.header.stamp = stamp
        pressure.fluid_pressure = float(water.pressure(m.depth))
        pressure.variance = float((water.density * water.gravity *
                                   self.hw.sensors.s.depth_noise) ** 2)
        self.pub_pressure.publish(pressure)
        # The perfect fix is the truth: built whenever positioning is on (in lockstep it goes
        # out later, once the step's reference is in: _maybe_publish_positioning).
        if self.publish_positioning or listened(self.pub_truth):
            truth = Odometry()
            truth.header.stamp = stamp
            truth.header.frame_id = self.model.frame_id
            truth.child_frame_id = 'base_link'
            se3_to_pose_msg(m.true_pose, truth.pose.pose)
            array_to_twist(m.true_twist, truth.twist.twist)  # world axes, as the suite's twists
            self.pub_truth.publish(truth)
            self._truth = truth
        if listened(self.pub_tf):
            # The truth beside the estimate in RViz and Foxglove (`base_link` is the suite's).
            tf = self._tf_msg.transforms[0]
            tf.header.stamp = stamp
            p = m.true_pose
            fill_transform(tf, p.translation, quaternion_from_rotation(p.rotation))
            self.pub_tf.publish(self._tf_msg)
        if listened(self.pub_actuators):
            actuators = JointState(name=list(self.model.cables.names + self.model.thrusters.names),
                                   effort=float64s(np.concatenate([m.true_tensions,
                                                                   m.true_thrusts])))
            actuators.header.stamp = stamp
            self.pub_actuators.publish(actuators)
        if self.publish_positioning and not self.publish_clock:
            self._publish_positioning()
        if self._ticks % 10 == 0:
            if listened(self.pub_markers):
                out = self.hw.out_of_service
                self.pub_markers.publish(actuator_markers(
                    self.model, m.true_pose, m.true_tensions, m.true_thrusts, stamp,
                    'mock_hardware', out, 'truth' + (f'; out: {", ".join(out)}' if out else '')))
            self._report(WARN if self._holding_reason else OK,
                         f'holding: {self._holding_reason}' if self._holding_reason else 'running',
                         {'sim_time_s': f'{m.t:.2f}',
                          'max_tension_N': f'{np.max(m.true_tensions, initial=0):.1f}',
                          'payload_kg': self.hw.plant.payload.mass_in_water})
        if self.sim_duration and m.t >= self.sim_duration - 1e-9:
            self.get_logger().info(f'simulated {m.t:.2f} s (sim_duration): done')
            self.sim_duration = 0.0
            rclpy.try_shutdown(context=self.context)  # ends spin() in run(): exit code 0

    def _publish_positioning(self) -> None:
        pose = PoseWithCovarianceStamped(header=self._truth.header)
        pose.pose.pose = self._truth.pose.pose
        self.pub_odom.publish(self._truth)  # before the pose, as estimator_node does
        self.pub_pose.publish(pose)

    def _report(self, level: bytes, message: str, values: dict | None = None) -> None:
        if not listened(self.pub_diagnostics):
            return
        diag = diagnostic(self, level, message, values)
        diag.header.stamp = self._stamp()
        self.pub_diagnostics.publish(diag)


def main(args=None) -> None:
    run(MockHardwareNode, args)


if __name__ == '__main__':
    main()

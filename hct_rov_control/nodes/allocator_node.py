"""allocator_node: the control side of the pipeline (hct_rov_control.controller.Controller).

Subscribes:  winches/load_cells and thrusters/state (sensor_msgs/JointState: the actuator
             monitor's evidence), winches/encoders (the lengths a hold command carries),
             reference (hct_rov_msgs/TrajectorySetpoint), payload (std_msgs/Float64, mass in
             water [kg]), odom (nav_msgs/Odometry: the state estimate, pose and world-axes
             twist in one message, as estimator_node or any other estimator publishes it),
             imu (sensor_msgs/Imu: whether a valid orientation still comes; without one the
             cables are kept taut, hct_rov_control.supervisor).
Publishes:   thrusters/command, winches/command, allocation, wrench_command,
             payload_estimate (hct_rov_msgs/PayloadEstimate), markers, capacity,
             gripper/release (std_msgs/Bool, true once: the supervisor refused or let go of
             the object, and the gripper opens), /diagnostics.
Serves:      clear_failures (std_srvs/Trigger): the operator takes back every actuator the
             monitor declared failed, and an abandoned mission resumes.

The node converts messages to the controller's inputs and its outputs to messages; every
decision (staleness, the monitor, the law, the QP, abandon/hold, the winch modes) is the
controller's. The subscriptions are made in the order a step needs them: in a burst of
messages the executor hands over the evidence and the reference before the estimate that
triggers a step.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'allocator_node')

import math
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from hct_rov_control.allocation import Status
from hct_rov_control.capacity import LiveCapacity
from hct_rov_control.controller import (Controller, ControllerSettings, ControlOutput, Reference,
                                        controller_parameters)
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.kinematics import all_finite, rotation_from_quaternion, se3_to_pose
from hct_rov_control.messages import (by_name, payload_fraction, payload_rates, planned_payload,
                                      implausible_attitude)
from hct_rov_control.nodes.common import (ERROR, GRAPH_WATCH_PERIOD, INPUT_QOS, OK, WARN,
                                          StampGuard, all_parameters, future_tolerance,
                                          publishers_of, second_commanders,
                                          array_to_wrench, declare, declare_model, diagnostic,
                                          float64s, listened, log_at, output_qos, pose_msg_to_se3,
                                          reporting, run, stamp_msg, stamp_ns, twist_to_array,
                                          validated_update)
from hct_rov_control.nodes.markers import actuator_markers, pool_markers
from hct_rov_control.state import GATE_HORIZON, StateSettings, imu_disagrees
from hct_rov_msgs.msg import (AllocationResult, Capacity, PayloadEstimate, ThrusterCommand,
                              TrajectorySetpoint, WinchCommand)

_STATUS = {Status.OK: AllocationResult.STATUS_OK, Status.SATURATED: AllocationResult.STATUS_SATURATED,
           Status.INFEASIBLE_BEST_EFFORT: AllocationResult.STATUS_INFEASIBLE_BEST_EFFORT}
_LEVEL = {'warn': WARN, 'error': ERROR}


STEP_ON = ('arrival', 'estimate', 'timer')


#: Commands the command age percentiles on /diagnostics are taken over (10 s at 100 Hz).
COMMAND_AGE_WINDOW = 1000
#: How often the allocator looks at who publishes the command topics [s, steady clock]: five
#: times as often as a driver does (GRAPH_WATCH_PERIOD), so that the judge of the actuators
#: knows of a second commander before the driver holds against it (a driver holding while the
#: monitor judged had two thrusters taken for failed). A look costs 50 us.
COMMANDER_WATCH_PERIOD = 0.1
#: The stamps of the commands this node sent that a message heard back may carry (2 s at
#: 100 Hz): a command message heard with none of them is another node's.
OWN_COMMANDS_KEPT = 200


class AllocatorNode(Node):

    NODE_NAME = 'allocator_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.model = declare_model(self)
        rate = declare(self, 'rate', 100.0, 'Control and allocation rate [Hz].', read_only=True)
        if not (isinstance(rate, float) and math.isfinite(rate) and 0.0 < rate <= 2000.0):
            raise ModelError('rate', rate, 'expected a rate in (0, 2000] Hz')
        self.step_on = declare(self, 'step_on', 'arrival', '"arrival": allocate once per new '
                               'estimate (odom) as soon as it arrives, with the latest reference '
                               '(wall-clock: no added latency); "estimate": once per new '
                               'estimate, as soon as a reference and the sensor samples at '
                               'least as recent are in (simulated-time lockstep, with the '
                               'reference at least as fast as the estimates); "timer": at '
                               '`rate`.', read_only=True)
        if self.step_on not in STEP_ON:
            raise ModelError('step_on', self.step_on, 'expected one of ' + ', '.join(STEP_ON))
        for spec in controller_parameters(self.model):
            declare(self, spec.name, spec.default, spec.description, read_only=spec.read_only,
                    dynamic_typing=spec.dynamic_typing, bounds=spec.bounds)
        capacity_rate = declare(self, 'capacity_rate', 2.0, 'Rate of the live capacity on '
                                '`capacity` and /diagnostics [Hz]: the payload the actuators '
                                'believed healthy hold at the estimated pose; 0: off.',
                                read_only=True)
        if not (isinstance(capacity_rate, float) and 0.0 <= capacity_rate <= 100.0):
            raise ModelError('capacity_rate', capacity_rate, 'expected a rate in [0, 100] Hz')
        self._capacity_period = 1.0 / capacity_rate if capacity_rate > 0 else math.inf
        self._capacity_at = -math.inf
        self.live_capacity = LiveCapacity(self.model, declare(
            self, 'capacity.margin', [0.0] * 6, 'Disturbance box half widths [FX, FY, FZ, MX, '
            'MY, MZ] [N, N m] every corner of which the live capacity must hold.',
            read_only=True))
        self.controller = Controller(self.model, ControllerSettings.from_parameters(
            self.model, all_parameters(self)))
        self.stamps = StampGuard(self.controller.input_timeout, future_tolerance(self))
        validated_update(self, self._configure)

        self._pose_ns = self._reference_ns = self._stepped_ns = -1
        #: step_on "estimate": the latest stamp of each sensor input the step reads [ns]
        self._sensor_ns: dict[str, int] = {}
        for kind, topic, handler in (
                (JointState, 'winches/encoders', self._on_encoders),
                (JointState, 'winches/load_cells', self._on_load_cells),
                (JointState, 'thrusters/state', self._on_esc),
                (TrajectorySetpoint, 'reference', self._on_reference),
                (Float64, 'payload', self._on_payload),
                (Odometry, 'odom', self._on_estimate)):
            self.create_subscription(kind, topic, self._guarded(topic, handler), INPUT_QOS)
        #: the stamp of the last valid IMU orientation [ns] (-1: none heard)
        self._imu_ok_ns = -1
        self._imu_heard = False
        self._imu_gate = declare(self, 'estimator.imu_gate', StateSettings.imu_gate,
                                 'estimator_node\'s IMU gate [rad]: an IMU attitude the '
                                 'state (odom) cannot have reached is out here too, and the '
                                 'cables are kept taut as without an IMU.', read_only=True)
        #: the state the IMU is judged against: (oRb, world-axes rate [rad/s], stamp [ns])
        self._gate_state: tuple[np.ndarray, np.ndarray, int] | None = None
        self._imu_disagrees = False  #: the last verdict of the gate
        self.create_subscription(Imu, 'imu', self._on_imu, INPUT_QOS)
        self._simulated_time = bool(self.get_parameter('use_sim_time').value)
        #: stepping on estimates (the lockstep chain) or on a simulated clock
        self._lockstep = self.step_on == 'estimate' or self._simulated_time
        out = output_qos(self._simulated_time)
        self.pub_thrusters = self.create_publisher(ThrusterCommand, 'thrusters/command', out)
        self.pub_winches = self.create_publisher(WinchCommand, 'winches/command', out)
        # The two commands, refilled at each step (publishing copies them).
        self._thrusters_msg = ThrusterCommand(names=list(self.model.thrusters.names))
        self._thrusters_msg.header.frame_id = 'base_link'
        self._winches_msg = WinchCommand(names=list(self.model.cables.names))
        self._winches_msg.header.frame_id = self.model.frame_id
        self.pub_allocation = self.create_publisher(AllocationResult, 'allocation', out)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'wrench_command', out)
        self.pub_payload = self.create_publisher(PayloadEstimate, 'payload_estimate', out)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', 10)
        self.pub_capacity = self.create_publisher(Capacity, 'capacity', 10)
        self.pub_gripper = self.create_publisher(Bool, 'gripper/release', out)
        self._released = False  #: the release went out
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', out)
        self.create_service(Trigger, 'clear_failures', self._clear_failures)
        self._commanders = ''  #: who else commands the actuators ('' nobody)
        #: when the last other commander was seen gone, or its last command heard [ns of node
        #: time]; None: never
        self._commanders_left_ns: int | None = None
        self.create_timer(COMMANDER_WATCH_PERIOD, self._watch_commanders,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        # The command topics heard back: a stranger's command reaches the driver and this node
        # at the same instant, while the graph may name it only a watch period later.
        self._own_stamps: deque[int] = deque(maxlen=OWN_COMMANDS_KEPT)
        self._own_set: set[int] = set()
        self._stranger_said_ns = -1  #: when a stranger's command was last said [ns]
        for kind, topic in ((ThrusterCommand, 'thrusters/command'),
                            (WinchCommand, 'winches/command')):
            self.create_subscription(kind, topic, self._heard_command(topic), INPUT_QOS)
        self._last_state = ''
        self._capacity_values: dict[str, str] = {}
        #: the age of the sample each recent command answered, when it went out [ms]
        self._command_ages: deque[float] = deque(maxlen=COMMAND_AGE_WINDOW)
        self._ticks = 0
        self._period = 1.0 / rate
        self._stepped_at = -math.inf  # node time of the last step [s]
        if self.step_on == 'timer':
            self.create_timer(self._period, self._step)
        elif self.step_on == 'arrival':
            # Estimates late or gone (an estimator that cannot fix the pose after a cable
            # broke): step at `rate` on the last one, as the timer chain does, so that the
            # monitor keeps judging the telemetry and the watchdog holds after input_timeout
            # (measured before this: a 250 kg cable break found in 0.54 s, not 0.1 s).
            self.create_timer(self._period, self._step_if_late)
        else:
            # Without estimates there is nothing to answer: the watchdog still holds safely.
            self.create_timer(self.controller.input_timeout, self._hold_if_starved)
        self.get_logger().info(f'allocating {self.model.m} cables and {self.model.p} thrusters '
                               f'at {rate:g} Hz, mode {self.controller.allocator.mode.value}')

    def _configure(self, values):
        """The settings are checked here; the commit gives them to the controller and the
        new timeout to the stamp guard."""
        settings = ControllerSettings.from_parameters(self.model, values)

        def apply() -> None:
            self.controller.configure(settings)
            self.stamps.timeout = settings.input_timeout
        return apply

    # -- inputs -------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _guarded(self, topic: str, handler):
        """Drop samples stamped in the past or the future, and malformed ones (the handler
        raises), saying why; the handler gets the message and the node time it arrived at
        [ns]."""
        def receive(msg) -> None:
            now_ns = self.get_clock().now().nanoseconds
            dropped = self.stamps.check(topic, msg, now_ns)
            if dropped:
                self._report(WARN, dropped)
                return
            try:
                handler(msg, now_ns)
            except (HctRovError, ValueError) as exc:
                self._report(WARN, f'{topic}: sample dropped: {exc}')
                return
            self.stamps.accept(topic, msg)
        return receive

    @staticmethod
    def _received(now_ns: int, stamp: int) -> float:
        """When a message stamped `stamp` [ns] that arrived at now_ns counts as arrived [s]:
        now, or its stamp when the clock is behind it (in lockstep, a step's messages arrive
        before its clock tick)."""
        return max(now_ns, stamp) * 1e-9

    def _on_encoders(self, msg: JointState, now_ns: int) -> None:
        stamp = stamp_ns(msg.header.stamp)
        self.controller.receive_encoders(
            by_name(msg, 'position', self.model.cables.names, 'winches/encoders'),
            self._received(now_ns, stamp))
        self._sensor_in('winches/encoders', stamp)

    def _on_load_cells(self, msg: JointState, now_ns: int) -> None:
        # The monitor matches each sample to the commands in force at its stamp.
        stamp = stamp_ns(msg.header.stamp)
        self.controller.receive_load_cells(
            by_name(msg, 'effort', self.model.cables.names, 'winches/load_cells'),
            self._received(now_ns, stamp), stamp * 1e-9)
        self._sensor_in('winches/load_cells', stamp)

    def _on_esc(self, msg: JointState, now_ns: int) -> None:
        stamp = stamp_ns(msg.header.stamp)
        self.controller.receive_esc(
            by_name(msg, 'effort', self.model.thrusters.names, 'thrusters/state'),
            self._received(now_ns, stamp), stamp * 1e-9)
        self._sensor_in('thrusters/state', stamp)

    def _sensor_in(self, topic: str, stamp: int) -> None:
        if self.step_on == 'estimate':
            self._sensor_ns[topic] = stamp
            self._step_on_inputs()

    def _clear_failures(self, request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        response.success, response.message = self.controller.clear_failures()
        self.get_logger().warning(f'clear_failures: {response.message}')
        self.pub_diagnostics.publish(diagnostic(self, WARN, f'clear_failures: {response.message}'))
        return response

    def _on_reference(self, msg: TrajectorySetpoint, now_ns: int) -> None:
        self._reference_ns = stamp_ns(msg.header.stamp)
        self.controller.receive_reference(Reference(
            pose_msg_to_se3(msg.pose), twist_to_array(msg.twist), twist_to_array(msg.accel),
            planned_payload(msg), payload_fraction(msg), *payload_rates(msg)),
            self._received(now_ns, self._reference_ns), self._reference_ns * 1e-9)
        if self.step_on == 'estimate':
            self._step_on_inputs()

    def _on_payload(self, msg: Float64, _now_ns: int) -> None:
        self.controller.receive_payload(msg.data)
        # A ramp sends one a step: say it once a second at most.
        self.get_logger().info(f'payload now {msg.data:g} kg in water', throttle_duration_sec=1.0)

    def _on_imu(self, msg: Imu) -> None:
        # The IMU is in when estimator_node takes its attitude: by the same rules, its gate
        # on the state the estimate gives (`odom`) included. With no state near its stamp the
        # last verdict holds: a wrong IMU left out does not come back for the estimate having
        # been lost without it.
        q = msg.orientation
        R = rotation_from_quaternion(q.x, q.y, q.z, q.w)
        self._imu_heard = True
        if R is None or implausible_attitude(R):
            return
        R = self.model.attitude_read(R)
        stamp = stamp_ns(msg.header.stamp)
        if self._gate_state is not None:
            R_state, rate, state_ns = self._gate_state
            dt = (stamp - state_ns) * 1e-9
            if abs(dt) <= GATE_HORIZON:
                self._imu_disagrees = bool(imu_disagrees(R, R_state, rate, dt, self._imu_gate))
        if not self._imu_disagrees:
            self._imu_ok_ns = max(self._imu_ok_ns, stamp)

    def _on_estimate(self, msg: Odometry, now_ns: int) -> None:
        # Pose and twist in one message: a step never pairs one estimate's pose with
        # another's twist.
        pose_ns = stamp_ns(msg.header.stamp)
        oMb, twist = pose_msg_to_se3(msg.pose.pose), twist_to_array(msg.twist.twist)
        if not (all_finite(oMb.translation) and all_finite(twist)):
            # Malformed, as any sample: dropped (the step would fail on it, and hold).
            raise ValueError(f'not finite: position {oMb.translation.tolist()}, twist '
                             f'{twist.tolist()}')
        self.controller.receive_state(oMb, twist, self._received(now_ns, pose_ns),
                                      pose_ns * 1e-9)
        self._pose_ns = pose_ns
        self._gate_state = (oMb.rotation, twist[3:], pose_ns)
        if self.step_on == 'estimate':
            self._step_on_inputs()
        elif self.step_on == 'arrival' and pose_ns != self._stepped_ns:
            # A new estimate (the stamp guard dropped older ones; a smaller stamp it let
            # through is the estimator's new timeline), not a repeat of the last one.
            self._stepped_ns = pose_ns
            self._step()

    def _step_on_inputs(self) -> None:
        """Step once per estimate, when the reference and the sensor samples the step reads
        (load cells, ESC telemetry, encoders) have caught up with it: the command then uses
        the estimate, reference, payload and samples of one instant, as the in-process loop
        and `hct-rov replay` do. The estimate can overtake its own sample's load cells on the
        way here (measured: a replay off by 2e-9 N in about one lockstep run in six). A
        stream not heard since the last step (stopped) does not hold the steps back."""
        pose = self._pose_ns
        if pose > self._stepped_ns and self._reference_ns >= pose >= 0 and all(
                s >= pose for s in self._sensor_ns.values() if s >= self._stepped_ns):
            self._stepped_ns = pose
            self._step()

    def _step_if_late(self) -> None:
        if self._now() - self._stepped_at > 1.5 * self._period:
            self._step()

    def _hold_if_starved(self) -> None:
        if self.controller.stale_input(self._step_ns(self.get_clock().now().nanoseconds) * 1e-9):
            self._step()

    # -- the step -----------------------------------------------------------------------------

    def _step_ns(self, now: int) -> int:
        """`now` [ns]; stepping on estimates or on a simulated clock, the last estimate's stamp when
        the clock has not caught up with it [ns].

        The commands answer the state of that instant, and a lockstep clock waits for exactly
        that stamp. A simulated clock can lag an estimate of its own latest step: its /clock
        is one more message, in no order with `odom` (stamped with the lagging clock, each
        such step cost the mock its `lockstep_timeout`). On the wall clock `arrival` stamps
        with now: a driver's clock ahead of ours does not put our commands in the future."""
        return max(now, self._pose_ns) if self._lockstep else now

    def _watch_commanders(self) -> None:
        """Another node on the command topics (a second laptop, `check-driver` beside the
        suite) is said at once, by name, and again when it is gone. Meanwhile the hardware
        answers its commands too: nothing is judged or learned from them (it made the monitor
        declare 8 healthy thrusters failed)."""
        found = second_commanders(self, self.get_fully_qualified_name())
        if found != self._commanders:
            if not found:
                self._commanders_left_ns = self.get_clock().now().nanoseconds
            self._commanders = found
            level, message = (ERROR, f'another commander: {found}; the actuators are not '
                                     'judged while it is there') if found else \
                (OK, 'the only commander again')
            log_at(self, level, message)  # (each change once, whatever the reporting rate)
            self.pub_diagnostics.publish(diagnostic(self, level, message))

    def _heard_command(self, topic: str):
        """A command message on `topic` heard back: one stamped as none of ours is another
        node's. It is said at once (at most once a watch period), and nothing is judged
        until two driver watch periods after the last one."""
        def heard(msg) -> None:
            if stamp_ns(msg.header.stamp) in self._own_set:
                return
            now_ns = self.get_clock().now().nanoseconds
            self._commanders_left_ns = now_ns
            if now_ns - self._stranger_said_ns >= GRAPH_WATCH_PERIOD * 1e9:
                self._stranger_said_ns = now_ns
                who = ', '.join(n for n in publishers_of(self, topic)
                                if n != self.get_fully_qualified_name()) or \
                    'a node the graph does not name yet'
                message = (f'another commander: a {topic} message that is not ours, from '
                           f'{who}; the actuators are not judged while it commands')
                log_at(self, ERROR, message)
                self.pub_diagnostics.publish(diagnostic(self, ERROR, message))
        return heard

    def _sent(self, stamp) -> None:
        """Remember the stamp of a command about to go out (`_heard_command`)."""
        ns = stamp_ns(stamp)
        if ns in self._own_set:
            return
        if len(self._own_stamps) == OWN_COMMANDS_KEPT:
            self._own_set.discard(self._own_stamps[0])
        self._own_stamps.append(ns)
        self._own_set.add(ns)

    def _step(self) -> None:
        self._ticks += 1
        now_ns = self.get_clock().now().nanoseconds  # one clock read a step
        self._stepped_at = now_ns * 1e-9
        t_ns = self._step_ns(now_ns)
        # The driver watches the graph on its own period, and may go on holding for one more
        # after this node saw the other commander leave or heard its last command: nothing is
        # judged meanwhile either (measured: an actuator taken for failed on a driver still
        # holding).
        if self._commanders or (self._commanders_left_ns is not None and
                                now_ns - self._commanders_left_ns < GRAPH_WATCH_PERIOD * 2e9):
            self.controller.other_commander(t_ns * 1e-9)
        if self._imu_heard:
            imu_out = (t_ns - self._imu_ok_ns) * 1e-9 > self.controller.input_timeout
            self.controller.receive_sensors_out(('imu',) if imu_out else ())
        out = self.controller.step(t_ns * 1e-9)
        if out.release != self._released:
            self._released = out.release
            if out.release:  # before the commands that no longer carry the object
                self.pub_gripper.publish(Bool(data=True))
        stamp = stamp_msg(t_ns)
        for event in out.events:
            if event.kind != 'safe_hold':
                log_at(self, _LEVEL[event.level], event.message)
                self.pub_diagnostics.publish(diagnostic(self, _LEVEL[event.level],
                                                        event.message))
        if out.withheld:  # nothing goes out: the hardware keeps the last commands meanwhile
            self._report(WARN, f'commands withheld: {out.withheld}')
            return
        # The sensor sample behind the estimate these commands answer (none in a safe hold).
        sample = stamp_msg(0 if out.safe_hold else max(self._pose_ns, 0))
        if not out.safe_hold and self._pose_ns >= 0:
            self._command_ages.append((t_ns - self._pose_ns) * 1e-6)
        # In lockstep the payload estimate goes before the commands: estimator_node's next
        # estimate uses it (an answer it waits for), so it must not trail the sample the
        # commands bring about. On the wall clock nothing waits for it, and the commands go
        # first: each message sent before them delays them by 0.1-0.3 ms.
        if self._lockstep:
            self._publish_payload(stamp, out)
        self._publish_commands(stamp, sample, out)
        if not self._lockstep:
            self._publish_payload(stamp, out)
        if listened(self.pub_allocation):
            self._publish_allocation(stamp, out)
        if out.safe_hold:
            self._report(_LEVEL[out.events[-1].level], f'safe hold: {out.hold_reason}')
            return
        result, error = out.allocation, out.error
        assert result is not None and error is not None and out.wrench is not None  # (no hold)
        if listened(self.pub_wrench):
            ws = WrenchStamped()
            ws.header.stamp = stamp
            ws.header.frame_id = self.model.frame_id
            array_to_wrench(out.wrench, ws.wrench)
            self.pub_wrench.publish(ws)
        if self._ticks % 10 == 0 and listened(self.pub_markers):
            out_of_service = self.controller.out_of_service
            status = f'{result.mode.value}: {result.status.value}' + (
                f'; out: {", ".join(out_of_service)}' if out_of_service else '')
            self.pub_markers.publish(actuator_markers(self.model, out.oMb, result.tensions,
                                                      result.thrusts, stamp, 'allocator',
                                                      out_of_service, status))
            if self._ticks % 100 == 0:  # the pool, once a second (it does not move)
                self.pub_markers.publish(pool_markers(self.model, stamp))
        if t_ns * 1e-9 >= self._capacity_at + self._capacity_period:
            self._capacity_at = t_ns * 1e-9
            self._publish_capacity(stamp, out)
        level = OK if result.status is Status.OK else WARN
        self._report(level, f'{result.status.value} ({result.mode.value})', {
            **self._capacity_values, **self._age_values(),
            'position_error_m': f'{error.position_norm:.4f}',
            'max_thrust_N': f'{np.max(np.abs(result.thrusts)):.2f}',
            'max_tension_N': f'{np.max(result.tensions, initial=0.0):.1f}',
            'wrench_error': f'{np.max(np.abs(result.wrench_error)):.3g}',
            'solve_time_us': f'{result.solve_time * 1e6:.0f}',
            'saturated': ','.join(result.saturated), 'disabled': ','.join(result.disabled)}
            if self._reporting(level) else None)

    def _publish_capacity(self, stamp, out: ControlOutput) -> None:
        """The live capacity at the pose controlled on, for the actuators the allocation has
        (those not failed, disabled, or slack in rov mode), and its /diagnostics values."""
        kg = float(out.payload.mass_in_water) if out.payload is not None else 0.0
        assert out.allocation is not None and out.oMb is not None  # (called out of a hold)
        lost = out.allocation.disabled
        c = self.live_capacity.at(se3_to_pose(out.oMb), lost, kg)
        nan = math.nan
        msg = Capacity(max_payload_kg=nan if c.max_payload_kg is None else c.max_payload_kg,
                       min_payload_kg=nan if c.min_payload_kg is None else c.min_payload_kg,
                       payload_kg=kg, margin=float(c.margin),
                       limiting=[f'{x.name}:{x.bound}' for x in c.limiting], lost=list(lost))
        msg.spare_kg = msg.max_payload_kg - kg
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        self.pub_capacity.publish(msg)
        self._capacity_values = {'max_payload_kg': f'{msg.max_payload_kg:.1f}',
                                 'spare_payload_kg': f'{msg.spare_kg:.1f}',
                                 'capacity_margin': f'{msg.margin:.1f}',
                                 'capacity_limiting': ','.join(msg.limiting)}

    def _age_values(self) -> dict[str, str]:
        """The command age (a command's stamp minus its sample's) over the last
        COMMAND_AGE_WINDOW commands [ms]."""
        if not self._command_ages:
            return {}
        p50, p99 = np.percentile(np.fromiter(self._command_ages, float), (50, 99))
        return {'command_age_p50_ms': f'{p50:.1f}', 'command_age_p99_ms': f'{p99:.1f}'}

    def _reporting(self, level: bytes) -> bool:
        return reporting(self.pub_diagnostics, level, self._ticks, 10)

    def _report(self, level: bytes, message: str, values: dict | None = None) -> None:
        state = f'{level!r}:{message.split(" (")[0]}'
        if state != self._last_state:
            log_at(self, level, message)
            self._last_state = state
        if self._reporting(level):
            self.pub_diagnostics.publish(diagnostic(self, level, message, values))

    # -- outputs ------------------------------------------------------------------------------

    def _publish_payload(self, stamp, out: ControlOutput) -> None:
        if out.payload is None:
            return
        p = out.payload
        estimate = PayloadEstimate(mass_in_water=float(p.mass_in_water), sigma=float(p.sigma),
                                   source=p.source, weighing=bool(p.weighing))
        estimate.header.stamp = stamp
        estimate.header.frame_id = 'base_link'
        self.pub_payload.publish(estimate)

    def _publish_commands(self, stamp, sample, out: ControlOutput) -> None:
        cmd = out.commands
        self._sent(stamp)
        thrusters = self._thrusters_msg
        thrusters.header.stamp, thrusters.sample_stamp = stamp, sample
        thrusters.force = float64s(cmd.thrusts)
        self.pub_thrusters.publish(thrusters)
        winches = self._winches_msg
        winches.header.stamp, winches.sample_stamp = stamp, sample
        winches.mode = [int(v) for v in cmd.modes]
        winches.length, winches.tension = float64s(cmd.lengths), float64s(cmd.tensions)
        self.pub_winches.publish(winches)

    def _publish_allocation(self, stamp, out: ControlOutput) -> None:
        result, cmd = out.allocation, out.commands
        if result is None:
            msg = AllocationResult(mode=self.controller.allocator.mode.value,
                                   status=AllocationResult.STATUS_SAFE_HOLD,
                                   status_text=f'safe_hold: {out.hold_reason}')
        else:
            text = '' if result.status is Status.OK else ', '.join(result.saturated)
            msg = AllocationResult(mode=result.mode.value, status=_STATUS[result.status],
                                   status_text=('abandoned, ' if out.abandoned else '')
                                   + result.status.value + (f': {text}' if text else ''),
                                   wrench_error_norm=float(np.linalg.norm(result.wrench_error)),
                                   solve_time=float(result.solve_time),
                                   iterations=int(result.iterations))
            array_to_wrench(result.wrench_wanted, msg.wrench_wanted)
            array_to_wrench(result.wrench_achieved, msg.wrench_achieved)
            msg.saturated = list(result.saturated)
            msg.disabled = list(result.disabled)
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        msg.cable_names = list(self.model.cables.names)
        msg.thruster_names = list(self.model.thrusters.names)
        msg.tensions = float64s(cmd.tensions)
        msg.cable_lengths = float64s(cmd.lengths if result is None else result.cable_lengths)
        msg.thrusts = float64s(cmd.thrusts)
        self.pub_allocation.publish(msg)


def main(args=None) -> None:
    run(AllocatorNode, args)


if __name__ == '__main__':
    main()

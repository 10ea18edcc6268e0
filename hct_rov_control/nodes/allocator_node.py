"""allocator_node: control law + QP allocation at a fixed rate.

Subscribes:  reference (hct_rov_msgs/TrajectorySetpoint), estimated_pose
             (geometry_msgs/PoseWithCovarianceStamped), odom (nav_msgs/Odometry, for the twist),
             payload (std_msgs/Float64, mass in water [kg]), winches/load_cells and
             thrusters/state (sensor_msgs/JointState: the actuator monitor's evidence).
Publishes:   thrusters/command, winches/command, allocation, wrench_command, markers,
             /diagnostics.

Without a fresh reference and pose it commands the safe hold: thrusters at zero, winches
holding their length. An actuator the monitor declares failed leaves the allocation; degraded
and short of the wanted wrench for health.abort_time, it abandons the mission and holds the
pose of that instant.
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from hct_rov_control.allocation import AllocationSettings, Allocator, Mode, Status
from hct_rov_control.control import ControlLaw, Gains
from hct_rov_control.dynamics import Payload
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.health import (ActuatorMonitor, HealthSettings, abandon_message,
                                    abandon_reason, failure_message)
from hct_rov_control.kinematics import se3_to_pose, wrench_matrices
from hct_rov_control.nodes.common import (ERROR, OK, WARN, StampGuard, all_parameters,
                                          array_to_wrench, by_name, declare, declare_model,
                                          diagnostic, pose_msg_to_se3, run, twist_to_array,
                                          validated_update)
from hct_rov_control.nodes.markers import actuator_markers
from hct_rov_msgs.msg import AllocationResult, ThrusterCommand, TrajectorySetpoint, WinchCommand

_STATUS = {Status.OK: AllocationResult.STATUS_OK, Status.SATURATED: AllocationResult.STATUS_SATURATED,
           Status.INFEASIBLE_BEST_EFFORT: AllocationResult.STATUS_INFEASIBLE_BEST_EFFORT}


class AllocatorNode(Node):

    NODE_NAME = 'allocator_node'

    def __init__(self) -> None:
        super().__init__('allocator_node')
        self.model = declare_model(self)
        rate = declare(self, 'rate', 100.0, 'Control and allocation rate [Hz].', read_only=True)
        if not (isinstance(rate, float) and math.isfinite(rate) and 0.0 < rate <= 2000.0):
            raise ModelError('rate', rate, 'expected a rate in (0, 2000] Hz')
        self.input_timeout = declare(
            self, 'input_timeout', 0.5,
            'Reference, pose or odom older than this commands the safe hold [s].')
        self.step_on = declare(self, 'step_on', 'timer', '"timer": allocate at `rate`; '
                               '"estimated_pose": allocate once per new estimate, as soon as a '
                               'reference at least as recent is in (no added latency; for '
                               'simulated-time lockstep, with the reference at least as fast '
                               'as the estimates).', read_only=True)
        if self.step_on not in ('timer', 'estimated_pose'):
            raise ModelError('step_on', self.step_on, 'expected "timer" or "estimated_pose"')
        declare(self, 'mode', 'hct', 'Actuation: "hct" (cables + thrusters) or "rov" (thrusters '
                'only, cables slack).')
        declare(self, 'disabled_actuators', [''], 'Cable or thruster names to leave out of the '
                'allocation (a failed thruster, a broken cable); [""] for none.')
        defaults = AllocationSettings.from_parameters(self.model, {})
        gains = Gains.from_parameters({})
        for name, default, text in (
                ('allocation.cable_weight', 1.0, 'H weight of each cable (scalar or one per cable).'),
                ('allocation.thruster_weight', 100.0, 'H weight of each thruster (scalar or one per thruster).'),
                ('allocation.slack_weight', defaults.slack_weight, 'rho, price of wrench error.'),
                ('allocation.slack_weight_best_effort', defaults.slack_weight_best_effort,
                 'rho of the QP that answers wrenches out of reach.'),
                ('allocation.smoothing_weight', defaults.smoothing_weight,
                 'lambda, pull toward the previous solution (0: off).'),
                ('allocation.wrench_tolerance', defaults.wrench_tolerance,
                 'Largest wrench error component counted as achieved [N, N m].'),
                ('control.kp', gains.kp.tolist(), 'Pose gains per world axis [1/s^2].'),
                ('control.kd', gains.kd.tolist(), 'Velocity gains per world axis [1/s].'),
                ('control.max_position_error', gains.max_position_error,
                 'Position error the P term acts on, at most [m].'),
                ('control.max_angle_error', gains.max_angle_error,
                 'Rotation error the P term acts on, at most [rad].')):
            declare(self, name, default, text, dynamic_typing=True)
        for name, default in vars(HealthSettings()).items():
            declare(self, f'health.{name}', default, f'Actuator monitor: {name} (README, '
                    '"Faults").', read_only=True)
        self.monitor = ActuatorMonitor(self.model,
                                       HealthSettings.from_parameters(all_parameters(self)))
        self.user_disabled: list[str] = []
        self.last_cmd = (np.zeros(self.model.m), np.zeros(self.model.p))
        self._short_since: float | None = None
        self.stop_pose = None  # the pose held once a degraded mission is abandoned
        self.allocator = Allocator(self.model)
        self.law = ControlLaw(self.model)
        self.stamps = StampGuard(self.input_timeout)
        self._configure(all_parameters(self))()
        validated_update(self, self._configure)

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.reference: TrajectorySetpoint | None = None
        self.pose_msg: PoseWithCovarianceStamped | None = None
        self.odom: Odometry | None = None
        self._received: dict[str, Time] = {}
        on_inputs = self.step_on == 'estimated_pose'
        self._stepped_stamp = -1
        self.create_subscription(TrajectorySetpoint, 'reference',
                                 self._on('reference', on_inputs), qos)
        self.create_subscription(PoseWithCovarianceStamped, 'estimated_pose',
                                 self._on('pose_msg', on_inputs), qos)
        self.create_subscription(Odometry, 'odom', self._on('odom'), qos)
        self.create_subscription(Float64, 'payload', self._on_payload, qos)
        # The actuator monitor's evidence: what the cables and the ESCs report.
        self.create_subscription(JointState, 'winches/load_cells', self._on('load_cells'), qos)
        self.create_subscription(JointState, 'thrusters/state', self._on('esc'), qos)
        self.load_cells: JointState | None = None
        self.esc: JointState | None = None
        self.pub_thrusters = self.create_publisher(ThrusterCommand, 'thrusters/command', qos)
        self.pub_winches = self.create_publisher(WinchCommand, 'winches/command', qos)
        self.pub_allocation = self.create_publisher(AllocationResult, 'allocation', qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'wrench_command', qos)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', 10)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.hold_lengths: np.ndarray | None = None
        self._last_state = ''
        self._ticks = 0
        if self.step_on == 'timer':
            self.create_timer(1.0 / rate, self._step)
        else:
            # Without estimates there is nothing to answer: the watchdog still holds safely.
            self.create_timer(self.input_timeout, self._hold_if_starved)
        self.get_logger().info(f'allocating {self.model.m} cables and {self.model.p} thrusters '
                               f'at {rate:g} Hz, mode {self.allocator.mode.value}')

    # -- parameters ---------------------------------------------------------------------------

    def _configure(self, values):
        """Validate mode, masks, weights and gains; return the step that applies them."""
        mode = values['mode']
        if mode not in ('hct', 'rov'):
            raise ModelError('mode', mode, 'expected "hct" or "rov"')
        disabled = [n for n in values['disabled_actuators'] if n]
        known = self.model.cables.names + self.model.thrusters.names
        unknown = [n for n in disabled if n not in known]
        if unknown:
            raise ModelError('disabled_actuators', unknown, 'unknown actuator; known: '
                             + ', '.join(known))
        timeout = values['input_timeout']
        if not (isinstance(timeout, float) and math.isfinite(timeout) and timeout > 0):
            raise ModelError('input_timeout', timeout, 'expected a time > 0 [s]')
        settings = AllocationSettings.from_parameters(self.model, values)
        gains = Gains.from_parameters(values)

        def commit() -> None:
            self.input_timeout = timeout
            self.stamps.timeout = timeout
            self.law.gains = gains
            self.allocator.set_settings(settings)
            self.allocator.set_mode(Mode(mode))
            self.user_disabled = disabled
            self._apply_disabled()
        return commit

    # -- inputs -------------------------------------------------------------------------------

    def _on(self, slot: str, step: bool = False):
        def store(msg) -> None:
            dropped = self.stamps.check(slot, msg, self.get_clock().now().nanoseconds)
            if dropped:
                self._report(WARN, dropped.replace('pose_msg', 'estimated_pose'))
                return
            setattr(self, slot, msg)
            self._received[slot] = self.get_clock().now()
            if step:
                self._step_on_inputs()
        return store

    def _step_on_inputs(self) -> None:
        """Step once per estimate, when the reference has caught up with it: the command then
        uses the estimate, reference and payload of one instant."""
        if self.pose_msg is None or self.reference is None:
            return
        pose_ns = Time.from_msg(self.pose_msg.header.stamp).nanoseconds
        if pose_ns > self._stepped_stamp and \
                Time.from_msg(self.reference.header.stamp).nanoseconds >= pose_ns:
            self._stepped_stamp = pose_ns
            self._step()

    def _apply_disabled(self) -> None:
        """The operator's masks plus what the monitor found failed."""
        self.allocator.set_disabled(sorted(set(self.user_disabled) | set(self.monitor.failed)))

    def _fresh(self, slot: str):
        msg = getattr(self, slot)
        if msg is None:
            return None
        age = (self.get_clock().now() - self._received[slot]).nanoseconds * 1e-9
        return msg if age <= self.input_timeout else None

    def _check_actuators(self) -> None:
        """Feed the monitor the last commands and what the hardware reports; leave out what it
        declares failed. Without fresh load cells there is no evidence either way."""
        cells, esc = self._fresh('load_cells'), self._fresh('esc')
        if cells is None:
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        tensions = by_name(cells, 'effort', self.model.cables.names, 'winches/load_cells')
        thrusts = None if esc is None else by_name(esc, 'effort', self.model.thrusters.names,
                                                   'thrusters/state')
        for failure in self.monitor.update(now, self.last_cmd[0], tensions, self.last_cmd[1],
                                           thrusts):
            self._apply_disabled()
            text = failure_message(failure)
            self.get_logger().error(text)
            self.pub_diagnostics.publish(diagnostic(self, ERROR, text))

    def _check_abandon(self, result, oMb) -> None:
        """Degraded and short of the wanted wrench for health.abort_time: hold this pose."""
        now = self.get_clock().now().nanoseconds * 1e-9
        short = bool(self.monitor.failed) and result.status is Status.INFEASIBLE_BEST_EFFORT
        self._short_since = (self._short_since if self._short_since is not None else now) \
            if short else None
        if self.stop_pose is None and self._short_since is not None and \
                now - self._short_since >= self.monitor.settings.abort_time - 1e-9:
            self.stop_pose = oMb.copy()
            text = abandon_message(abandon_reason(self.monitor.failed, result.wrench_error,
                                                  self.monitor.settings.abort_time))
            self.get_logger().error(text)
            self.pub_diagnostics.publish(diagnostic(self, ERROR, text))

    def _hold_if_starved(self) -> None:
        if self._stale_input():
            self._step()

    def _on_payload(self, msg: Float64) -> None:
        if not (math.isfinite(msg.data) and msg.data >= 0.0):
            self._report(WARN, f'payload rejected: mass in water must be finite and >= 0 '
                               f'[kg], got {msg.data}')
            return
        self.law.set_payload(Payload(mass_in_water=msg.data))
        self.get_logger().info(f'payload now {msg.data:g} kg in water')

    def _stale_input(self) -> str:
        now = self.get_clock().now()
        for slot, label in (('reference', 'reference'), ('pose_msg', 'estimated_pose')):
            if getattr(self, slot) is None:
                return f'no {label} received yet'
            age = (now - self._received[slot]).nanoseconds * 1e-9
            if age > self.input_timeout:
                return f'{label} is stale ({age:.2f} s old, timeout {self.input_timeout:g} s)'
        return ''

    # -- the step -----------------------------------------------------------------------------

    def _step(self) -> None:
        self._ticks += 1
        reason = self._stale_input()
        if reason:
            self._safe_hold(reason)
            return
        try:
            self._check_actuators()
            oMb = pose_msg_to_se3(self.pose_msg.pose.pose)
            oMref = pose_msg_to_se3(self.reference.pose)
            fresh_odom = self.odom is not None and (self.get_clock().now() - self._received[
                'odom']).nanoseconds * 1e-9 <= self.input_timeout
            twist = twist_to_array(self.odom.twist.twist) if fresh_odom else np.zeros(6)
            ref_twist = twist_to_array(self.reference.twist)
            ref_accel = twist_to_array(self.reference.accel)
            planned = self.reference.payload_kg
            if math.isfinite(planned) and planned >= 0.0 and \
                    planned != self.law.payload.mass_in_water:
                self.law.set_payload(Payload(mass_in_water=planned))  # the plan's, in step
            if self.stop_pose is not None:
                oMref, ref_twist, ref_accel = self.stop_pose, np.zeros(6), np.zeros(6)
            for label, v in (('estimated_pose', oMb.translation), ('reference', oMref.translation),
                             ('odom twist', twist), ('reference twist', ref_twist),
                             ('reference accel', ref_accel)):
                if not np.all(np.isfinite(v)):
                    raise ValueError(f'{label} is not finite: {np.asarray(v).tolist()}')
            wrench, error = self.law.wrench(oMb, twist, oMref, ref_twist, ref_accel)
            pose = se3_to_pose(oMb)
            result = self.allocator.solve(pose, wrench)
            self.last_cmd = (result.tensions, result.thrusts)
            self._check_abandon(result, oMb)
        except (HctRovError, ValueError) as exc:
            self._safe_hold(f'allocation failed: {exc}', level=ERROR)
            return
        stamp = self._stamp()
        ref_lengths = wrench_matrices(self.model, se3_to_pose(oMref))[0].lengths
        self._publish_thrusters(stamp, result.thrusts)
        if result.mode is Mode.HCT:
            modes = [WinchCommand.MODE_TENSION if n not in result.disabled else
                     WinchCommand.MODE_SLACK for n in self.model.cables.names]
        else:
            modes = [WinchCommand.MODE_SLACK] * self.model.m
        self._publish_winches(stamp, modes, ref_lengths, result.tensions)
        self.hold_lengths = result.cable_lengths
        self._publish_allocation(stamp, result, '' if result.status is Status.OK else
                                 ', '.join(result.saturated),
                                 'abandoned, ' if self.stop_pose is not None else '')
        ws = WrenchStamped()
        ws.header.stamp = stamp
        ws.header.frame_id = self.model.frame_id
        array_to_wrench(wrench, ws.wrench)
        self.pub_wrench.publish(ws)
        if self._ticks % 10 == 0:
            self.pub_markers.publish(actuator_markers(self.model, oMb, result.tensions,
                                                      result.thrusts, stamp, 'allocator'))
        level = OK if result.status is Status.OK else WARN
        self._report(level, f'{result.status.value} ({result.mode.value})', {
            'position_error_m': f'{error.position_norm:.4f}',
            'max_thrust_N': f'{np.max(np.abs(result.thrusts)):.2f}',
            'max_tension_N': f'{np.max(result.tensions, initial=0.0):.1f}',
            'wrench_error': f'{np.max(np.abs(result.wrench_error)):.3g}',
            'solve_time_us': f'{result.solve_time * 1e6:.0f}',
            'saturated': ','.join(result.saturated), 'disabled': ','.join(result.disabled)})

    def _stamp(self):
        """Now, or, when stepping on estimates, the estimate's stamp: the commands answer the
        state of that instant (and a lockstep clock waits for exactly that stamp)."""
        now = self.get_clock().now()
        if self.step_on == 'estimated_pose' and self.pose_msg is not None:
            return max(now, Time.from_msg(self.pose_msg.header.stamp)).to_msg()
        return now.to_msg()

    def _safe_hold(self, reason: str, level: int = WARN) -> None:
        self.last_cmd = (np.zeros(self.model.m), np.zeros(self.model.p))
        self.monitor.hold(self.get_clock().now().nanoseconds * 1e-9)
        stamp = self._stamp()
        self._publish_thrusters(stamp, np.zeros(self.model.p))
        lengths = self.hold_lengths if self.hold_lengths is not None else np.zeros(self.model.m)
        self._publish_winches(stamp, [WinchCommand.MODE_HOLD] * self.model.m, lengths,
                              np.zeros(self.model.m))
        msg = AllocationResult(mode=self.allocator.mode.value,
                               status=AllocationResult.STATUS_SAFE_HOLD,
                               status_text=f'safe_hold: {reason}')
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        msg.cable_names = list(self.model.cables.names)
        msg.thruster_names = list(self.model.thrusters.names)
        msg.tensions = [0.0] * self.model.m
        msg.cable_lengths = [float(v) for v in lengths]
        msg.thrusts = [0.0] * self.model.p
        self.pub_allocation.publish(msg)
        self._report(level, f'safe hold: {reason}')

    def _report(self, level: int, message: str, values: dict | None = None) -> None:
        state = f'{level}:{message.split(" (")[0]}'
        if state != self._last_state:
            log = self.get_logger().warning if level else self.get_logger().info
            log(message)
            self._last_state = state
        if level or self._ticks % 10 == 0:
            self.pub_diagnostics.publish(diagnostic(self, level, message, values))

    # -- outputs ------------------------------------------------------------------------------

    def _publish_thrusters(self, stamp, forces) -> None:
        msg = ThrusterCommand(names=list(self.model.thrusters.names),
                              force=[float(f) for f in forces])
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        self.pub_thrusters.publish(msg)

    def _publish_winches(self, stamp, modes, lengths, tensions) -> None:
        msg = WinchCommand(names=list(self.model.cables.names), mode=list(modes),
                           length=[float(v) for v in lengths],
                           tension=[float(t) for t in tensions])
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        self.pub_winches.publish(msg)

    def _publish_allocation(self, stamp, result, text: str, prefix: str = '') -> None:
        msg = AllocationResult(mode=result.mode.value, status=_STATUS[result.status],
                               status_text=prefix + result.status.value +
                               (f': {text}' if text else ''),
                               wrench_error_norm=float(np.linalg.norm(result.wrench_error)),
                               solve_time=float(result.solve_time),
                               iterations=int(result.iterations))
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        array_to_wrench(result.wrench_wanted, msg.wrench_wanted)
        array_to_wrench(result.wrench_achieved, msg.wrench_achieved)
        msg.cable_names = list(self.model.cables.names)
        msg.thruster_names = list(self.model.thrusters.names)
        msg.saturated = list(result.saturated)
        msg.disabled = list(result.disabled)
        msg.tensions = [float(t) for t in result.tensions]
        msg.cable_lengths = [float(v) for v in result.cable_lengths]
        msg.thrusts = [float(f) for f in result.thrusts]
        self.pub_allocation.publish(msg)


def main(args=None) -> None:
    run(AllocatorNode, args)


if __name__ == '__main__':
    main()

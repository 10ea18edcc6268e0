"""estimator_node: the estimation side of the pipeline (hct_rov_control.state.StateEstimator).

Subscribes: thrusters/command (hct_rov_msgs/ThrusterCommand), winches/command
            (hct_rov_msgs/WinchCommand: a cable commanded MODE_SLACK is left out), reference
            (the plan's payload_kg), payload_estimate (hct_rov_msgs/PayloadEstimate: the
            mass allocator_node weighed, before the plan's), payload (std_msgs/Float64), then
            the sensors:
            winches/encoders, winches/load_cells (sensor_msgs/JointState), imu (sensor_msgs/Imu),
            pressure (sensor_msgs/FluidPressure, absolute, at the body origin).
Publishes:  odom (nav_msgs/Odometry, the twist in world axes: every estimate),
            estimated_pose (geometry_msgs/PoseWithCovarianceStamped, the same pose at
            `pose_rate`), with the state filter on filter_state (hct_rov_msgs/FilterState,
            with estimated_pose: what a replay goes on from), robot_description
            (std_msgs/String, latched: the model's vehicle as a URDF, hct_rov_control.urdf),
            /tf (pool -> base_link, every estimate) and /tf_static (the anchors, and the
            attachments, thrusters and gripper on base_link; hct_rov_control.nodes.frames),
            /diagnostics.

The node converts messages to the estimator's inputs and publishes what it returns; what an
estimate uses, leaves out or refuses is the estimator's. Commands and the payload are
subscribed before the sensors: in a burst of messages the executor hands them over first.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'estimator_node')

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, Imu, JointState
from std_msgs.msg import Float64, String
from tf2_msgs.msg import TFMessage

from hct_rov_control.estimation import ESTIMATOR_FIGURES, EstimatorSettings
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.kinematics import finite_or
from hct_rov_control.messages import (PAYLOAD_CHANNELS, STATE_CHANNELS, fill_filter_state,
                                      state_input)
from hct_rov_control.nodes.common import (ERROR, INPUT_QOS, LATCHED_QOS, OK, WARN, StampGuard,
                                          all_parameters,
                                          future_tolerance,
                                          array_to_twist, declare, declare_model, diagnostic,
                                          listened, log_at, output_qos, reporting, run,
                                          stamp_msg, stamp_ns)
from hct_rov_control.nodes.frames import TF_QOS, TF_STATIC_QOS, fill_transform, static_transforms
from hct_rov_control.nodes.status_log import SettledStatus
from hct_rov_control.sensor_watch import sensor_message
from hct_rov_control.state import StateEstimator, StateSettings, StateUpdate
from hct_rov_control.urdf import urdf
from hct_rov_msgs.msg import (FilterState, PayloadEstimate, ThrusterCommand, TrajectorySetpoint,
                              WinchCommand)

SETTINGS = StateSettings(EstimatorSettings())
_LEVEL = {'ok': OK, 'warn': WARN, 'error': ERROR}
#: how long the status last logged must be gone before the log says a status no worse [s]
_STATUS_SETTLE = 5.0

STEP_ON = ('arrival', 'sensors', 'timer')
#: One sensor sample: what step_on "sensors" waits for, all with the same stamp.
SAMPLE_TOPICS = ('winches/encoders', 'winches/load_cells', 'imu', 'pressure')
#: One winch sample: what step_on "arrival" estimates as soon as both are in, with one stamp.
WINCH_TOPICS = ('winches/encoders', 'winches/load_cells')
#: What acted on the vehicle until the sample: step_on "sensors" also waits for these to answer
#: the previous estimate (each once it has been seen at all), so that an estimate never uses
#: an older command than the one the vehicle got, however the messages were scheduled.
ANSWER_TOPICS = ('thrusters/command', 'winches/command', 'reference', 'payload_estimate')


class EstimatorNode(Node):

    NODE_NAME = 'estimator_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.model = declare_model(self)
        rate = declare(self, 'rate', 100.0, 'Estimation rate [Hz].', read_only=True)
        if not (isinstance(rate, float) and math.isfinite(rate) and rate > 0):
            raise ModelError('rate', rate, 'expected a finite number > 0')
        pose_rate = declare(self, 'pose_rate', 10.0, 'Largest rate of estimated_pose (RViz, '
                            'trajectory_node) [Hz]; odom carries every estimate.', read_only=True)
        if not (isinstance(pose_rate, float) and math.isfinite(pose_rate) and pose_rate > 0):
            raise ModelError('pose_rate', pose_rate, 'expected a finite number > 0 [Hz]')
        self._pose_period_ns = int(1e9 / pose_rate)
        declare(self, 'input_timeout', SETTINGS.input_timeout, 'Inputs older than this are not '
                'used [s].', read_only=True)
        declare(self, 'twist_cutoff', SETTINGS.twist_cutoff, 'Low-pass cutoff of the '
                'differenced twist [Hz].', read_only=True)
        for name in (*ESTIMATOR_FIGURES, 'max_iterations'):
            declare(self, f'estimator.{name}', getattr(SETTINGS.estimator, name),
                    f'Estimator noise/model figure {name} (docs/estimation.md).',
                    read_only=True)
        declare(self, 'estimator.imu_gate', SETTINGS.imu_gate, 'An IMU attitude further than '
                'this (3 sigma) from what the state predicts, or from the cables\' own estimate '
                'when there is no state, is left out of that estimate and said [rad].',
                read_only=True)
        declare(self, 'estimator.depth_gate', SETTINGS.depth_gate, 'A depth further than this '
                '(3 sigma) from what the state predicts, or from the cables\' own estimate, is '
                'left out of that estimate and said [m].', read_only=True)
        declare(self, 'state_filter.enabled', SETTINGS.use_filter, 'Fly on the Kalman-filtered '
                'pose and twist (docs/simulation.md); false: the '
                'kinetostatic pose and its low-passed difference.', read_only=True)
        for name in ('accel_noise', 'bias_noise', 'min_sigma', 'rate_sigma'):
            declare(self, f'state_filter.{name}', getattr(SETTINGS.filter, name),
                    f'State filter figure {name} (hct_rov_control/state_filter.py).',
                    read_only=True)
        self.state = StateEstimator(self.model, StateSettings.from_parameters(
            all_parameters(self)))
        self.step_on = declare(self, 'step_on', 'arrival', '"arrival": once per winch sample, '
                               'as soon as its encoders and load cells (one stamp) are in, with '
                               'the latest IMU and pressure (wall-clock: no added latency); '
                               '"sensors": once per sensor sample, when the encoders, the load '
                               'cells, the IMU and the pressure of one stamp are all in and the '
                               'commands have answered the last estimate (simulated-time '
                               'lockstep: the same data every run); "timer": at `rate`.',
                               read_only=True)
        if self.step_on not in STEP_ON:
            raise ModelError('step_on', self.step_on, 'expected one of ' + ', '.join(STEP_ON))
        self._sample_ns = -1  # stamp of the sensor sample estimated last (step_on: sensors)
        self._sample: dict[str, int] = {}  # latest stamp of each sample topic [ns]
        self._answers: dict[str, int] = {}  # latest stamp of each ANSWER_TOPICS topic [ns]
        self._published_ns = -1  # stamp of the last estimate published
        self._pose_published_ns = -(1 << 62)  # ... and of the last estimated_pose
        self._pending_ns = -1    # a complete sample waiting for the answers

        self.stamps = StampGuard(self.state.settings.input_timeout, future_tolerance(self))
        for topic, kind in (('thrusters/command', ThrusterCommand), ('winches/command', WinchCommand),
                            ('reference', TrajectorySetpoint),
                            ('payload_estimate', PayloadEstimate), ('winches/encoders', JointState),
                            ('winches/load_cells', JointState), ('imu', Imu),
                            ('pressure', FluidPressure)):
            self.create_subscription(kind, topic, self._receiver(topic), INPUT_QOS)
        self.create_subscription(Float64, 'payload', self._on_payload, INPUT_QOS)
        out = output_qos(self.get_parameter('use_sim_time').value)
        self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, 'estimated_pose', out)
        self.pub_odom = self.create_publisher(Odometry, 'odom', out)
        self._odom = Odometry(child_frame_id='base_link')
        self._odom.header.frame_id = self.model.frame_id
        self.pub_filter = None if self.state.filter is None else \
            self.create_publisher(FilterState, 'filter_state', out)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', out)
        # Latched, as robot_state_publisher has it: RViz's RobotModel and a late recorder
        # get it whenever they join.
        self.pub_description = self.create_publisher(String, 'robot_description', LATCHED_QOS)
        self.pub_description.publish(String(data=urdf(self.model)))
        self.pub_tf_static = self.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
        self.pub_tf_static.publish(static_transforms(self.model, self.get_clock().now().to_msg()))
        self.pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._tf_msg = TFMessage(transforms=[TransformStamped(child_frame_id='base_link')])
        self._tf_msg.transforms[0].header.frame_id = self.model.frame_id
        self._ticks = 0
        self._status_log = SettledStatus(settle=_STATUS_SETTLE)
        self._events_log = SettledStatus(settle=0.0)
        if self.step_on == 'timer':
            self.create_timer(1.0 / rate, self._step)
        else:
            # Without sensors nothing triggers a step: report that at the rate (in lockstep:
            # the clock waits for it), or at 10 Hz at most on the wall clock.
            self.create_timer(1.0 / rate if self.step_on == 'sensors' else max(1.0 / rate, 0.1),
                              self._report_if_starved)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _receiver(self, topic: str):
        channel = STATE_CHANNELS[topic]

        def receive(msg) -> None:
            now = self._now_ns()
            dropped = self.stamps.check(topic, msg, now)
            if dropped:
                self._report(WARN, dropped)
                return
            try:
                value = state_input(self.model, topic, msg)
            except (HctRovError, ValueError) as exc:
                self._report(WARN, f'{topic}: sample dropped: {exc}')
                return
            self.stamps.accept(topic, msg)
            stamp = stamp_ns(msg.header.stamp)
            if value is not None or channel not in PAYLOAD_CHANNELS:  # else: none said
                # Arrived now, or at its stamp when the clock is behind it (lockstep).
                self.state.receive(channel, value, stamp * 1e-9, max(now, stamp) * 1e-9)
            if self.step_on == 'arrival':
                if topic in WINCH_TOPICS:
                    self._sample[topic] = stamp
                    self._step_on_arrival(now)
            elif self.step_on == 'sensors':
                if topic in SAMPLE_TOPICS:
                    self._sample[topic] = stamp
                    self._step_on_sample(superseding=True)
                elif topic in ANSWER_TOPICS:
                    self._answers[topic] = stamp
                    self._step_on_sample()
        return receive

    def _on_payload(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0:
            now = self._now_ns() * 1e-9
            self.state.receive('declared_payload', float(msg.data), now, now)
        else:
            self._report(WARN, f'payload rejected: mass in water must be finite and >= 0 [kg], '
                               f'got {msg.data}')

    def _step_on_sample(self, superseding: bool = False) -> None:
        """Estimate a complete sample newer than the last one, once the commands and the
        reference have answered the previous estimate. A newer complete sample does not wait:
        the graph has moved on without an answer (a node restarting, a lockstep timeout)."""
        stamps = set(self._sample.values())
        if len(self._sample) != len(SAMPLE_TOPICS) or len(stamps) != 1 or \
                min(stamps) <= self._sample_ns:
            return
        answered = all(s >= self._published_ns for s in self._answers.values())
        if answered or (superseding and self._pending_ns not in (-1, min(stamps))):
            self._sample_ns = min(stamps)
            self._pending_ns = -1
            self._step()
        else:
            self._pending_ns = min(stamps)

    def _step_on_arrival(self, now_ns: int) -> None:
        """Estimate a new winch sample as soon as both of its topics are in: the instant of its
        stamp, from the inputs in now (the commands stamped before it). New: not the last one
        estimated (the stamp guard dropped older ones; a smaller stamp it let through is the
        driver's new timeline, after a restart of its clock)."""
        stamps = {self._sample.get(topic, -1) for topic in WINCH_TOPICS}
        if len(stamps) == 1 and -1 not in stamps and min(stamps) != self._sample_ns:
            self._sample_ns = min(stamps)
            self._step(now_ns, self._sample_ns)

    def _report_if_starved(self) -> None:
        now = self._now_ns() * 1e-9
        if not (self.state.fresh('encoders', now) and self.state.fresh('load_cells', now)):
            self._step()  # says why there is no estimate

    def _step(self, now: int | None = None, t_ns: int | None = None) -> None:
        """Estimate the instant t_ns (default: now) from the inputs in at now [ns]."""
        self._ticks += 1
        now = self._now_ns() if now is None else now
        if t_ns is None:
            # The estimate is of the sample's instant, which the clock may not show yet.
            now = t_ns = max(now, self._sample_ns) if self.step_on == 'sensors' else now
        update = self.state.step(now * 1e-9, t_ns * 1e-9)
        for event in update.events:  # a channel out of the estimate, or back: said once
            level = WARN if event.kind == 'excluded' else OK
            log_at(self, level, sensor_message(event))
            self.pub_diagnostics.publish(diagnostic(self, level, sensor_message(event)))
        if update.usable:
            self._publish(t_ns, update)
            self._published_ns = t_ns
        est, level = update.estimate, _LEVEL[update.level]
        values = None if est is None or not self._reporting(level) else {
            'iterations': est.iterations, 'residual': f'{est.residual:.3g}',
            'condition_number': f'{est.condition_number:.3g}',
            'excluded_cables': ','.join(est.excluded_cables),
            'missing_channels': ','.join(est.missing_channels)}
        self._report_status(level, update.message,
                            () if est is None else est.excluded_cables, values)

    def _publish(self, t_ns: int, update: StateUpdate) -> None:
        odom = self._odom  # refilled (publishing copies it): one fewer message built a step
        odom.header.stamp = stamp_msg(t_ns)
        # (A usable update: its pose, orientation and estimate are set.)
        assert update.oMb is not None and update.quaternion is not None and \
            update.estimate is not None
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in update.oMb.translation)
        q.x, q.y, q.z, q.w = update.quaternion  # the state's own: read back, it is oMb exactly
        cov = update.estimate.covariance
        # A float64 array of the field's size goes in as it is (a list is checked value by value).
        odom.pose.covariance = finite_or(cov, 1e6).ravel()
        array_to_twist(update.twist, odom.twist.twist)
        self.pub_odom.publish(odom)
        if listened(self.pub_tf):  # (after odom: the control path first)
            tf = self._tf_msg.transforms[0]
            tf.header.stamp = odom.header.stamp
            fill_transform(tf, update.oMb.translation, update.quaternion)
            self.pub_tf.publish(self._tf_msg)
        # The same pose for RViz and trajectory_node, at a few Hz: off the control path.
        if t_ns - self._pose_published_ns >= self._pose_period_ns - 1000:
            msg = PoseWithCovarianceStamped(header=odom.header, pose=odom.pose)
            self.pub_pose.publish(msg)
            self._pose_published_ns = t_ns
            # (No filter, no checkpoint and no publisher.)
            checkpoint = self.state.checkpoint() if self.pub_filter is not None and \
                listened(self.pub_filter) else None
            if checkpoint is not None and self.pub_filter is not None:
                state = FilterState()
                state.header = msg.header
                fill_filter_state(state, checkpoint)
                self.pub_filter.publish(state)

    def _report(self, level: bytes, message: str, values: dict | None = None) -> None:
        """An event (a sample dropped, a payload refused): logged when it differs from the last
        event logged, at most once a second, and sent to /diagnostics."""
        if self._events_log.says(message, level[0], self._now_ns() * 1e-9):
            log_at(self, level, message)
        self._diagnose(level, message, values)

    def _report_status(self, level: bytes, message: str, excluded_cables: tuple[str, ...],
                       values: dict | None) -> None:
        """The step's status: logged at once when worse, when not once the last one logged is
        gone (`status_log`), naming the cables left out; sent to /diagnostics every step that it
        is listened to."""
        said = f'{message} ({", ".join(excluded_cables)})' if excluded_cables else message
        if self._status_log.says(said, level[0], self._now_ns() * 1e-9):
            log_at(self, level, said)
        self._diagnose(level, message, values)

    def _diagnose(self, level: bytes, message: str, values: dict | None) -> None:
        if self._reporting(level):
            self.pub_diagnostics.publish(diagnostic(self, level, message, values))

    def _reporting(self, level: bytes) -> bool:
        return reporting(self.pub_diagnostics, level, self._ticks, 50)


def main(args=None) -> None:
    run(EstimatorNode, args)


if __name__ == '__main__':
    main()

"""estimator_node: the vehicle pose from winch encoders and load cells (forward kinetostatics).

Subscribes: winches/encoders, winches/load_cells (sensor_msgs/JointState), thrusters/command
            (hct_rov_msgs/ThrusterCommand), winches/command (hct_rov_msgs/WinchCommand: a
            cable commanded MODE_SLACK is left out), imu (sensor_msgs/Imu), depth
            (std_msgs/Float64), payload (std_msgs/Float64), reference (for the plan's
            payload_kg).
Publishes:  estimated_pose (geometry_msgs/PoseWithCovarianceStamped), odom (nav_msgs/Odometry,
            with a low-pass differenced twist in world axes), /diagnostics.

It uses the latest sample of each input. Without fresh encoders or load cells it publishes no
estimate and says why; without a fresh IMU, depth or thruster command it estimates without
them and says that the estimate is degraded.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from hct_rov_control.estimation import Estimator, EstimatorSettings, EstimateStatus, Measurement
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.nodes.common import (ERROR, OK, WARN, all_parameters, array_to_twist,
                                          StampGuard, by_name, declare, declare_model,
                                          diagnostic, run, se3_to_pose_msg)
from hct_rov_control.kinematics import pose_to_se3
from hct_rov_msgs.msg import ThrusterCommand, TrajectorySetpoint, WinchCommand

SETTINGS = EstimatorSettings()

#: One sensor sample: what step_on "sensors" waits for, all with the same stamp.
SAMPLE_TOPICS = ('winches/encoders', 'winches/load_cells', 'imu')


class EstimatorNode(Node):

    NODE_NAME = 'estimator_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.model = declare_model(self)
        rate = declare(self, 'rate', 100.0, 'Estimation rate [Hz].', read_only=True)
        self.timeout = declare(self, 'input_timeout', 0.3, 'Inputs older than this are not '
                               'used [s].', read_only=True)
        self.twist_cutoff = declare(self, 'twist_cutoff', 3.0, 'Low-pass cutoff of the '
                                    'differenced twist [Hz].', read_only=True)
        for name, value in (('rate', rate), ('input_timeout', self.timeout),
                            ('twist_cutoff', self.twist_cutoff)):
            if not (isinstance(value, float) and math.isfinite(value) and value > 0):
                raise ModelError(name, value, 'expected a finite number > 0')
        for name in ('encoder_sigma', 'load_cell_sigma', 'thrust_sigma', 'force_sigma',
                     'moment_sigma', 'imu_sigma', 'depth_sigma', 'axial_stiffness',
                     'slack_tension', 'max_position_sigma'):
            declare(self, f'estimator.{name}', getattr(SETTINGS, name),
                    f'Estimator noise/model figure {name} (README, "Pose estimation").',
                    read_only=True)
        settings = EstimatorSettings.from_parameters(all_parameters(self))
        self.estimator = Estimator(self.model, settings)
        self.dt = 1.0 / rate
        self.step_on = declare(self, 'step_on', 'timer', '"timer": estimate at `rate`; '
                               '"sensors": once per sensor sample, when the encoders, the load '
                               'cells and the IMU of one stamp are all in (for simulated-time '
                               'lockstep: no added latency, the same data every run).',
                               read_only=True)
        if self.step_on not in ('timer', 'sensors'):
            raise ModelError('step_on', self.step_on, 'expected "timer" or "sensors"')
        self._sample_ns = -1  # stamp of the sensor sample estimated last (step_on: sensors)

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.latest: dict[str, tuple[Time, object]] = {}
        self.stamps = StampGuard(self.timeout)
        for topic, kind in (('winches/encoders', JointState), ('winches/load_cells', JointState),
                            ('thrusters/command', ThrusterCommand),
                            ('winches/command', WinchCommand), ('imu', Imu),
                            ('depth', Float64)):
            self.create_subscription(kind, topic, self._store(topic), qos)
        self.payload = 0.0
        self.create_subscription(Float64, 'payload', self._on_payload, qos)
        self.create_subscription(TrajectorySetpoint, 'reference', self._on_reference, qos)
        self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, 'estimated_pose', qos)
        self.pub_odom = self.create_publisher(Odometry, 'odom', qos)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.last_oMb: pin.SE3 | None = None
        self._last_ns: int | None = None
        self.twist = np.zeros(6)
        self._ticks = 0
        self._last_message = ''
        self._last_log = -1e9
        if self.step_on == 'timer':
            self.create_timer(self.dt, self._step)
        else:
            # Without sensors nothing triggers a step: report that at the rate.
            self.create_timer(self.dt, self._report_if_starved)

    def _store(self, topic: str):
        def store(msg) -> None:
            dropped = self.stamps.check(topic, msg, self.get_clock().now().nanoseconds)
            if dropped:
                self._report(WARN, dropped)
                return
            self.latest[topic] = (self.get_clock().now(), msg)
            if self.step_on == 'sensors' and topic in SAMPLE_TOPICS:
                self._step_on_sample()
        return store

    def _step_on_sample(self) -> None:
        stamps = {Time.from_msg(self.latest[t][1].header.stamp).nanoseconds
                  for t in SAMPLE_TOPICS if t in self.latest}
        if len(stamps) == 1 and len(self.latest.keys() & set(SAMPLE_TOPICS)) == \
                len(SAMPLE_TOPICS) and min(stamps) > self._sample_ns:
            self._sample_ns = min(stamps)
            self._step()

    def _report_if_starved(self) -> None:
        if self._fresh('winches/encoders') is None or self._fresh('winches/load_cells') is None:
            self._step()  # says why there is no estimate

    def _on_reference(self, msg: TrajectorySetpoint) -> None:
        # The plan's payload, when it has one, so that every node changes it at one instant.
        if math.isfinite(msg.payload_kg) and msg.payload_kg >= 0:
            self.payload = float(msg.payload_kg)

    def _on_payload(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0:
            self.payload = float(msg.data)

    def _fresh(self, topic: str):
        item = self.latest.get(topic)
        if item is None:
            return None
        age = (self.get_clock().now() - item[0]).nanoseconds * 1e-9
        return item[1] if 0.0 <= age <= self.timeout else None

    def _step(self) -> None:
        self._ticks += 1
        enc, cells = self._fresh('winches/encoders'), self._fresh('winches/load_cells')
        if enc is None or cells is None:
            missing = [t for t, v in (('winches/encoders', enc), ('winches/load_cells', cells))
                       if v is None]
            self._report(ERROR, f'no estimate: {" and ".join(missing)} missing or older than '
                                f'{self.timeout:g} s')
            return
        degraded = []
        try:
            lengths = by_name(enc, 'position', self.model.cables.names, 'winches/encoders')
            tensions = by_name(cells, 'effort', self.model.cables.names,
                                     'winches/load_cells')
            cmd = self._fresh('thrusters/command')
            if cmd is None:
                thrusts = np.zeros(self.model.p)
                degraded.append('no thruster command (assumed 0 N)')
            else:
                thrusts = by_name(cmd, 'force', self.model.thrusters.names,
                                        'thrusters/command')
            winch_cmd = self._fresh('winches/command')
            # Without a winch command no cable is known to be released: the load cells decide.
            released = None if winch_cmd is None else \
                by_name(winch_cmd, 'mode', self.model.cables.names, 'winches/command') == \
                WinchCommand.MODE_SLACK
            imu = self._fresh('imu')
            R_imu = None
            if imu is None:
                degraded.append('no IMU')
            else:
                q = imu.orientation
                quat = pin.Quaternion(q.w, q.x, q.y, q.z)
                if not math.isfinite(quat.norm()) or quat.norm() < 1e-6:
                    degraded.append('IMU orientation invalid')
                else:
                    quat.normalize()
                    R_imu = quat.matrix()
            depth_msg = self._fresh('depth')
            depth = None if depth_msg is None or not math.isfinite(depth_msg.data) \
                else float(depth_msg.data)
            if depth is None:
                degraded.append('no depth')
            est = self.estimator.estimate(Measurement(
                lengths=lengths, tensions=tensions, thrusts=thrusts, payload_kg=self.payload,
                imu_rotation=R_imu, depth=depth, released=released))
        except HctRovError as exc:
            self._report(ERROR, f'no estimate: {exc}')
            return
        if not est.usable:
            # Nothing beats a wrong pose to control on: the allocator holds safely once the
            # last estimate goes stale.
            self._report(ERROR, f'estimate {est.status.value} (residual {est.residual:.3g}, '
                                f'condition number {est.condition_number:.3g}, excluded cables: '
                                f'{", ".join(est.excluded_cables) or "none"}); not published')
            return
        oMb = pose_to_se3(est.pose)
        now = self.get_clock().now()
        if self.step_on == 'sensors':
            # The estimate is of the sample's instant, which the clock may not show yet.
            now = max(now, Time(nanoseconds=self._sample_ns, clock_type=now.clock_type))
        dt = self.dt if self._last_ns is None else max((now.nanoseconds - self._last_ns) * 1e-9,
                                                       1e-6)
        self._last_ns = now.nanoseconds
        if self.last_oMb is not None:
            raw = np.concatenate([(oMb.translation - self.last_oMb.translation) / dt,
                                  pin.log3(oMb.rotation @ self.last_oMb.rotation.T) / dt])
            alpha = 1.0 - math.exp(-2 * math.pi * self.twist_cutoff * dt)
            self.twist = self.twist + alpha * (raw - self.twist)
        self.last_oMb = oMb
        stamp = now.to_msg()
        msg = PoseWithCovarianceStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.model.frame_id
        se3_to_pose_msg(oMb, msg.pose.pose)
        cov = np.where(np.isfinite(est.covariance), est.covariance, 1e6)
        msg.pose.covariance = [float(v) for v in cov.ravel()]
        odom = Odometry()
        odom.header = msg.header
        odom.child_frame_id = 'base_link'
        odom.pose = msg.pose
        array_to_twist(self.twist, odom.twist.twist)
        # odom first: an allocator that steps on estimated_pose then has this step's twist.
        self.pub_odom.publish(odom)
        self.pub_pose.publish(msg)
        status = est.status.value + (f', degraded: {", ".join(degraded)}' if degraded else '')
        level = OK if est.status is EstimateStatus.OK and not degraded else WARN
        self._report(level, status, {'iterations': est.iterations,
                                     'residual': f'{est.residual:.3g}',
                                     'condition_number': f'{est.condition_number:.3g}',
                                     'excluded_cables': ','.join(est.excluded_cables),
                                     'missing_channels': ','.join(est.missing_channels)})

    def _report(self, level: int, message: str, values: dict | None = None) -> None:
        # Log changes of state, at most once a second (slack flicker at low tension is normal).
        now = self.get_clock().now().nanoseconds * 1e-9
        if message != self._last_message and now - self._last_log >= 1.0:
            (self.get_logger().warning if level else self.get_logger().info)(message)
            self._last_message = message
            self._last_log = now
        if level or self._ticks % 50 == 0:
            self.pub_diagnostics.publish(diagnostic(self, level, message, values))


def main(args=None) -> None:
    run(EstimatorNode, args)


if __name__ == '__main__':
    main()

"""mock_hardware_node: the simulated vehicle, winches and T200s behind the hardware topics.

Subscribes: winches/command (hct_rov_msgs/WinchCommand), thrusters/command
            (hct_rov_msgs/ThrusterCommand), payload (std_msgs/Float64, mass in water [kg]:
            attaches or detaches the object at the gripper).
Publishes:  winches/encoders (sensor_msgs/JointState, position = paid-out length [m]),
            winches/load_cells (sensor_msgs/JointState, effort = tension [N]), imu
            (sensor_msgs/Imu), depth (std_msgs/Float64, height of the body origin [m]),
            ground_truth (nav_msgs/Odometry, evaluation only), markers, /diagnostics.

The plant steps at `sim.dt` following the node clock (wall time, or /clock with
use_sim_time). Until the first command, or when commands stop for `command_timeout`, the
winches hold and the thrusters stay at zero.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import default_config_path, read_parameters_file
from hct_rov_control.nodes.common import (OK, WARN, array_to_twist, declare, declare_model,
                                          diagnostic, run, se3_to_pose_msg)
from hct_rov_control.nodes.markers import actuator_markers
from hct_rov_msgs.msg import ThrusterCommand, WinchCommand
from hct_rov_sim.hardware import SimulatedHardware

#: At most this much simulated time per timer callback [s]: a stalled process catches up by
#: skipping, not by a burst of thousands of steps.
MAX_CATCH_UP = 0.1


class MockHardwareNode(Node):

    NODE_NAME = 'mock_hardware_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        self.model = declare_model(self)
        defaults = read_parameters_file(default_config_path())
        sim = {name: declare(self, name, value, f'Simulation parameter (README, "Simulation"); '
                             f'default {value!r}.', read_only=True, dynamic_typing=True)
               for name, value in defaults.items() if name.startswith('sim.')}
        self.publish_rate = declare(self, 'publish_rate', 100.0, 'Sensor publication rate [Hz].',
                                    read_only=True)
        self.command_timeout = declare(self, 'command_timeout', 0.5, 'Commands older than this '
                                       'make the hardware hold [s].', read_only=True)
        pose = declare(self, 'initial_pose', self.model.home.tolist(), 'Start pose [x, y, z, '
                       'roll, pitch, yaw] [m, rad].', read_only=True)
        for name, value in (('publish_rate', self.publish_rate),
                            ('command_timeout', self.command_timeout)):
            if not (isinstance(value, float) and math.isfinite(value) and value > 0):
                raise ModelError(name, value, 'expected a finite number > 0')
        if len(pose) != 6 or not all(math.isfinite(v) for v in pose):
            raise ModelError('initial_pose', pose, 'expected 6 finite numbers')
        self.dt = float(sim.get('sim.dt', 1e-3))
        # Start at rest: cables just taut (no tension to unbalance the neutral vehicle).
        self.hw = SimulatedHardware(self.model, sim, np.asarray(pose, dtype=float),
                                    np.zeros(self.model.m))
        self.hw.safe_state()

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(WinchCommand, 'winches/command', self._on_winches, qos)
        self.create_subscription(ThrusterCommand, 'thrusters/command', self._on_thrusters, qos)
        self.create_subscription(Float64, 'payload', self._on_payload, qos)
        self.pub_encoders = self.create_publisher(JointState, 'winches/encoders', qos)
        self.pub_load_cells = self.create_publisher(JointState, 'winches/load_cells', qos)
        self.pub_imu = self.create_publisher(Imu, 'imu', qos)
        self.pub_depth = self.create_publisher(Float64, 'depth', qos)
        self.pub_truth = self.create_publisher(Odometry, 'ground_truth', qos)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', 10)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._last_time: float | None = None
        self._pending = 0.0
        self._last_command = {'winches': None, 'thrusters': None}
        self._holding_reason = 'no command received yet'
        self._ticks = 0
        self.create_timer(1.0 / self.publish_rate, self._tick)
        self.get_logger().info(f'mock hardware: {self.model.m} winches, {self.model.p} T200s, '
                               f'plant at {1.0 / self.dt:g} Hz')

    # -- commands -----------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_winches(self, msg: WinchCommand) -> None:
        order = self._order(msg.names, self.model.cables.names, 'winches/command')
        if order is None or not (len(msg.mode) == len(msg.length) == len(msg.tension) == len(order)):
            return
        self.hw.command_winches(np.asarray(msg.mode)[order], np.asarray(msg.length)[order],
                                np.asarray(msg.tension)[order])
        self._last_command['winches'] = self._now()

    def _on_thrusters(self, msg: ThrusterCommand) -> None:
        order = self._order(msg.names, self.model.thrusters.names, 'thrusters/command')
        if order is None or len(msg.force) != len(order):
            return
        self.hw.command_thrusters(np.asarray(msg.force)[order])
        self._last_command['thrusters'] = self._now()

    def _order(self, names, known, topic: str):
        """Indices that put the message's entries in the model's order, or None (reported)."""
        if sorted(names) != sorted(known):
            self._report(WARN, f'{topic} ignored: names {list(names)} are not {list(known)}')
            return None
        return [list(names).index(n) for n in known]

    def _on_payload(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0:
            self.hw.set_payload(float(msg.data))

    # -- the loop -----------------------------------------------------------------------------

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
        for _ in range(steps):
            self.hw.step(self.dt)
        self._publish()

    def _watchdog(self, now: float) -> None:
        stale = [name for name, t in self._last_command.items()
                 if t is None or now - t > self.command_timeout]
        reason = ''
        if stale:
            reason = ('no command received yet' if all(self._last_command[n] is None for n in stale)
                      else f'{" and ".join(stale)} commands older than {self.command_timeout:g} s')
        if reason:
            self.hw.safe_state()
        if reason != self._holding_reason:
            self._holding_reason = reason
            if reason:
                self.get_logger().warning(f'holding: {reason}')
            else:
                self.get_logger().info('commands flowing: following them')

    def _publish(self) -> None:
        self._ticks += 1
        m = self.hw.measure()
        stamp = self.get_clock().now().to_msg()
        cables = list(self.model.cables.names)
        enc = JointState(name=cables, position=[float(v) for v in m.encoders])
        enc.header.stamp = stamp
        self.pub_encoders.publish(enc)
        cells = JointState(name=cables, effort=[float(v) for v in m.load_cells])
        cells.header.stamp = stamp
        self.pub_load_cells.publish(cells)
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = 'base_link'
        q = pin.Quaternion(m.imu_rotation)
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
            float(q.x), float(q.y), float(q.z), float(q.w)
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = \
            (float(v) for v in m.imu_rate)
        imu.linear_acceleration_covariance[0] = -1.0  # not provided
        self.pub_imu.publish(imu)
        self.pub_depth.publish(Float64(data=float(m.depth)))
        truth = Odometry()
        truth.header.stamp = stamp
        truth.header.frame_id = self.model.frame_id
        truth.child_frame_id = 'base_link'
        se3_to_pose_msg(m.true_pose, truth.pose.pose)
        array_to_twist(m.true_twist, truth.twist.twist)  # world axes, as the suite's twists
        self.pub_truth.publish(truth)
        if self._ticks % 10 == 0:
            self.pub_markers.publish(actuator_markers(self.model, m.true_pose, m.true_tensions,
                                                      m.true_thrusts, stamp, 'mock_hardware'))
            self._report(WARN if self._holding_reason else OK,
                         f'holding: {self._holding_reason}' if self._holding_reason else 'running',
                         {'sim_time_s': f'{m.t:.2f}',
                          'max_tension_N': f'{np.max(m.true_tensions, initial=0):.1f}',
                          'payload_kg': self.hw.plant.payload.mass_in_water})

    def _report(self, level: int, message: str, values: dict | None = None) -> None:
        self.pub_diagnostics.publish(diagnostic(self, level, message, values))


def main(args=None) -> None:
    run(MockHardwareNode, args)


if __name__ == '__main__':
    main()

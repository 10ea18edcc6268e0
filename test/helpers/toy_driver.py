"""A small winch and ESC driver written from the contract alone (docs/hardware.md) (not the mock's
code), with switches that break one rule each, for `hct-rov check-driver`'s tests.

    python toy_driver.py [--rate HZ] [--unstamped] [--no-watchdog] [--no-slack]
                         [--wrong-names] [--no-pressure] [--clock-offset S] [--take-nan]

Kinematic: no vehicle. A tension-mode cable's tension follows its command; a held drum keeps
its length; a slack cable pays out 0.2 m and carries nothing, and is taken up in 0.4 s when
commanded taut again; a thruster's force follows its command with the T200's 0.05 s lag. The
vehicle's sensors say it rests level at home. `--clock-offset` stamps every sample S seconds
off the node's clock (a driver whose clock is not in sync). A non-finite setpoint holds that
winch or stops that thruster; `--take-nan` applies it instead (a driver that trusts its input).
"""

import argparse
import math

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure, Imu, JointState

from hct_rov_control.model import load_model
from hct_rov_msgs.msg import ThrusterCommand, WinchCommand

TENSION, LENGTH, HOLD, SLACK = 0, 1, 2, 3


class ToyDriver(Node):
    def __init__(self, args) -> None:
        super().__init__('toy_driver', namespace='/hct_rov')
        model = load_model()
        self.args = args
        self.cables = list(model.cables.names)
        self.thrusters = list(model.thrusters.names)
        if args.wrong_names:
            self.cables = [f'winch{k + 1}' for k in range(len(self.cables))]
        m, p = len(self.cables), len(self.thrusters)
        self.length = np.full(m, 3.0)
        self.taut_length = self.length.copy()
        self.tension = np.full(m, 5.0)
        self.mode = np.full(m, HOLD)
        self.tension_cmd = np.zeros(m)
        self.length_cmd = self.length.copy()
        self.force = np.zeros(p)
        self.force_cmd = np.zeros(p)
        self.last_command = None  # steady clock [s]
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(WinchCommand, 'winches/command', self.on_winches, qos)
        self.create_subscription(ThrusterCommand, 'thrusters/command', self.on_thrusters, qos)
        self.pub_enc = self.create_publisher(JointState, 'winches/encoders', qos)
        self.pub_cells = self.create_publisher(JointState, 'winches/load_cells', qos)
        self.pub_esc = self.create_publisher(JointState, 'thrusters/state', qos)
        self.pub_imu = self.create_publisher(Imu, 'imu', qos)
        self.pub_pressure = self.create_publisher(FluidPressure, 'pressure', qos)
        self.home_pressure = model.water.pressure(float(model.home[2]))
        self.dt = 1.0 / args.rate
        self.create_timer(self.dt, self.tick)

    def steady(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_winches(self, msg: WinchCommand) -> None:
        if list(msg.names) != list(self.cables):
            self.get_logger().warning(f'winches/command ignored: names {list(msg.names)}')
            return
        self.mode = np.array(msg.mode)
        self.tension_cmd = np.array(msg.tension, dtype=float)
        self.length_cmd = np.array(msg.length, dtype=float)
        if not self.args.take_nan:
            bad = ~np.isfinite(self.tension_cmd) | (self.mode > SLACK)
            self.mode = np.where(bad, HOLD, self.mode)
        self.last_command = self.steady()

    def on_thrusters(self, msg: ThrusterCommand) -> None:
        if list(msg.names) != list(self.thrusters):
            return
        self.force_cmd = np.array(msg.force, dtype=float)
        if not self.args.take_nan:
            self.force_cmd = np.where(np.isfinite(self.force_cmd), self.force_cmd, 0.0)
        self.last_command = self.steady()

    def tick(self) -> None:
        dt = self.dt
        stale = self.last_command is None or self.steady() - self.last_command > 0.5
        if stale and not (self.args.no_watchdog and self.last_command is not None):
            mode = np.full(len(self.cables), HOLD)
            self.force_cmd = np.zeros(len(self.thrusters))
        else:
            mode = self.mode.copy()
        if self.args.no_slack:
            mode[mode == SLACK] = HOLD
        a = 1.0 - math.exp(-dt / 0.05)
        for k, md in enumerate(mode):
            if md == TENSION:
                if self.length[k] > self.taut_length[k]:  # taking up slack at 0.5 m/s
                    self.length[k] = max(self.taut_length[k], self.length[k] - 0.5 * dt)
                    self.tension[k] = 0.0
                else:
                    self.tension[k] += a * (self.tension_cmd[k] - self.tension[k])
            elif md == SLACK:
                self.length[k] = min(self.taut_length[k] + 0.2, self.length[k] + 0.5 * dt)
                self.tension[k] = 0.0
            elif md == LENGTH and math.isfinite(self.length_cmd[k]):
                self.length[k] += a * (self.length_cmd[k] - self.length[k])
                self.taut_length[k] = self.length[k]
        self.force += a * (self.force_cmd - self.force)
        stamp = (self.get_clock().now() + Duration(nanoseconds=int(self.args.clock_offset * 1e9))
                 ).to_msg()
        if self.args.unstamped:
            stamp.sec, stamp.nanosec = 0, 0
        for pub, names, position, effort in (
                (self.pub_enc, self.cables, self.length, []),
                (self.pub_cells, self.cables, [], self.tension),
                (self.pub_esc, self.thrusters, [], self.force)):
            msg = JointState(name=names, position=[float(v) for v in position],
                             effort=[float(v) for v in effort])
            msg.header.stamp = stamp
            pub.publish(msg)
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = stamp, 'base_link'
        imu.orientation.w = 1.0
        imu.linear_acceleration_covariance[0] = -1.0
        self.pub_imu.publish(imu)
        if not self.args.no_pressure:
            pressure = FluidPressure(fluid_pressure=self.home_pressure)
            pressure.header.stamp, pressure.header.frame_id = stamp, 'base_link'
            self.pub_pressure.publish(pressure)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=100.0)
    parser.add_argument('--clock-offset', type=float, default=0.0)
    for flag in ('--unstamped', '--no-watchdog', '--no-slack', '--wrong-names', '--no-pressure',
                 '--take-nan'):
        parser.add_argument(flag, action='store_true')
    args = parser.parse_args()
    rclpy.init()
    node = ToyDriver(args)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

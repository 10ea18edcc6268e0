"""The rclpy floor of `hct-rov bench graph`: what three minimal rclpy processes cost and take
on this machine, with the suite's middleware and environment.

    python -m hct_rov_control.nodes.bench_floor publisher --rate HZ [--burst N]
    python -m hct_rov_control.nodes.bench_floor relay [--burst N]
    python -m hct_rov_control.nodes.bench_floor receiver --out FILE

The publisher sends a `sensor_msgs/JointState` (4 joints, as winches/encoders) stamped with
its clock on `floor/sample` at `rate`; the relay republishes each on `floor/relayed` with the
stamp it came with; the receiver records (arrival, stamp) [ns] of both and writes them as JSON
to FILE when it is stopped (SIGINT). `--burst N` sends N messages per period instead of one
(the publisher) or per message received (the relay): a floor with the suite's message counts
per cycle.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from hct_rov_control.nodes.common import run

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
TOPICS = ('floor/sample', 'floor/relayed')


def _sample() -> JointState:
    return JointState(name=['cable1', 'cable2', 'cable3', 'cable4'],
                      position=[3.0, 3.1, 3.2, 3.3], effort=[150.0, 160.0, 170.0, 180.0])


class FloorPublisher(Node):
    def __init__(self, rate: float, burst: int) -> None:
        super().__init__('floor_publisher')
        self.burst = burst
        self.msg = _sample()
        self.pub = self.create_publisher(JointState, TOPICS[0], QOS)
        self.extra = self.create_publisher(JointState, 'floor/extra', QOS)
        self.create_timer(1.0 / rate, self._tick)

    def _tick(self) -> None:
        self.msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(self.msg)
        for _ in range(self.burst - 1):
            self.extra.publish(self.msg)


class FloorRelay(Node):
    def __init__(self, burst: int) -> None:
        super().__init__('floor_relay')
        self.burst = burst
        self.pub = self.create_publisher(JointState, TOPICS[1], QOS)
        self.extra = self.create_publisher(JointState, 'floor/extra_relayed', QOS)
        self.create_subscription(JointState, TOPICS[0], self._on_sample, QOS)

    def _on_sample(self, msg: JointState) -> None:
        self.pub.publish(msg)
        for _ in range(self.burst - 1):
            self.extra.publish(msg)


class FloorReceiver(Node):
    def __init__(self, out: Path) -> None:
        super().__init__('floor_receiver')
        self.out = out
        self.seen: dict[str, list[tuple[int, int]]] = {t: [] for t in TOPICS}
        for topic in TOPICS:
            self.create_subscription(JointState, topic, self._receiver(topic), QOS)

    def _receiver(self, topic: str):
        seen = self.seen[topic]
        clock = self.get_clock()

        def receive(msg: JointState) -> None:
            stamp = msg.header.stamp
            seen.append((clock.now().nanoseconds, stamp.sec * 1_000_000_000 + stamp.nanosec))
        return receive

    def destroy_node(self) -> None:
        self.out.write_text(json.dumps(self.seen))
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='bench_floor', description=__doc__.split('\n\n')[0])
    parser.add_argument('role', choices=('publisher', 'relay', 'receiver'))
    parser.add_argument('--rate', type=float, default=100.0, help='publisher rate [Hz]')
    parser.add_argument('--burst', type=int, default=1, help='messages per period')
    parser.add_argument('--out', type=Path, help='receiver: the JSON file to write')
    args, _ros_args = parser.parse_known_args(argv)  # rclpy reads its own from sys.argv
    if args.role == 'publisher':
        run(lambda: FloorPublisher(args.rate, args.burst))
    elif args.role == 'relay':
        run(lambda: FloorRelay(args.burst))
    else:
        if args.out is None:
            parser.error('receiver: --out FILE is required')
        run(lambda: FloorReceiver(args.out))


if __name__ == '__main__':
    main()

"""The rclpy floor of `hct-rov bench graph`: what three minimal rclpy processes cost and take
on this machine, with the suite's middleware and environment.

    python -m hct_rov_control.nodes.bench_floor publisher --rate HZ
    python -m hct_rov_control.nodes.bench_floor relay
    python -m hct_rov_control.nodes.bench_floor receiver --out FILE
    python -m hct_rov_control.nodes.bench_floor mimic --as ROLE[,ROLE...] --rate HZ
        [--reference-rate HZ]

The publisher sends a `sensor_msgs/JointState` (4 joints, as winches/encoders) stamped with
its clock on `floor/sample` at `rate`; the relay republishes each on `floor/relayed` with the
stamp it came with; the receiver records (arrival, stamp) [ns] of both, as the suite's probe
does (the messages taken serialized, the stamps read from the bytes), and writes them as JSON
to FILE when it is stopped (SIGINT).

`mimic` is the floor with the suite's messages and wake-ups per cycle: each ROLE is a node
that subscribes to and publishes the topics of one of the suite's nodes, with their types and
sizes (4 cables, 8 thrusters: a message built once and sent again, no work), on the same
triggers (`MIMICS`); several ROLEs share one process, as control_container's nodes do. The
role `probe` subscribes to what `bench graph`'s probe does, as it does (serialized), and
publishes nothing. A mimic
sends only to a listener, as the suite's nodes send their telemetry (`common.listened`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from hct_rov_control.messages import GRAPH_TOPICS
from hct_rov_control.nodes.bench_probe import CHAIN as PROBED, stamps_of
from hct_rov_control.nodes.common import listened, run

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
TOPICS = ('floor/sample', 'floor/relayed')


def _sample() -> JointState:
    return JointState(name=['cable1', 'cable2', 'cable3', 'cable4'],
                      position=[3.0, 3.1, 3.2, 3.3], effort=[150.0, 160.0, 170.0, 180.0])



def _ignore(_message: object) -> None:
    """A listener that does nothing with what it gets (a subscription that only costs)."""

class FloorPublisher(Node):
    def __init__(self, rate: float) -> None:
        super().__init__('floor_publisher')
        self.msg = _sample()
        self.pub = self.create_publisher(JointState, TOPICS[0], QOS)
        self.create_timer(1.0 / rate, self._tick)

    def _tick(self) -> None:
        self.msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(self.msg)


class FloorRelay(Node):
    def __init__(self) -> None:
        super().__init__('floor_relay')
        self.pub = self.create_publisher(JointState, TOPICS[1], QOS)
        self.create_subscription(JointState, TOPICS[0], self.pub.publish, QOS)


#: role -> (trigger: "timer", "none" or the topic whose arrival publishes, subscriptions,
#: publications (topic, every n-th trigger)): the suite's nodes at 100 Hz, with no work but the
#: messages.
MIMICS = {
    'mock_hardware': ('timer', ('winches/command', 'thrusters/command', 'reference'),
                      (('winches/encoders', 1), ('winches/load_cells', 1),
                       ('thrusters/state', 1), ('imu', 1), ('pressure', 1), ('ground_truth', 1),
                       ('ground_truth/actuators', 1))),
    'estimator': ('winches/load_cells', ('thrusters/command', 'winches/command', 'reference',
                                         'payload_estimate', 'winches/encoders',
                                         'winches/load_cells', 'imu', 'pressure'),
                  (('odom', 1), ('estimated_pose', 10))),
    'allocator': ('odom', ('winches/encoders', 'winches/load_cells', 'thrusters/state',
                           'reference', 'odom'),
                  (('thrusters/command', 1), ('winches/command', 1), ('allocation', 1),
                   ('wrench_command', 1), ('payload_estimate', 1))),
    'trajectory': ('timer', ('estimated_pose',), (('reference', 1),)),
    'probe': ('none', tuple(PROBED), ()),
}
#: The suite's sizes: the bundled model's cables and thrusters.
CABLES = ['cable1', 'cable2', 'cable3', 'cable4']
THRUSTERS = [f'thruster{k}' for k in range(1, 9)]


def message_type(topic: str) -> type:
    """The class of a graph topic's messages (`messages.GRAPH_TOPICS`)."""
    package, _, name = GRAPH_TOPICS[topic].split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def filled(topic: str) -> Any:
    """A message of `topic`'s type with the arrays the suite's carries."""
    kind, c, t = message_type(topic), len(CABLES), len(THRUSTERS)
    fields = {
        'winches/encoders': dict(name=CABLES, position=[0.0] * c),
        'winches/load_cells': dict(name=CABLES, effort=[0.0] * c),
        'thrusters/state': dict(name=THRUSTERS, effort=[0.0] * t),
        'ground_truth/actuators': dict(name=CABLES + THRUSTERS, effort=[0.0] * (c + t)),
        'thrusters/command': dict(names=THRUSTERS, force=[0.0] * t),
        'winches/command': dict(names=CABLES, mode=[0] * c, length=[0.0] * c, tension=[0.0] * c),
        'allocation': dict(cable_names=CABLES, thruster_names=THRUSTERS, tensions=[0.0] * c,
                           cable_lengths=[0.0] * c, thrusts=[0.0] * t)}
    return kind(**fields.get(topic, {}))


class FloorMimic(Node):
    def __init__(self, role: str, rate: float) -> None:
        super().__init__(f'floor_{role}')
        trigger, subscriptions, publications = MIMICS[role]
        self.pubs = [(self.create_publisher(message_type(t), f'mimic/{t}', QOS), every,
                      filled(t)) for t, every in publications]
        self.count = 0
        for topic in subscriptions:
            # The probe takes its messages serialized, as bench_probe does.
            self.create_subscription(message_type(topic), f'mimic/{topic}',
                                     self._tick if topic == trigger else _ignore, QOS,
                                     raw=role == 'probe')
        if trigger == 'timer':
            self.create_timer(1.0 / rate, self._tick)

    def _tick(self, _msg: Any = None) -> None:
        self.count += 1
        stamp = self.get_clock().now().to_msg()
        for pub, every, msg in self.pubs:
            if self.count % every == 0 and listened(pub):
                msg.header.stamp = stamp
                pub.publish(msg)


class FloorReceiver(Node):
    def __init__(self, out: Path) -> None:
        super().__init__('floor_receiver')
        self.out = out
        self.seen: dict[str, list[tuple[int, int]]] = {t: [] for t in TOPICS}
        for topic in TOPICS:
            self.create_subscription(JointState, topic, self._receiver(topic), QOS, raw=True)

    def _receiver(self, topic: str):
        seen = self.seen[topic]

        def receive(data: bytes) -> None:
            # As the suite's probe records its arrivals: serialized, the stamp read from the
            # bytes, on the system clock.
            sent, *_ = stamps_of(data, answers=False)
            seen.append((time.time_ns(), sent))
        return receive

    def destroy_node(self) -> None:
        self.out.write_text(json.dumps(self.seen))
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='bench_floor', description=__doc__.split('\n\n')[0])
    parser.add_argument('role', choices=('publisher', 'relay', 'receiver', 'mimic'))
    parser.add_argument('--as', dest='mimic', default='',
                        help='mimic: the suite node(s) to mimic, comma-separated: ' +
                             ', '.join(MIMICS))
    parser.add_argument('--rate', type=float, default=100.0, help='publisher rate [Hz]')
    parser.add_argument('--reference-rate', type=float, default=50.0,
                        help='mimic: the trajectory role\'s rate [Hz] (trajectory_node\'s)')
    parser.add_argument('--out', type=Path, help='receiver: the JSON file to write')
    args, _ros_args = parser.parse_known_args(argv)  # rclpy reads its own from sys.argv
    if args.role == 'publisher':
        run(lambda: FloorPublisher(args.rate))
    elif args.role == 'relay':
        run(FloorRelay)
    elif args.role == 'mimic':
        roles = [r for r in args.mimic.split(',') if r]
        unknown = [r for r in roles if r not in MIMICS]
        if not roles or unknown:
            parser.error(f'mimic --as {args.mimic!r}: expected one or more of '
                         f'{", ".join(MIMICS)}')
        run([partial(FloorMimic, r, args.reference_rate if r == 'trajectory' else args.rate)
             for r in roles])
    else:
        if args.out is None:
            parser.error('receiver: --out FILE is required')
        run(lambda: FloorReceiver(args.out))


if __name__ == '__main__':
    main()

"""The suite's probe in `hct-rov bench graph`: records, for the control chain's topics, when
each message arrived and the stamps it carries, and writes them as JSON when stopped.

    python -m hct_rov_control.nodes.bench_probe --out FILE --ros-args -r __ns:=/hct_rov

Per topic, rows of [arrival, header stamp] [ns]; the commands add their `sample_stamp` (the
sensor sample they answer); /diagnostics keeps the allocator's actuator failures by name.

The chain's messages are taken serialized and only their stamps read from the CDR bytes
(`stamps_of`): at 500 Hz the probe takes some 3000 messages a second on the machine whose
cores the suite needs, and deserializing each into Python costs it several times more.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from hct_rov_control.health import event_in_message
from hct_rov_control.nodes.common import run
from hct_rov_msgs.msg import ThrusterCommand, WinchCommand

QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
#: topic -> type: the chain from the winch sample to the commands.
CHAIN = {'winches/encoders': JointState, 'winches/load_cells': JointState,
         'estimated_pose': PoseWithCovarianceStamped, 'odom': Odometry,
         'thrusters/command': ThrusterCommand, 'winches/command': WinchCommand}


_TIME = struct.Struct('<iI')  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_LENGTH = struct.Struct('<I')  # a CDR string's length, its NUL included


def stamps_of(data: bytes, answers: bool) -> list[int]:
    """From a serialized message that starts with a std_msgs/Header (little-endian CDR: a 4-byte
    encapsulation, then the fields 4-aligned from its end): [header stamp] [ns], and, with
    `answers`, the `sample_stamp` that follows the header (ThrusterCommand, WinchCommand).
    Raises ValueError if the encapsulation is not little-endian CDR."""
    if data[:2] != b'\x00\x01':  # CDR_LE, what rmw_fastrtps writes
        raise ValueError(f'bench_probe: not little-endian CDR (encapsulation {data[:4]!r})')
    sec, nanosec = _TIME.unpack_from(data, 4)
    stamps = [sec * 1_000_000_000 + nanosec]
    if answers:
        end = 16 + _LENGTH.unpack_from(data, 12)[0]  # the end of header.frame_id
        sec, nanosec = _TIME.unpack_from(data, end + (-(end - 4) % 4))
        stamps.append(sec * 1_000_000_000 + nanosec)
    return stamps


class BenchProbe(Node):
    def __init__(self, out: Path) -> None:
        super().__init__('bench_probe')
        self.out = out
        self.seen: dict[str, list[list[int]]] = {topic: [] for topic in CHAIN}
        self.failures: list[str] = []
        for topic, kind in CHAIN.items():
            self.create_subscription(kind, topic, self._receiver(topic), QOS, raw=True)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _receiver(self, topic: str):
        seen = self.seen[topic]
        answers = topic.endswith('/command')

        def receive(data: bytes) -> None:
            # The system clock is the nodes' (wall-clock time, no /clock): what clock.now()
            # reads, without building a Time.
            seen.append([time.time_ns(), *stamps_of(data, answers)])
        return receive

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            event = event_in_message(status.message)
            if event is not None and event[0] == 'failure' and event[1] not in self.failures:
                self.failures.append(event[1])

    def destroy_node(self) -> None:
        self.out.write_text(json.dumps({'topics': self.seen, 'failed_actuators': self.failures}))
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog='bench_probe', description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=Path, required=True, help='the JSON file to write')
    args, _ros_args = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    run(lambda: BenchProbe(args.out))


if __name__ == '__main__':
    main()

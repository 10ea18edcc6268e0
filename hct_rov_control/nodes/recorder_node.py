"""recorder_node: record topics into a rosbag2 MCAP bag (`hct-rov record`, launcher --record).

Without topics it records every topic it discovers, including ones that appear later. Every
`flush_period` the bag goes to disk as complete MCAP chunks: after a crash `hct-rov record
--recover` rebuilds it with all but the last moments.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'recorder_node')

import math
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from hct_rov_control.exceptions import ModelError
from hct_rov_control.nodes.common import RECORD_QOS, declare, run
from hct_rov_control.recording import LAUNCH_METADATA_KEY, BagWriter, decode_metadata


class RecorderNode(Node):

    NODE_NAME = 'recorder_node'

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)
        out = declare(self, 'output', '', 'Bag directory to create.', read_only=True)
        self.topics = [t for t in declare(self, 'topics', [''], 'Topics to record; [""] for '
                                          'all.', read_only=True) if t]
        scan = declare(self, 'discovery_period', 0.5, 'How often to look for new topics [s].',
                       read_only=True)
        flush = declare(self, 'flush_period', 0.5, 'How often the bag goes to disk as complete '
                        'chunks; a crash loses at most this much [s, wall time].', read_only=True)
        if not (isinstance(flush, float) and math.isfinite(flush) and flush > 0):
            raise ModelError('flush_period', flush, 'expected a time > 0 [s]')
        if not out:
            raise ModelError('output', out, 'a bag directory is required')
        if not (isinstance(scan, float) and math.isfinite(scan) and scan > 0):
            raise ModelError('discovery_period', scan, 'expected a time > 0 [s]')
        known = [t for t in declare(self, 'known_topics', [''], 'TOPIC=TYPE pairs to record '
                                    'from the start, before discovery finds them (a launcher '
                                    'knows its graph); [""] for none.', read_only=True) if t]
        self.bag = BagWriter(out)
        # What the launcher started the graph with, so that `hct-rov replay` can rerun it.
        launch = declare(self, 'launch_metadata', '', 'The launch configuration to keep in the '
                         'bag\'s metadata (custom_data "hct_rov/launch"), as '
                         'hct_rov_control.recording.encode_metadata writes it; "" for none.',
                         read_only=True)
        if launch:
            decode_metadata(launch)  # refuse a malformed one now, not at replay
            # Kept encoded: the YAML of metadata.yaml folds long strings, escapes and all.
            self.bag.set_custom_data(LAUNCH_METADATA_KEY, launch)
        self.subscribed: set[str] = set()
        for item in known:
            topic, sep, msgtype = item.partition('=')
            if not sep or not topic.startswith('/'):
                raise ModelError('known_topics', item, 'expected /TOPIC=pkg/msg/Type')
            self._subscribe(topic, msgtype)
        self.create_timer(scan, self._discover)
        self.create_timer(flush, self.bag.flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._discover()
        self.get_logger().info(f'recording {"all topics" if not self.topics else self.topics} '
                               f'into {out}')

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or (self.topics and topic not in self.topics):
                continue
            if topic.startswith('/rosout') or topic.endswith('/_action/status') or \
                    '/_action/' in topic:
                continue
            self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        self.subscribed.add(topic)
        try:
            self.bag.add_topic(topic, msgtype)
            kind = _type_of(msgtype)
        except Exception as exc:  # noqa: BLE001 - an unknown type is skipped, not fatal
            self.get_logger().warning(f'not recording {topic} ({msgtype}): {exc}')
            return
        self.create_subscription(kind, topic, self._writer(topic), RECORD_QOS, raw=True)

    def _writer(self, topic: str):
        def write(data: bytes) -> None:
            self.bag.write(topic, self.get_clock().now().nanoseconds, data)
        return write

    def destroy_node(self) -> None:
        self.bag.close()
        counts = ', '.join(f'{t}: {n}' for t, n in sorted(self.bag.counts.items()))
        # Plain stderr: after Ctrl-C the context, and with it /rosout, is already shut down.
        print(f'[recorder_node] bag closed: {self.bag.path} ({counts})', file=sys.stderr,
              flush=True)
        super().destroy_node()


def _type_of(name: str):
    import importlib
    pkg, kind, cls = name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), cls)


def main(args=None) -> None:
    run(RecorderNode, args)


if __name__ == '__main__':
    main()

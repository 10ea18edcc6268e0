"""recorder_node: record topics into a rosbag2 MCAP bag (`hct-rov record`, launcher --record).

Without topics it records every topic it discovers, including ones that appear later. Every
`flush_period` the bag goes to disk as complete MCAP chunks: after a crash `hct-rov record
--recover` rebuilds it with all but the last moments.

In lockstep the launcher names its graph (`ready_nodes`): the recorder then subscribes to
/clock last, once it hears every one of those nodes and every publisher of what it records,
and the mock's first step waits for that subscription (its `clock_subscribers` count the
recorder twice). A node one DDS participant has not discovered yet is invisible to it while
the others hear it: such a recorder once missed the first 3.3 s of `reference` (the next
discovery announcement, 3 s on), and its bag could not be replayed.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'recorder_node')

import math
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.subscription import Subscription

from hct_rov_control.exceptions import ModelError
from hct_rov_control.messages import is_latched
from hct_rov_control.nodes.common import (LATCHED_RECORD_QOS, RECORD_QOS, StartGate, declare,
                                          run)
from hct_rov_control.recording import LAUNCH_METADATA_KEY, BagWriter, decode_metadata

CLOCK, CLOCK_TYPE = '/clock', 'rosgraph_msgs/msg/Clock'
#: How often the recorder looks for `ready_nodes`, how long it must hear them all before it
#: records /clock (endpoints of a node just found are still being matched), and how long it
#: waits for them at most (the mock's START_LIMIT: it starts without the recorder then) [s].
READY_POLL, READY_MATCH, READY_LIMIT = 0.02, 0.2, 10.0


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
        self.ready_nodes = [n for n in declare(
            self, 'ready_nodes', [''], 'Fully qualified names of the nodes to hear before '
            'recording /clock: a lockstep mock hardware waits for that subscription '
            '(clock_subscribers), so that the bag holds these nodes\' topics from the first '
            f'step; it records /clock anyway after {READY_LIMIT:g} s (the launcher passes its '
            'graph in lockstep); [""] for none.', read_only=True) if n]
        for name in self.ready_nodes:
            if not name.startswith('/') or name.endswith('/'):
                raise ModelError('ready_nodes', name, 'expected a fully qualified node name, '
                                 'such as /hct_rov/estimator_node')
        self.subscribed: set[str] = set()
        self.subscriptions_by_topic: dict[str, Subscription] = {}
        if self.ready_nodes:
            self.subscribed.add(CLOCK)  # last: `_record_clock_once_ready`
        for item in known:
            topic, sep, msgtype = item.partition('=')
            if not sep or not topic.startswith('/'):
                raise ModelError('known_topics', item, 'expected /TOPIC=pkg/msg/Type')
            if topic not in self.subscribed:
                self._subscribe(topic, msgtype)
        self.create_timer(scan, self._discover)
        self.create_timer(flush, self.bag.flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._discover()
        if self.ready_nodes:
            self._ready = StartGate(READY_MATCH, READY_LIMIT, time.monotonic())
            self._ready_timer = self.create_timer(READY_POLL, self._record_clock_once_ready,
                                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording {"all topics" if not self.topics else self.topics} '
                               f'into {out}')

    def unheard(self) -> list[str]:
        """What of the graph the recorder does not hear yet: `ready_nodes` it has not
        discovered, and topics it records with fewer matched publishers than it sees."""
        names = set(self.get_fully_qualified_node_names())
        return [name for name in self.ready_nodes if name not in names] + [
            f'a publisher of {topic}' for topic, sub in self.subscriptions_by_topic.items()
            if sub.get_publisher_count() < self.count_publishers(topic)]

    def _record_clock_once_ready(self) -> None:
        now = time.monotonic()
        unheard = self.unheard()
        heard = self._ready.poll(unheard, now)
        if heard is None:
            return
        self.destroy_timer(self._ready_timer)
        if heard:
            self.get_logger().info(f'heard the {len(self.ready_nodes)} ready_nodes after '
                                   f'{now - self._ready.since:.2f} s: recording {CLOCK}')
        else:
            self.get_logger().warning(
                f'recording {CLOCK} after {READY_LIMIT:g} s without hearing '
                f'{", ".join(unheard)}: the bag may miss their first messages')
        self._subscribe(CLOCK, CLOCK_TYPE)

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
        self.subscriptions_by_topic[topic] = self.create_subscription(
            kind, topic, self._writer(topic),
            LATCHED_RECORD_QOS if is_latched(topic) else RECORD_QOS, raw=True)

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

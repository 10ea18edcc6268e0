"""rosbag2 (MCAP) writing with the `rosbags` library, custom messages included (no rclpy here).

The bag embeds every message definition (MCAP schemas), so `ros2 bag info`/`play` on a real
install and Foxglove read it without this package.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

REPO_MSGS = Path(__file__).resolve().parent.parent / 'msg_defs' / 'msg'


def typestore():
    """The ROS 2 Jazzy types plus hct_rov_msgs (from msg_defs/, or the installed share/)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = REPO_MSGS if REPO_MSGS.is_dir() else Path(sys.prefix) / 'share' / 'hct_rov_msgs' / 'msg'
    types = {}
    for path in sorted(folder.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'hct_rov_msgs/msg/{path.stem}'))
    store.register(types)
    return store


class BagWriter:
    """Serialized messages in, one rosbag2 MCAP bag out."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists: rosbag2 will not overwrite a bag')
        self.store = typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str) -> None:
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype,
                                                                 typestore=self.store)
            self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[topic], stamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        self.writer.close()

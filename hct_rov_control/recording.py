"""rosbag2 (MCAP) writing with the `rosbags` library, custom messages included (no rclpy here).

The bag embeds every message definition (MCAP schemas), so `ros2 bag info`/`play` on a real
install and Foxglove read it without this package.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from hct_rov_control.exceptions import ModelError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

FloatArray = np.ndarray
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


@dataclass
class Stream:
    """One topic: stamps [s] (header stamp, else the recording time) and messages, in order."""

    t: FloatArray
    msgs: list

    def at(self, times: FloatArray) -> np.ndarray:
        """Index of the latest message at or before each time (-1: none yet)."""
        return np.searchsorted(self.t, times, side='right') - 1


def read_streams(bag: Path, namespace: str, topics: list[str]) -> dict[str, Stream]:
    """Decode `topics` (relative to `namespace`, or absolute) from the bag, sorted by stamp."""
    wanted = {t if t.startswith('/') else f'{namespace.rstrip("/")}/{t}': t for t in topics}
    found: dict[str, list[tuple[float, Any]]] = {t: [] for t in topics}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in wanted]
        for conn, recorded_ns, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, conn.msgtype)
            header = getattr(msg, 'header', None)
            ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec if header else recorded_ns
            found[wanted[conn.topic]].append((ns * 1e-9, msg))
    out = {}
    for topic, items in found.items():
        items.sort(key=lambda item: item[0])
        out[topic] = Stream(np.array([t for t, _ in items]), [m for _, m in items])
    return out


#: The metadata.yaml custom_data key under which the launcher keeps its configuration.
LAUNCH_METADATA_KEY = 'hct_rov/launch'
_B64 = 'b64:'


def encode_metadata(data: dict) -> str:
    """JSON as one plain string that survives `-p name:=value` (which parses YAML)."""
    import base64
    import json
    return _B64 + base64.b64encode(json.dumps(data).encode()).decode()


def decode_metadata(text: str) -> str:
    """The JSON text that `encode_metadata` wrapped."""
    import base64
    if not text.startswith(_B64):
        raise ModelError('launch_metadata', text[:40], f'expected "{_B64}..." as '
                         'encode_metadata writes it')
    return base64.b64decode(text[len(_B64):]).decode()


class BagWriter:
    """Serialized messages in, one rosbag2 MCAP bag out."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists: rosbag2 will not overwrite a bag')
        self.store = typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str) -> None:
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype,
                                                                 typestore=self.store)
            self.counts[topic] = 0

    def set_custom_data(self, key: str, value: str) -> None:
        """A string in the bag's metadata.yaml (`custom_data`), as rosbag2 keeps them."""
        self.writer.set_custom_data(key, value)

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[topic], stamp_ns, data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put everything written so far on disk as complete MCAP chunks, so that a crash (even
        SIGKILL) loses at most what came since: `recover()` rebuilds the bag from them.

        rosbags (pinned) keeps the pending chunk in memory until it reaches 1 MiB; this closes
        it early through its MCAP storage writer."""
        storage: Any = self.writer.storage  # (rosbags' MCAP writer: its chunk is not public)
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def close(self) -> None:
        self.writer.close()


def recover(damaged: Path, out: Path) -> dict[str, int]:
    """Rebuild a complete bag at `out` from the MCAP chunks of a bag whose recorder died
    before closing it (no summary, no metadata.yaml), as `ros2 bag reindex` would; returns
    the message count per topic.

    Raises:
        FileNotFoundError: no .mcap file in `damaged`.
        FileExistsError: `out` exists.
    """
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    files = sorted(Path(damaged).glob('*.mcap'))
    if not files:
        raise FileNotFoundError(f'{damaged}: no .mcap file to recover')
    bag = BagWriter(out)
    try:
        with files[0].open('rb') as f:
            try:
                for schema, channel, message in NonSeekingReader(f).iter_messages(
                        log_time_order=False):
                    if schema is None:  # (a channel without a type cannot be replayed)
                        continue
                    bag.add_topic(channel.topic, schema.name)
                    bag.write(channel.topic, message.log_time, message.data)
            except (McapError, EOFError, ValueError):
                pass  # the truncated tail: what was complete is kept
    finally:
        bag.close()
    return dict(bag.counts)

"""Where a node process's CPU goes, callback by callback (`hct-rov bench graph --callbacks`).

With HCT_ROV_CALLBACK_CPU set to a directory, `common.run` installs a `CallbackCpu` before it
builds the nodes: every subscription's and timer's callback they create is then timed with
`time.thread_time`, the CPU of the thread that runs it while it is inside the callback (the
messages it builds and publishes included; the executor's taking and converting of the
message it answers, and the middleware's own threads, not). When the process stops it writes
DIR/<node>-<pid>.json:

    {"node": the node's name (control_container for several), "process_cpu_s": the process's
     user + system time [s], "wall_s": both since the accounting began (before the nodes are
     built), "callbacks": {"NODE: sub TOPIC" or "NODE: timer NAME (PERIOD s)":
     [calls, cpu_s]}}
"""

from __future__ import annotations

import json
import os
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rclpy.node import Node

#: The directory to write to; unset (the default), nothing is timed.
ENV = 'HCT_ROV_CALLBACK_CPU'


class CallbackCpu:
    """Times the callbacks of the nodes built from now on in this process."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.totals: dict[str, list[float]] = {}
        self._wall0, self._cpu0 = time.monotonic(), _process_cpu()
        self._originals = (Node.create_subscription, Node.create_timer)
        subscribe, every = self._originals
        timed = self._timed

        def create_subscription(node, msg_type, topic, callback, *args, **kwargs):
            return subscribe(node, msg_type, topic,
                             timed(f'{node.get_name()}: sub {topic}', callback), *args, **kwargs)

        def create_timer(node, period, callback, *args, **kwargs):
            name = getattr(callback, '__name__', 'callback')
            return every(node, period,
                         timed(f'{node.get_name()}: timer {name} ({period:g} s)', callback),
                         *args, **kwargs)
        Node.create_subscription, Node.create_timer = create_subscription, create_timer  # type: ignore[method-assign,assignment]

    def _timed(self, label: str, callback: Callable) -> Callable:
        entry = self.totals.setdefault(label, [0, 0.0])
        clock = time.thread_time

        # (*args: rclpy hands a subscription's callback the message alone, as it does the
        # callbacks wrapped here, once it has seen that the wrapper takes one argument.)
        def timed_callback(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return callback(*args, **kwargs)
            finally:
                entry[0] += 1
                entry[1] += clock() - t0
        return timed_callback

    def write(self, node: str) -> Path:
        """Stop timing new callbacks and write the figures so far; returns the file."""
        Node.create_subscription, Node.create_timer = self._originals  # type: ignore[method-assign]
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / f'{node}-{os.getpid()}.json'
        path.write_text(json.dumps({
            'node': node, 'process_cpu_s': _process_cpu() - self._cpu0,
            'wall_s': time.monotonic() - self._wall0, 'callbacks': self.totals}))
        return path


def _process_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def read(directory: Path) -> dict[str, dict[str, Any]]:
    """The files a run wrote, by node: {node: the file's figures}."""
    return {data['node']: data for data in
            (json.loads(p.read_text()) for p in sorted(Path(directory).glob('*.json')))}

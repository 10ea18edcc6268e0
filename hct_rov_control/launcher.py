"""`hct-rov launch`: every node as its own process, the way `ros2 launch` would (no rclpy here).

`NODES` is the one place that lists the graph: launch/hct_rov.launch.py imports it on a real
ROS install, so the two cannot drift.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from hct_rov_control.messages import GRAPH_TOPICS, absolute_topic
from hct_rov_control.rosenv import ros_environment


@dataclass(frozen=True)
class NodeSpec:
    """One node: its executable (`ros2 run hct_rov <executable>`), the module whose main() it
    is, and whether it is the mock hardware (left out when real drivers run instead)."""

    executable: str
    module: str
    mock_hardware: bool = False


NODES: tuple[NodeSpec, ...] = (
    NodeSpec('mock_hardware_node', 'hct_rov_sim.mock_hardware_node', mock_hardware=True),
    NodeSpec('estimator_node', 'hct_rov_control.nodes.estimator_node'),
    NodeSpec('allocator_node', 'hct_rov_control.nodes.allocator_node'),
    NodeSpec('trajectory_node', 'hct_rov_control.nodes.trajectory_node'),
)


#: With `compose`, the control nodes in one process (hct_rov_control/nodes/control_container.py).
CONTAINER = NodeSpec('control_container', 'hct_rov_control.nodes.control_container')
COMPOSED = ('estimator_node', 'allocator_node', 'trajectory_node')

#: Nodes that exit with 0 only when asked to finish (a simulated duration, a mission flown):
#: their end is the launch's end.
SHUTDOWN_ON_EXIT = ('mock_hardware_node', 'trajectory_node', 'control_container')


def composed_parameters(per_node: Mapping[str, Mapping[str, object]]) -> dict[str, object]:
    """The parameters of the composed nodes as one set: rcl applies a process's `-p` overrides
    to every node in it, so two nodes cannot be given different values of one name.

    Raises:
        ValueError: two composed nodes would need different values of one parameter (names
            both, and the values).
    """
    merged: dict[str, object] = {}
    owner: dict[str, str] = {}
    for node in COMPOSED:
        for name, value in per_node.get(node, {}).items():
            if name in merged and merged[name] != value:
                raise ValueError(f'compose: {owner[name]} needs {name}={merged[name]!r} and '
                                 f'{node} needs {name}={value!r}; one process gives its nodes '
                                 'one value (run them as separate nodes)')
            merged[name], owner[name] = value, node
    return merged

#: Started by `--record`; it records every topic, so it starts first and stops last.
RECORDER = NodeSpec('recorder_node', 'hct_rov_control.nodes.recorder_node')
RECORDER_READY_TIMEOUT = 20.0  #: [s] of wall time


def node_parameters(spec: NodeSpec, mission: Path | None, use_sim_time: bool,
                    graph: Sequence[NodeSpec] = ()) -> dict[str, object]:
    """Per-node parameters on top of the parameters file (the launch file uses this too).

    With `use_sim_time` the mock hardware is the /clock source and every other node of
    `graph` (the nodes launched together) follows it: the mock's first step waits for all of
    their /clock subscriptions, one per node (the container's nodes have one each), and a
    recorder's second one, which it makes once it hears the rest of the graph (`ready_nodes`).
    """
    params: dict[str, object] = {}
    if use_sim_time:
        params['publish_clock' if spec.mock_hardware else 'use_sim_time'] = True
        if spec.mock_hardware and graph:
            params['clock_subscribers'] = sum(len(COMPOSED) if s is CONTAINER else
                                              2 if s is RECORDER else 1
                                              for s in graph if not s.mock_hardware)
    if mission is not None and spec.executable == 'trajectory_node':
        params['mission_file'] = str(mission)
    return params


class Launcher:
    """Starts the nodes, prefixes their output, respawns crashed ones, stops them all."""

    def __init__(self, config: Path, namespace: str = '/hct_rov', mission: Path | None = None,
                 use_sim_time: bool = False, network: bool = False, domain_id: int = 0,
                 mock_hardware: bool = True, respawn_limit: int = 3,
                 out: TextIO = sys.stdout, record: Path | None = None,
                 overrides: dict[str, dict[str, object]] | None = None,
                 without: tuple[str, ...] = (), stop_on_failure: bool = False,
                 compose: bool = False) -> None:
        """`overrides`: extra parameters per executable, on top of node_parameters();
        `without`: executables to leave out (a scenario without estimator_node);
        `stop_on_failure`: end the launch when a node fails past its respawn limit;
        `compose`: run estimator_node, allocator_node and trajectory_node in one process
        (control_container), their overrides merged (composed_parameters)."""
        self.config = Path(config).resolve()
        self.namespace = namespace
        self.mission = Path(mission).resolve() if mission else None
        self.use_sim_time = use_sim_time
        self.env = ros_environment(domain_id, network=network)
        # Each node ties its life to this process (nodes/common.py: die_with_launcher).
        self.env['HCT_ROV_LAUNCHER_PID'] = str(os.getpid())
        unknown = set(without) - {s.executable for s in NODES}
        if unknown:
            raise ValueError(f'without: unknown node(s) {sorted(unknown)}')
        self.specs = [s for s in NODES if (mock_hardware or not s.mock_hardware)
                      and s.executable not in without]
        self.overrides = dict(overrides or {})
        if compose:
            if set(without) & set(COMPOSED):
                raise ValueError(f'compose: the container runs all of {", ".join(COMPOSED)}; '
                                 f'without {sorted(set(without) & set(COMPOSED))} it cannot')
            per_node = {spec.executable: {**node_parameters(spec, self.mission, use_sim_time),
                                          **self.overrides.get(spec.executable, {})}
                        for spec in NODES if spec.executable in COMPOSED}
            self.overrides[CONTAINER.executable] = composed_parameters(per_node)
            self.specs = [s for s in self.specs if s.executable not in COMPOSED] + [CONTAINER]
        self.composed = compose
        self.record = Path(record).resolve() if record else None
        if self.record is not None:
            self.specs.append(RECORDER)
        self.respawn_limit = respawn_limit
        self.out = out
        self.procs: dict[str, subprocess.Popen] = {}
        self.restarts = {s.executable: 0 for s in self.specs}
        self.finished: set[str] = set()   #: nodes that exited with 0
        self.failed: dict[str, int] = {}  #: nodes past their respawn limit: exit code
        self.stop_on_failure = stop_on_failure
        self._lock = threading.Lock()
        self._recording = threading.Event()
        self._stopping = False
        self._interrupted = False

    def metadata(self) -> str:
        """What each node is started with (the parameters file's text and the parameters on
        top of it), for the bag: `hct-rov replay` reruns the control core with it."""
        from hct_rov_control.recording import encode_metadata  # rosbags: only when recording

        nodes = {spec.executable: {**node_parameters(spec, self.mission, self.use_sim_time,
                                                     self.specs),
                                   **self.overrides.get(spec.executable, {})}
                 for spec in self.specs if spec is not RECORDER}
        if CONTAINER.executable in nodes:  # each composed node was given all of them
            shared = nodes.pop(CONTAINER.executable)
            nodes.update({name: dict(shared) for name in COMPOSED})
        return encode_metadata({'config': str(self.config), 'config_text': self.config.read_text(),
                                'namespace': self.namespace, 'nodes': nodes})

    def node_names(self) -> list[str]:
        """The ROS names of the nodes launched, the recorder's aside (relative)."""
        return [name for spec in self.specs if spec is not RECORDER
                for name in (COMPOSED if spec is CONTAINER else (spec.executable,))]

    def say(self, name: str, line: str) -> None:
        with self._lock:
            self.out.write(f'[{name}] {line}\n')
            self.out.flush()

    def _start(self, spec: NodeSpec) -> None:
        ros_args = ['--ros-args', '--params-file', str(self.config), '-r', f'__ns:={self.namespace}']
        params = node_parameters(spec, self.mission, self.use_sim_time, self.specs)
        if spec is RECORDER:
            params['output'] = str(self.record)
            params['launch_metadata'] = self.metadata()
            params['known_topics'] = [f'{absolute_topic(t, self.namespace)}={kind}'
                                      for t, kind in GRAPH_TOPICS.items()]
            if self.use_sim_time:
                params['ready_nodes'] = [absolute_topic(name, self.namespace)
                                         for name in self.node_names()]
        params.update(self.overrides.get(spec.executable, {}))
        for name, value in params.items():
            ros_args += ['-p', f'{name}:={str(value).lower() if isinstance(value, bool) else value}']
        proc = subprocess.Popen([sys.executable, '-m', spec.module, *ros_args], env=self.env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                bufsize=1, start_new_session=True)
        self.procs[spec.executable] = proc
        threading.Thread(target=self._pump, args=(spec.executable, proc), daemon=True).start()
        self.say('launcher', f'started {spec.executable} (pid {proc.pid})')

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None  # (started with stdout=PIPE)
        for line in proc.stdout:
            if name == RECORDER.executable and 'recording ' in line:
                self._recording.set()
            self.say(name, line.rstrip('\n'))

    def start(self) -> None:
        # The recorder first, subscribed to the graph's topics before any node publishes: a
        # bag then holds the run from its first message, which `hct-rov replay` needs.
        first = [s for s in self.specs if s is RECORDER]
        for spec in first + [s for s in self.specs if s is not RECORDER]:
            self._start(spec)
            if spec is RECORDER and not self._recording.wait(RECORDER_READY_TIMEOUT):
                self.say('launcher', f'recorder_node not ready within '
                                     f'{RECORDER_READY_TIMEOUT:g} s: starting the nodes anyway '
                                     '(the bag may miss their first messages)')

    def supervise_once(self) -> bool:
        """Respawn a node that died, up to the limit, and say so either way.

        A node that exits with 0 has finished and is not respawned. Returns False when the
        launch is over: a node of `SHUTDOWN_ON_EXIT` finished (the mock hardware's
        `sim_duration`, trajectory_node's `exit_after_mission`), as `on_exit=Shutdown()` in
        ros2 launch.
        """
        for spec in self.specs:
            name = spec.executable
            code = self.procs[name].poll()
            if code is None or self._stopping or name in self.finished or name in self.failed:
                continue
            if code == 0:
                self.finished.add(name)
                if name in SHUTDOWN_ON_EXIT:
                    self.say('launcher', f'{name} finished: stopping the launch')
                    return False
                self.say('launcher', f'{name} finished (exit 0); not restarting it')
                continue
            if self.restarts[name] < self.respawn_limit:
                self.restarts[name] += 1
                self.say('launcher', f'{name} exited with {code}; respawning '
                                     f'({self.restarts[name]}/{self.respawn_limit})')
                self._start(spec)
            else:
                self.failed[name] = code
                self.say('launcher', f'{name} exited with {code}; respawn limit '
                                     f'{self.respawn_limit} reached, not restarting')
                if self.stop_on_failure:
                    return False
        return True

    def stop(self, timeout: float = 10.0) -> None:
        """SIGINT every node, as Ctrl-C does, then SIGKILL what is left after `timeout` [s]."""
        self._stopping = True
        # The recorder goes last, so that it sees the others' final messages.
        order = sorted(self.procs.items(), key=lambda item: item[0] == RECORDER.executable)
        for name, proc in order:
            if name == RECORDER.executable:
                time.sleep(0.5)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for name, proc in order:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.say('launcher', f'{name} did not stop within {timeout:g} s; killing it')
                proc.kill()
                proc.wait()
        self.say('launcher', 'all nodes stopped')

    def interrupt(self, signum: int = signal.SIGINT, frame: object = None) -> None:
        """Ctrl-C's and SIGTERM's handler during `run`: a flag the loop reads, rather than an
        exception wherever the main thread happens to be (half-way through starting a node,
        say). A plain assignment: a second signal may land inside it, and a lock taken here
        (a threading.Event's) would then wait for itself forever (nodes/stop.py)."""
        self._interrupted = True

    def run(self, duration: float | None = None) -> int:
        """Start, supervise until Ctrl-C, SIGTERM, `duration` [s] or the end of the simulation,
        then stop everything."""
        self._interrupted = False
        previous = {sig: signal.signal(sig, self.interrupt)
                    for sig in (signal.SIGINT, signal.SIGTERM)}
        end = None if duration is None else time.monotonic() + duration
        try:
            self.start()
            while not self._interrupted and (end is None or time.monotonic() < end) and \
                    self.supervise_once():
                time.sleep(0.2)
            if self._interrupted:
                self.say('launcher', 'stopping')
        finally:
            self.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return 0

"""`hct-rov launch`: the whole graph as processes, respawn, clean stop; the launch file mirrors it."""

from __future__ import annotations

import ast
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from hct_rov_control.launcher import COMPOSED, CONTAINER, NODES, RECORDER, Launcher
from hct_rov_control.rosenv import FASTDDS_LOCALHOST_PROFILE, FASTDDS_PROFILES_VARIABLE
from hct_rov_msgs.msg import AllocationResult, ThrusterCommand, TrajectorySetpoint

from conftest import REPO, hct_rov, in_move_after


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_launch_runs_the_graph_respawns_and_stops_cleanly(processes, peer, lirmm):
    """The whole graph on the mock hardware; the allocator is SIGKILLed in the middle of a move:
    the hardware holds, the launcher respawns it, and the vehicle still ends at the goal."""
    allocations, poses, refs, truth = [], [], [], []
    peer.node.create_subscription(AllocationResult, '/hct_rov/allocation', allocations.append, 50)
    peer.node.create_subscription(PoseWithCovarianceStamped, '/hct_rov/estimated_pose',
                                  poses.append, 50)
    peer.node.create_subscription(TrajectorySetpoint, '/hct_rov/reference', refs.append, 50)
    peer.node.create_subscription(Odometry, '/hct_rov/ground_truth', truth.append, 50)
    launcher, lines, reader = processes.launch()

    def pids():
        found = {}
        for line in lines:
            m = re.match(r'\[launcher\] started (\w+) \(pid (\d+)\)', line)
            if m:
                found.setdefault(m.group(1), []).append(int(m.group(2)))
        return found

    ok = lambda: any(a.status == AllocationResult.STATUS_OK for a in allocations)  # noqa: E731
    assert peer.spin_until(lambda: ok() and len(poses) > 10, timeout=60), \
        ''.join(lines[-30:])
    first = pids()
    assert set(first) == {n.executable for n in NODES}
    assert all(line.startswith('[') for line in lines)  # every line says whose it is

    goal = lirmm.home + np.array([0.0, 0.0, -0.3, 0.0, 0.0, 0.0])
    assert peer.spin_until(lambda: refs, timeout=10)
    held_segment = refs[-1].segment
    client = processes.python('-m', 'hct_rov_control.cli', 'goal', *map(str, goal), '--duration',
                              '6', '--wait', '--timeout', '120')
    assert peer.spin_until(in_move_after(refs, held_segment), timeout=60)
    before_kill = len(lines)
    os.kill(first['allocator_node'][0], signal.SIGKILL)
    assert peer.spin_until(lambda: len(pids().get('allocator_node', [])) == 2,
                           timeout=30), ''.join(lines[-30:])
    assert any('allocator_node exited with -9; respawning (1/3)' in line for line in lines)
    # Meanwhile the hardware held safely: no command for 0.5 s, thrusters off, winches braked.
    assert peer.spin_until(lambda: any(
        line.startswith('[mock_hardware_node]') and 'holding: ' in line and 'older than' in line
        for line in lines[before_kill:]), timeout=30), \
        ''.join(line for line in lines[before_kill:] if not line.startswith('[estimator_node]'))
    allocations.clear()
    # Allocating again: within every bound, at one or not (a cable the bounce left slack is
    # left out, and the three others may then sit at a bound: see the end of this test).
    # On failure, what the peer got and what the graph said: a CI failure here (30 s without
    # an OK, on d179235) left nothing to go on and did not recur in 25 runs, 16 of them loaded.
    allocating = (AllocationResult.STATUS_OK, AllocationResult.STATUS_SATURATED)
    assert peer.spin_until(lambda: any(a.status in allocating for a in allocations),
                           timeout=60), (
        sorted({(a.status, a.status_text) for a in allocations}),
        ''.join(line for line in lines[before_kill:] if not line.startswith('[estimator_node]')))
    # The respawned allocator picks the move up where the reference is: the mission ends.
    assert peer.spin_until(lambda: client.poll() is not None, timeout=60)
    out, err = client.communicate()
    assert client.returncode == 0 and 'arrived' in out, (out, err)

    def at_goal() -> bool:
        p = truth[-1].pose.pose.position if truth else None
        return p is not None and np.linalg.norm(np.array([p.x, p.y, p.z]) - goal[:3]) < 0.01
    assert peer.spin_until(at_goal, timeout=30), truth[-1].pose.pose.position
    # Out of the hold the thrusters spin up from rest and the winches take up the slack the
    # vehicle's bounce left: no thruster may be taken for failed (health.arming_time and
    # telemetry_latency). A cable can truly go slack under its command in that transient, and
    # is then left out: three cables finish (docs/faults.md).
    assert not [line for line in lines if re.search(r'\bt\d+ failed: ', line)], \
        ''.join(line for line in lines[before_kill:] if not line.startswith('[estimator_node]'))

    launcher.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 30
    while launcher.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the reader thread keeps draining the pipe meanwhile
    reader.join(timeout=5)
    assert launcher.returncode == 0
    assert any('all nodes stopped' in line for line in lines)
    time.sleep(0.5)
    every = [pid for group in pids().values() for pid in group]
    assert not [pid for pid in every if alive(pid)]  # no orphans


def test_launch_file_uses_the_launcher_node_table():
    source = (REPO / 'launch' / 'hct_rov.launch.py').read_text()
    tree = ast.parse(source)
    imports = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
               for a in n.names}
    assert ('hct_rov_control.launcher', 'NODES') in imports
    assert ('hct_rov_control.launcher', 'node_parameters') in imports
    assert "DeclareLaunchArgument('use_mock_hardware'" in source
    assert "DeclareLaunchArgument('compose'" in source
    setup = (REPO / 'setup.py').read_text()
    for node in (*NODES, CONTAINER):
        assert f"'{node.executable}': '{node.module}:main'" in setup


def test_launch_refuses_a_bad_config(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text((REPO / 'config' / 'lirmm_pool.yaml').read_text().replace(
        'force_max: 60.0', 'force_max: -80.0'))
    proc = hct_rov('launch', '--config', str(bad), '--duration', '1')
    assert proc.returncode == 2
    assert 'thrusters.force_min: min -70.0 > max -80.0' in proc.stderr
    assert 'started' not in proc.stdout


def test_every_process_the_wrapper_starts_discovers_on_localhost_only(tmp_path, ros_env):
    """From ./hct-rov down to each node: LOCALHOST discovery even when the caller's shell does
    not set it (the guarantee that no discovery packet leaves loopback), and one domain id.
    The test's own domain is passed in: the checkout's default one may be running a demo.
    Each node also has the Fast DDS profile of localhost runs (config/fastdds_localhost.xml),
    which Fast DDS parses without an error (a bad one prints "XMLPARSER Error")."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
                        FASTDDS_PROFILES_VARIABLE)}
    env['ROS_DOMAIN_ID'] = ros_env['ROS_DOMAIN_ID']
    proc = subprocess.Popen(['bash', str(REPO / 'hct-rov'), 'launch', '--duration', '8'], env=env,
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    seen, output = {}, []
    try:
        for line in proc.stdout:
            output.append(line)
            m = re.match(r'\[launcher\] started (\w+) \(pid (\d+)\)', line)
            if m:
                for _ in range(50):  # until the child has exec'd its node
                    if b'hct_rov' in open(f'/proc/{m.group(2)}/cmdline', 'rb').read():
                        break
                    time.sleep(0.05)
                environ = open(f'/proc/{m.group(2)}/environ', 'rb').read().split(b'\0')
                seen[m.group(1)] = dict(e.decode().split('=', 1) for e in environ if b'=' in e)
            if len(seen) == len(NODES):
                break
        output += proc.stdout.readlines()
    finally:
        proc.wait(timeout=60)
    assert set(seen) == {n.executable for n in NODES}
    for name, child in seen.items():
        assert child.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST', (name, sorted(child))
        assert child['ROS_DOMAIN_ID'] == ros_env['ROS_DOMAIN_ID'], name
        assert 'ROS_STATIC_PEERS' not in child, name
        assert child.get(FASTDDS_PROFILES_VARIABLE) == str(FASTDDS_LOCALHOST_PROFILE), name
    assert proc.returncode == 0
    assert not [line for line in output if 'XMLPARSER' in line], ''.join(output)[-3000:]


def test_no_node_outlives_a_killed_launcher(processes):
    """SIGKILL gives the launcher no chance to stop its nodes: the kernel does (PDEATHSIG)."""
    launcher = subprocess.Popen([sys.executable, '-m', 'hct_rov_control.cli', 'launch'],
                                env=processes.env, cwd=REPO, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    processes.started.append(launcher)
    pids = []
    for line in launcher.stdout:
        m = re.match(r'\[launcher\] started (\w+) \(pid (\d+)\)', line)
        if m:
            pids.append(int(m.group(2)))
        if len(pids) == len(NODES):
            break
    time.sleep(2.0)
    launcher.kill()
    launcher.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(running(p) for p in pids):
        time.sleep(0.2)
    assert not [p for p in pids if running(p)]


def running(pid: int) -> bool:
    """Alive and not a zombie (the nodes were the killed launcher's children, not ours)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


ROS_LOG_LINE = re.compile(r'^\[(DEBUG|INFO|WARN|ERROR)\] \[\d+\.\d+\] \[[\w.]+\]: ')


def test_every_node_exits_0_on_sigint_whatever_it_is_doing(processes, peer):
    """Ctrl-C at a random moment of a running graph (the mock driving it, so every timer and
    subscription is busy), reaching each process twice as a terminal and ros2 launch deliver
    it: every node exits 0, and its stderr holds only its own log lines (no traceback, no
    "Exception ignored", no rcl error)."""
    modules = [spec.module for spec in NODES]
    names = {spec.executable for spec in NODES}
    rng = np.random.default_rng(7)
    for trial in range(3):
        nodes = [processes.node(module, '-r', '__ns:=/hct_rov') for module in modules]
        # Up first: a fixed wait is not enough on a loaded machine (measured with two CPU
        # hogs: 2.8 to 4.7 s to import and build the four nodes), and a signal in the middle
        # of `import pinocchio` is Python's KeyboardInterrupt, not a node's stop.
        assert peer.spin_until(lambda: names <= {
            n for n, ns in peer.node.get_node_names_and_namespaces() if ns == '/hct_rov'},
            timeout=60), trial
        time.sleep(rng.uniform(0.0, 1.0))  # in the middle of something
        assert all(node.poll() is None for node in nodes)
        for node in nodes:
            node.send_signal(signal.SIGINT)
        time.sleep(rng.uniform(0.0, 0.05))
        for node in nodes:
            if node.poll() is None:
                node.send_signal(signal.SIGINT)
        for module, node in zip(modules, nodes):
            try:
                _, err = node.communicate(timeout=20)
            except subprocess.TimeoutExpired:  # where it is stuck (nodes/stop.py), then fail
                node.send_signal(signal.SIGUSR1)
                time.sleep(1.0)
                node.kill()
                _, err = node.communicate()
                pytest.fail(f'trial {trial}: {module} did not stop within 20 s of two SIGINTs; '
                            f'its stacks and stderr:\n{err[-6000:]}')
            assert node.returncode == 0, (trial, module, err[-2000:])
            stray = [line for line in err.splitlines() if line and not ROS_LOG_LINE.match(line)]
            assert stray == [], (trial, module, stray[:20])


def test_a_node_says_where_it_is_on_sigusr1_and_runs_on(processes, peer):
    """SIGUSR1 writes every thread's Python stack to a node's stderr (what the Ctrl-C test
    reads from a node that does not stop) and the node runs on; SIGINT then stops it, exit 0."""
    node = processes.node('hct_rov_control.nodes.allocator_node', '-r', '__ns:=/hct_rov')
    assert peer.spin_until(lambda: ('allocator_node', '/hct_rov') in
                           peer.node.get_node_names_and_namespaces(), timeout=60)
    node.send_signal(signal.SIGUSR1)
    time.sleep(0.5)
    assert node.poll() is None
    node.send_signal(signal.SIGINT)
    _, err = node.communicate(timeout=20)
    assert node.returncode == 0, err[-2000:]
    assert 'most recent call first' in err and 'in run' in err, err[-2000:]


def _catches_sigterm(pid: int) -> bool:
    """The process has a handler of its own for SIGTERM (Python's default has none)."""
    with open(f'/proc/{pid}/status') as f:
        caught = next(line for line in f if line.startswith('SigCgt:')).split()[1]
    return bool(int(caught, 16) >> (signal.SIGTERM - 1) & 1)


def _run_nested(handler) -> bool:
    """Call `handler` with a second call of it at each line it runs (one level deep), as a
    second signal landing while the first one's handler runs does; False if that blocks."""
    def nested() -> None:
        inner = [False]

        def tracer(frame, event, arg):
            if event == 'line' and not inner[0]:
                inner[0] = True
                try:
                    handler(signal.SIGINT, None)
                finally:
                    inner[0] = False
            return tracer
        sys.settrace(tracer)
        try:
            handler(signal.SIGINT, None)
        finally:
            sys.settrace(None)
    thread = threading.Thread(target=nested, daemon=True)
    thread.start()
    thread.join(timeout=5.0)
    return not thread.is_alive()


def test_the_stop_handler_returns_when_a_second_signal_lands_inside_it(monkeypatch):
    """A terminal's Ctrl-C and ros2 launch's reach a node twice, the kernel's PDEATHSIG may
    come too: the handler must return when run again inside itself. The threading.Event it
    replaced did not (its lock held by the outer call): a trajectory_node orphaned by the
    killed-launcher test sat in Event.set inside Event.set for an hour."""
    from hct_rov_control.nodes import stop

    monkeypatch.setattr(stop, '_requested', False)
    assert _run_nested(stop.ask_to_stop) and stop.requested()
    # The launcher's own (hct-rov launch, and every graph run of the CLI) is as re-entrant.
    launcher = Launcher.__new__(Launcher)
    launcher._interrupted = False
    assert _run_nested(launcher.interrupt) and launcher._interrupted
    # The check can fail: the Event's set() does block so.
    event = threading.Event()
    assert not _run_nested(lambda *_: event.set())


def test_a_node_asked_to_stop_during_its_imports_exits_0_without_starting(processes):
    """Ctrl-C in the seconds a node spends importing: caught from the module's first line, so
    the node exits 0 without starting, and neither prints a traceback nor loses the signal
    and runs on (which Python's own handler did once in 40 under load)."""
    import importlib.util

    for spec in [*NODES, CONTAINER, RECORDER]:
        # The catch comes before any other import (pinocchio alone takes a second).
        tree = ast.parse(Path(importlib.util.find_spec(spec.module).origin).read_text())
        body = [n for n in tree.body if not (isinstance(n, ast.Expr) and
                                             isinstance(n.value, ast.Constant))]
        body = [n for n in body if not (isinstance(n, ast.ImportFrom) and n.module == '__future__')]
        assert ast.unparse(body[0]) == 'from hct_rov_control.nodes.stop import ' \
            'catch_stop_signals_early', spec.module
        assert ast.unparse(body[1]) == f"catch_stop_signals_early(__name__, '{spec.executable}')"
        node = processes.node(spec.module, '-r', '__ns:=/hct_rov')
        deadline = time.monotonic() + 30
        while not _catches_sigterm(node.pid):
            assert node.poll() is None and time.monotonic() < deadline, spec.module
            time.sleep(0.001)
        node.send_signal(signal.SIGINT)
        _, err = node.communicate(timeout=60)
        assert node.returncode == 0, (spec.module, err[-2000:])
        # Nothing started: not a log line, let alone a traceback.
        assert err.strip() == '', (spec.module, err[-2000:])


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_the_control_container_runs_the_three_nodes_in_one_process(processes, peer):
    """control_container on the mock: the three nodes under their own names, the chain flowing
    (each command answers a winch sample), and Ctrl-C ends it with 0 and nothing on stderr."""
    mock = processes.node(NODES[0].module, '-r', '__ns:=/hct_rov')
    box = processes.node(CONTAINER.module, '-r', '__ns:=/hct_rov')
    n = peer.node
    commands, encoders = [], []
    n.create_subscription(ThrusterCommand, '/hct_rov/thrusters/command', commands.append, 100)
    n.create_subscription(JointState, '/hct_rov/winches/encoders', encoders.append, 100)

    def answered():
        samples = {_ns(e.header.stamp) for e in encoders}
        return [c for c in commands if _ns(c.sample_stamp) in samples]
    assert peer.spin_until(lambda: len(answered()) > 20, timeout=40)
    names = {name for name, ns in n.get_node_names_and_namespaces() if ns == '/hct_rov'}
    assert set(COMPOSED) <= names
    # One command per sample, never one answering an older sample again. The one repeat
    # allowed is the allocator's late step: an estimate over 1.5 periods late (a loaded
    # machine: 2 of 21 in one CI run) makes it step again on the last one, whose sample
    # stamp the command then carries.
    answers = [_ns(c.sample_stamp) for c in answered()]
    assert all(b >= a for a, b in zip(answers, answers[1:])), answers
    assert len(set(answers)) >= 0.75 * len(answers), answers
    for proc in (box, mock):
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err[-2000:]
        stray = [line for line in err.splitlines() if line and not ROS_LOG_LINE.match(line)]
        assert stray == [], stray[:20]


def test_compose_refuses_overrides_its_nodes_cannot_share(tmp_path):
    """One process gives its nodes one value of a name: two different ones are refused with
    both nodes and values named, before anything starts."""
    config = REPO / 'config' / 'lirmm_pool.yaml'
    with pytest.raises(ValueError, match=r"estimator_node needs rate=50\.0 and allocator_node "
                                         r"needs rate=100\.0"):
        Launcher(config, compose=True, overrides={'estimator_node': {'rate': 50.0},
                                                  'allocator_node': {'rate': 100.0}})
    with pytest.raises(ValueError, match='without'):
        Launcher(config, compose=True, without=('estimator_node',))
    launcher = Launcher(config, compose=True, mission=REPO / 'config' / 'missions' / 'paper.yaml',
                        overrides={'allocator_node': {'mode': 'rov'}})
    assert [s.executable for s in launcher.specs] == ['mock_hardware_node', 'control_container']
    shared = launcher.overrides['control_container']
    assert shared['mode'] == 'rov' and shared['mission_file'].endswith('paper.yaml')

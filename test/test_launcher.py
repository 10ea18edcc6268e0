"""`hct-rov launch`: the whole graph as processes, respawn, clean stop; the launch file mirrors it."""

from __future__ import annotations

import ast
import os
import re
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseWithCovarianceStamped

from hct_rov_control.launcher import NODES
from hct_rov_msgs.msg import AllocationResult

from conftest import REPO, hct_rov


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_launch_runs_the_graph_respawns_and_stops_cleanly(processes, peer):
    allocations, poses = [], []
    peer.node.create_subscription(AllocationResult, '/hct_rov/allocation', allocations.append, 50)
    peer.node.create_subscription(PoseWithCovarianceStamped, '/hct_rov/estimated_pose',
                                  poses.append, 50)
    launcher = subprocess.Popen([sys.executable, '-m', 'hct_rov_control.cli', 'launch'],
                                env=processes.env, cwd=REPO, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    processes.started.append(launcher)
    lines: list[str] = []
    os.set_blocking(launcher.stdout.fileno(), False)

    def read():
        while True:
            line = launcher.stdout.readline()
            if not line:
                return
            lines.append(line)

    def pids():
        found = {}
        for line in lines:
            m = re.match(r'\[launcher\] started (\w+) \(pid (\d+)\)', line)
            if m:
                found.setdefault(m.group(1), []).append(int(m.group(2)))
        return found

    ok = lambda: any(a.status == AllocationResult.STATUS_OK for a in allocations)  # noqa: E731
    assert peer.spin_until(lambda: (read(), ok() and len(poses) > 10)[1], timeout=60), \
        ''.join(lines[-30:])
    first = pids()
    assert set(first) == {n.executable for n in NODES}
    assert all(line.startswith('[') for line in lines)  # every line says whose it is

    os.kill(first['allocator_node'][0], signal.SIGKILL)
    assert peer.spin_until(lambda: (read(), len(pids().get('allocator_node', [])) == 2)[1],
                           timeout=30), ''.join(lines[-30:])
    assert any('allocator_node exited with -9; respawning (1/3)' in line for line in lines)
    allocations.clear()
    assert peer.spin_until(lambda: (read(), ok())[1], timeout=30)

    launcher.send_signal(signal.SIGINT)
    launcher.wait(timeout=30)
    read()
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
    setup = (REPO / 'setup.py').read_text()
    for node in NODES:
        assert f"'{node.executable}': '{node.module}:main'" in setup


def test_launch_refuses_a_bad_config(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text((REPO / 'config' / 'lirmm_pool.yaml').read_text().replace(
        'force_max: 60.0', 'force_max: -80.0'))
    proc = hct_rov('launch', '--config', str(bad), '--duration', '1')
    assert proc.returncode == 2
    assert 'thrusters.force_min: min -70.0 > max -80.0' in proc.stderr
    assert 'started' not in proc.stdout

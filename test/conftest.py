"""Shared fixtures. ROS processes get localhost-only discovery and a domain id of their own."""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hct_rov_control.model import HctRovModel, load_model
from hct_rov_control.rosenv import fresh_domain_id, release_domain_id, ros_environment

REPO = Path(__file__).resolve().parent.parent
HELPERS = Path(__file__).resolve().parent / 'helpers'

# rclpy in this process (test peers) never discovers beyond the machine either. The session's
# own domain is held until the interpreter exits, then given back (no unclosed claim socket).
_SESSION_DOMAIN = fresh_domain_id()
atexit.register(release_domain_id, _SESSION_DOMAIN)
os.environ.update({k: v for k, v in ros_environment(_SESSION_DOMAIN).items()
                   if k.startswith(('ROS_', 'MPL', 'FASTRTPS_'))})


def hct_rov(*args: str, input: str | None = None, env: dict[str, str] | None = None,
            timeout: float = 300) -> subprocess.CompletedProcess:
    """Run the CLI as a user does: its own process, text output captured."""
    return subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', *args], cwd=REPO,
                          env=env, input=input, capture_output=True, text=True, timeout=timeout)


def hct_rov_concurrently(runs, jobs: int = 2, timeout: float = 600) -> list:
    """`hct_rov(*args)` for each of `runs`, `jobs` at a time, each in a ROS domain of its own
    (claimed, then given back): a graph in lockstep waits on its messages as much as it
    computes, so two share two cores in little more than the time of one."""
    from concurrent.futures import ThreadPoolExecutor

    def one(args):
        domain = fresh_domain_id()
        try:
            return hct_rov(*args, env=ros_environment(domain), timeout=timeout)
        finally:
            release_domain_id(domain)
    with ThreadPoolExecutor(jobs) as pool:
        return list(pool.map(one, runs))


#: mypy's run, started in the background when test_lint's test of it is collected.
MYPY = pytest.StashKey[subprocess.Popen]()


def pytest_collection_finish(session):
    if any(item.nodeid.endswith('test_lint.py::test_mypy_finds_nothing')
           for item in session.items):
        from test_lint import start_mypy
        session.config.stash[MYPY] = start_mypy()


def pytest_sessionfinish(session):
    proc = session.config.stash.get(MYPY, None)
    if proc is not None and proc.poll() is None:  # its test did not run (-x, a deselection)
        proc.kill()
        proc.communicate()

@pytest.fixture(scope='session')
def lirmm() -> HctRovModel:
    return load_model(REPO / 'config' / 'lirmm_pool.yaml')


@pytest.fixture
def ros_env():
    """Environment for one test's ROS processes: LOCALHOST discovery, a ROS_DOMAIN_ID no other
    live test session on this machine holds; given back when the test's processes are gone."""
    domain = fresh_domain_id()
    yield ros_environment(domain)
    release_domain_id(domain)


def in_move_after(refs: list, segment: int):
    """A condition for `Peer.spin_until`: the last reference received is 20-50 % into a
    segment after `segment`, i.e. in the goal's move. The hold of the first estimate has a
    progress of its own, and on a loaded machine a goal can come after it (measured: a kill
    meant for the middle of a move landed before the goal was sent)."""
    return lambda: bool(refs) and refs[-1].segment > segment and 0.2 < refs[-1].progress < 0.5


class Peer:
    """An rclpy node inside the test process, in the test's own ROS domain."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('test_peer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


class Processes:
    """Starts processes for one test and makes sure none outlives it."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.started: list[subprocess.Popen] = []

    def python(self, *args: str, **kwargs) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, *args], env=self.env, cwd=REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                **kwargs)
        self.started.append(proc)
        return proc

    def launch(self, *args: str):
        """`hct-rov launch ARGS`, the lines it prints, read as they come, and the thread that
        reads them (joined once the launcher has exited, every line is in)."""
        import threading

        proc = subprocess.Popen([sys.executable, '-m', 'hct_rov_control.cli', 'launch', *args],
                                env=self.env, cwd=REPO, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        self.started.append(proc)
        lines: list[str] = []
        # A thread with blocking reads hands over whole lines only; a non-blocking readline
        # can return half a line, which then matches nothing (a flaky CI failure).
        reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
        reader.start()
        return proc, lines, reader

    def helper(self, name: str, *args: str) -> subprocess.Popen:
        return self.python(str(HELPERS / name), *args)

    def node(self, module: str, *ros_args: str) -> subprocess.Popen:
        """Run a node's main() as its own process with the LIRMM parameters file."""
        return self.python('-m', module, '--ros-args', '--params-file',
                           str(REPO / 'config' / 'lirmm_pool.yaml'), *ros_args)

    def stop_all(self) -> None:
        for proc in self.started:
            if proc.poll() is None:
                proc.terminate()
        for proc in self.started:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture
def processes(ros_env):
    procs = Processes(ros_env)
    yield procs
    procs.stop_all()


@pytest.fixture
def peer(ros_env):
    p = Peer(int(ros_env['ROS_DOMAIN_ID']))
    yield p
    p.close()

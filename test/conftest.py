"""Shared fixtures. ROS processes get localhost-only discovery and a domain id of their own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hct_rov_control.model import HctRovModel, load_model
from hct_rov_control.rosenv import fresh_domain_id, ros_environment

REPO = Path(__file__).resolve().parent.parent
HELPERS = Path(__file__).resolve().parent / 'helpers'


@pytest.fixture(scope='session')
def lirmm() -> HctRovModel:
    return load_model(REPO / 'config' / 'lirmm_pool.yaml')


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for one test's ROS processes: LOCALHOST discovery, a fresh ROS_DOMAIN_ID."""
    return ros_environment(fresh_domain_id())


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

    def helper(self, name: str, *args: str) -> subprocess.Popen:
        return self.python(str(HELPERS / name), *args)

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

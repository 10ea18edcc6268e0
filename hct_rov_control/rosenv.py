"""The environment every ROS process started by the suite runs with (no rclpy here).

FastDDS discovery leaves the machine unless `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, so that
is the default for the launcher, the tests and the demo; each run also takes a ROS_DOMAIN_ID of
its own so that concurrent runs do not see each other, and keeps ROS logs in the repository.
"""

from __future__ import annotations

import itertools
import os
import signal
import socket
import sys
from collections.abc import Mapping
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: The Fast DDS profile of localhost runs (its comment says why), and the variable Fast DDS
#: 2.x (ROS Jazzy) reads it from.
FASTDDS_LOCALHOST_PROFILE = REPO / 'config' / 'fastdds_localhost.xml'
FASTDDS_PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: Domain ids handed to tests; the ./hct-rov wrapper uses 1..100 for interactive runs.
TEST_DOMAINS = range(101, 201)
_next = itertools.count()


#: Claims held by this process until released (see fresh_domain_id).
_claims: dict[int, socket.socket] = {}


def fresh_domain_id() -> int:
    """A domain id no other test of this process, and no other live process on this machine
    that asks here (a second test session, another checkout's CI), is using.

    The claim is an abstract Unix socket named after the id: machine-wide, gone when the
    process dies, and no file written. Where abstract sockets do not exist (not Linux), or
    every id is taken, it falls back to cycling through the range by pid.
    """
    k = next(_next)
    for step in range(len(TEST_DOMAINS)):
        candidate = TEST_DOMAINS.start + (os.getpid() + k + step) % len(TEST_DOMAINS)
        claim = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        try:
            claim.bind(f'\0hct_rov-ros-domain-{candidate}')
        except OSError:
            claim.close()
            if sys.platform != 'linux':
                break
            continue
        _claims[candidate] = claim
        return candidate
    return TEST_DOMAINS.start + (os.getpid() + k) % len(TEST_DOMAINS)


def release_domain_id(domain_id: int) -> None:
    """Give a domain id from fresh_domain_id back, once no process of ours uses it."""
    claim = _claims.pop(domain_id, None)
    if claim is not None:
        claim.close()


def ros_environment(domain_id: int, *, network: bool = False,
                    base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of `base` (default: os.environ) set up for one ROS run.

    Args:
        domain_id: ROS_DOMAIN_ID for every process of the run (0..232).
        network: True lifts the localhost-only discovery, for a vehicle/topside deployment.
    """
    if not 0 <= domain_id <= 232:
        raise ValueError(f'ROS_DOMAIN_ID must be in 0..232, got {domain_id}')
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    if network:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    else:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_STATIC_PEERS', None)
        # Announcing every 0.5 s, not 3 s: a missed first announcement costs 0.5 s at most
        # (a checkout has the file; an installed package runs with the defaults).
        if FASTDDS_LOCALHOST_PROFILE.is_file():
            env.setdefault(FASTDDS_PROFILES_VARIABLE, str(FASTDDS_LOCALHOST_PROFILE))
    build = REPO / 'build'
    env.setdefault('ROS_LOG_DIR', str(build / 'ros_log'))
    env.setdefault('ROS_HOME', str(build / 'ros_home'))
    env.setdefault('MPLCONFIGDIR', str(build / 'matplotlib'))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def die_with_parent(signum: int = signal.SIGINT) -> bool:
    """Have the kernel send this process `signum` when its parent dies, however it dies
    (SIGKILL included). False where that does not exist (not Linux). The caller checks
    os.getppid() afterwards: a parent gone before this call is not seen."""
    try:
        import ctypes
        PR_SET_PDEATHSIG = 1
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signum)) == 0
    except (OSError, AttributeError):
        return False

"""A node process's stop request: SIGINT and SIGTERM set it, from the first line of the node's
module on, and `run()` ends the spin loop on it.

Python's own SIGINT handler raises KeyboardInterrupt wherever the process is, and a node spends
seconds importing pinocchio, proxsuite and rclpy (2.8 to 4.7 s for four nodes under two CPU
hogs). A Ctrl-C there was a traceback; when it hit one of importlib's callbacks it was
"Exception ignored in: <function _get_module_lock...>" and nothing more: the signal was lost,
and the node came up and ran on (measured: 1 of 40 early SIGINTs under two hogs, the node still
spinning 12 s later; `test_no_node_outlives_a_killed_launcher` once failed so).
"""

from __future__ import annotations

import os
import signal
import sys
import threading

#: Set by SIGINT or SIGTERM once `catch_stop_signals()` ran.
requested = threading.Event()


def _ask(signum: int, frame: object) -> None:
    requested.set()


def catch_stop_signals() -> None:
    """SIGINT and SIGTERM set `requested`, and nothing else (no KeyboardInterrupt)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _ask)


def catch_stop_signals_early(module: str, executable: str) -> None:
    """`catch_stop_signals()` from a node module's first line, when this process is that
    node: run as `python -m <module>` (`module` is then "__main__") or as its console script
    (`ros2 run hct_rov <executable>`). An import from anywhere else leaves the signals alone,
    so that Ctrl-C still interrupts the CLI or a test that imports the module."""
    if module == '__main__' or os.path.basename(sys.argv[0]) == executable:
        catch_stop_signals()

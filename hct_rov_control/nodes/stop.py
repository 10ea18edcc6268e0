"""A node process's stop request: SIGINT and SIGTERM set it, from the first line of the node's
module on, and `run()` ends the spin loop on it.

Python's own SIGINT handler raises KeyboardInterrupt wherever the process is, and a node spends
seconds importing pinocchio, proxsuite and rclpy (2.8 to 4.7 s for four nodes under two CPU
hogs). A Ctrl-C there was a traceback; when it hit one of importlib's callbacks it was
"Exception ignored in: <function _get_module_lock...>" and nothing more: the signal was lost,
and the node came up and ran on (measured: 1 of 40 early SIGINTs under two hogs, the node still
spinning 12 s later).

The handler takes no lock. It used to set a `threading.Event`, whose `set()` holds a lock: a
second signal landing inside the first handler ran the handler again, which waited for that
lock forever (found: a trajectory_node orphaned by `test_no_node_outlives_a_killed_launcher`,
py-spy showing `Event.set` inside `Event.set`; the likely reading of a CI failure where
estimator_node did not exit within 20 s of two SIGINTs). A Python-level handler runs in the
main thread between bytecodes, so a plain assignment is all it needs.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys

_requested = False


def requested() -> bool:
    """SIGINT or SIGTERM came since `catch_stop_signals()`."""
    return _requested


def ask_to_stop(signum: int = signal.SIGINT, frame: object = None) -> None:
    """The handler: re-entrant (a signal may land while it runs), so it takes no lock."""
    global _requested
    _requested = True


def catch_stop_signals() -> None:
    """SIGINT and SIGTERM call `ask_to_stop`, and nothing else (no KeyboardInterrupt). SIGUSR1
    writes every thread's Python stack to stderr, from a C-level handler that needs no
    bytecode to run: where a node that does not stop is stuck (a test sends it before giving
    up on the node; so can an operator, `kill -USR1 <pid>`)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, ask_to_stop)
    faulthandler.register(signal.SIGUSR1, all_threads=True)


def catch_stop_signals_early(module: str, executable: str) -> None:
    """`catch_stop_signals()` from a node module's first line, when this process is that
    node: run as `python -m <module>` (`module` is then "__main__") or as its console script
    (`ros2 run hct_rov <executable>`). An import from anywhere else leaves the signals alone,
    so that Ctrl-C still interrupts the CLI or a test that imports the module."""
    if module == '__main__' or os.path.basename(sys.argv[0]) == executable:
        catch_stop_signals()

"""Several scenario runs at once, each graph in a ROS domain of its own (no rclpy here).

A graph run in lockstep waits on its messages as much as it computes: on this project's
2-core machine one short mission through the graph took 20.4 s alone, two at once 22.1 s, four
at once 41.8 s, with the same summaries to the last digit (lockstep: the physics does not
depend on the machine's load). So two cores fly two graphs in the time of one.

Each graph needs a ROS domain of its own: /clock is global to a domain, and two mock
hardware nodes in one would step each other's nodes. The first worker flies in the caller's
domain; the others claim ids from `rosenv.fresh_domain_id` (machine-wide claims in the test
range 101..200) and give them back when the pool is done.

Ctrl-C: the terminal's SIGINT reaches every worker; a worker ignores it except while a graph
flies, when its launcher stops the graph's nodes. The caller then sends each worker SIGTERM
(also when only the caller was signalled) and cancels the runs not started; a worker whose
parent dies gets SIGTERM from the kernel.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

from hct_rov_control.rosenv import die_with_parent, fresh_domain_id, release_domain_id

T = TypeVar('T')

#: The domain of this worker process (set by `_start_worker`).
_worker_domain: int | None = None


def run_concurrently(tasks: Sequence[Callable[[int], T]], jobs: int, domain_id: int,
                     on_done: Callable[[int, T], None] | None = None) -> list[T]:
    """`task(domain_id)` for each task, at most `jobs` at a time, in the tasks' order.

    Each task must pickle (a module-level function, or a functools.partial of one): with
    jobs > 1 they run in worker processes, each worker with a ROS domain no other holds.
    With jobs == 1, or one task, they run here, one after the other, in `domain_id`.
    `on_done(index, result)` is called here as each task ends. The first task that raises
    raises here, once the others have ended (nothing is left half-written behind it).
    """
    if jobs < 1:
        raise ValueError(f'jobs: expected a count >= 1, got {jobs}')
    if jobs == 1 or len(tasks) <= 1:
        results = []
        for k, task in enumerate(tasks):
            results.append(task(domain_id))
            if on_done is not None:
                on_done(k, results[-1])
        return results
    workers = min(jobs, len(tasks))
    domains = [domain_id] + _claim_domains(workers - 1, avoid=domain_id)
    spawn = multiprocessing.get_context('spawn')  # no fork of a threaded process
    queue = spawn.Queue()
    for d in domains:
        queue.put(d)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=spawn,
                               initializer=_start_worker, initargs=(queue,))
    try:
        futures = [pool.submit(_run, task) for task in tasks]
        pending = dict(enumerate(futures))
        while pending:
            for k, future in list(pending.items()):
                if future.done():
                    del pending[k]
                    if on_done is not None and future.exception() is None:
                        on_done(k, future.result())
            time.sleep(0.05)
        pool.shutdown(wait=True)
        return [f.result() for f in futures]
    except BaseException:
        _stop_workers()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        for d in domains[1:]:
            release_domain_id(d)


def _claim_domains(count: int, avoid: int) -> list[int]:
    claimed: list[int] = []
    skipped: list[int] = []
    while len(claimed) < count:
        d = fresh_domain_id()
        (skipped if d == avoid or d in claimed else claimed).append(d)
        if len(skipped) > 200:  # every id in use: fresh_domain_id cycles without a claim
            raise RuntimeError('no free ROS domain id for a concurrent graph run')
    for d in skipped:
        release_domain_id(d)
    return claimed


def _stop_workers(limit: float = 30.0) -> None:
    """SIGTERM to each worker until all are gone: a launcher stops its graph's nodes on the
    first, an idle worker ends on it."""
    end = time.monotonic() + limit
    while multiprocessing.active_children() and time.monotonic() < end:
        for child in multiprocessing.active_children():
            try:
                if child.pid is not None:
                    os.kill(child.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        time.sleep(0.5)


#: How long a starting worker waits for its ROS domain id [s]: one is queued for each.
WORKER_START_TIMEOUT = 60.0


def take_domain(domains) -> int:
    """A starting worker's ROS domain id, from the queue of them. Blocking: `get_nowait`
    raises Empty while another starting worker holds the queue's lock, whatever the queue
    holds (seen once on a fresh clone: `hct-rov paper` failed in a worker's initializer)."""
    return domains.get(timeout=WORKER_START_TIMEOUT)


def _start_worker(domains) -> None:
    global _worker_domain
    _worker_domain = take_domain(domains)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(signal.SIGTERM)


def _run(task: Callable[[int], T]) -> T:
    assert _worker_domain is not None
    return task(_worker_domain)

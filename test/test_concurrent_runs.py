"""Scenario runs at once (hct_rov_sim.concurrent_runs): each worker in a ROS domain no other
holds, the results in the tasks' order, errors whole, and Ctrl-C leaving nothing behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.rosenv import TEST_DOMAINS
from hct_rov_sim.concurrent_runs import run_concurrently, take_domain

from conftest import REPO


def _report(k: int, hold: float, domain_id: int) -> dict:
    start = time.monotonic()
    time.sleep(hold)
    return {'k': k, 'domain': domain_id, 'pid': os.getpid(), 'start': start,
            'end': time.monotonic()}


def _fail_or_write(k: int, out: str, domain_id: int) -> int:
    time.sleep(0.3 * k)
    if k == 1:
        raise ModelError('mission', k, 'no such mission')
    Path(out, f'{k}.done').write_text(str(domain_id))
    return k


def test_two_workers_fly_in_two_domains_and_return_in_order():
    caller = 150
    runs = run_concurrently([partial(_report, k, 0.5) for k in range(5)], 2, caller)
    assert [r['k'] for r in runs] == list(range(5))
    domains = {r['domain'] for r in runs}
    assert len(domains) == 2 and caller in domains
    other = (domains - {caller}).pop()
    assert other in TEST_DOMAINS
    # One domain per worker process, and none shared between the two.
    by_pid = {}
    for r in runs:
        by_pid.setdefault(r['pid'], set()).add(r['domain'])
    assert len(by_pid) == 2 and all(len(d) == 1 for d in by_pid.values())
    assert os.getpid() not in by_pid
    # At once: the first two overlap.
    assert runs[1]['start'] < runs[0]['end'] and runs[0]['start'] < runs[1]['end']


def test_a_worker_takes_its_domain_while_another_holds_the_queue():
    """Two workers starting at once: the one that finds the queue's lock taken waits for it.
    With `get_nowait` it raised Empty, and the whole run failed in a worker's initializer."""
    import multiprocessing
    import threading

    queue = multiprocessing.get_context('spawn').Queue()
    queue.put(7)
    time.sleep(0.2)  # in the pipe, as when the workers start
    queue._rlock.acquire()  # another worker in the middle of its get (private, for the race)
    threading.Timer(0.3, queue._rlock.release).start()
    assert take_domain(queue) == 7


def test_one_job_runs_here_in_the_callers_domain():
    runs = run_concurrently([partial(_report, k, 0.0) for k in range(3)], 1, 7)
    assert [(r['k'], r['domain'], r['pid']) for r in runs] == [(k, 7, os.getpid())
                                                               for k in range(3)]
    with pytest.raises(ValueError, match='jobs: expected a count >= 1, got 0'):
        run_concurrently([], 0, 7)


def test_a_failing_run_raises_its_own_error_after_the_others_end(tmp_path):
    done = []
    with pytest.raises(ModelError) as caught:
        run_concurrently([partial(_fail_or_write, k, str(tmp_path)) for k in range(4)], 2, 150,
                         lambda k, result: done.append(k))
    assert (caught.value.parameter, caught.value.value) == ('mission', 1)
    assert str(caught.value) == 'mission: no such mission (got 1)'
    # The others were not cut short.
    assert sorted(p.name for p in tmp_path.iterdir()) == ['0.done', '2.done', '3.done']
    assert sorted(done) == [0, 2, 3]


CALLER = '''
import signal, sys, time
# Ctrl-C's handler as a terminal's foreground job has it: a caller started from a shell's
# background job (a CI runner's, `cmd &`) inherits SIGINT ignored, and Python then keeps it so.
signal.signal(signal.SIGINT, signal.default_int_handler)
from functools import partial
from hct_rov_sim.concurrent_runs import run_concurrently, take_domain
sys.path.insert(0, sys.argv[1])
from test_concurrent_runs import _report
print('ready', flush=True)
run_concurrently([partial(_report, k, 120.0) for k in range(4)], 2, 150)
'''


def test_ctrl_c_to_the_caller_alone_stops_every_worker():
    """SIGINT to the caller only (not its process group): it stops its workers, none
    outlives it, and it exits without flying the runs not started."""
    proc = subprocess.Popen([sys.executable, '-c', CALLER, str(REPO / 'test')],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout.readline().strip() == 'ready'
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2:
        assert time.monotonic() < deadline, 'the workers did not start'
        time.sleep(0.1)
    workers = _children(proc.pid)
    time.sleep(2.0)  # the workers are in their tasks
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and 'KeyboardInterrupt' in err
    deadline = time.monotonic() + 10
    while any(_state(pid) not in ('gone', 'Z') for pid in workers):
        assert time.monotonic() < deadline, [(pid, _state(pid)) for pid in workers]
        time.sleep(0.1)


def _children(pid: int) -> list[int]:
    """Python processes whose parent is `pid` (the pool's workers; not its resource
    tracker, which multiprocessing starts as a plain process too, hence >= 2 above)."""
    out = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _state(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return 'gone'

"""Many offline flights at once, on Dask (no rclpy).

A sweep is a list of tasks, each a dict with a unique `key`, and a function that flies one
and returns its row (a JSON-able dict with the same `key`). `run_sweep` runs them:

- on a local Dask cluster of `jobs` worker processes by default: the scheduler lives in this
  process and listens on loopback only, so there is no server to start;
- on an existing Dask cluster when `address` names its scheduler (`tcp://host:8786`): start
  one with `dask scheduler` and `dask worker tcp://host:8786 --nthreads 1` on each machine,
  every worker with this checkout installed;
- each finished row is written at once to `out/runs/<key>.json`: a sweep killed half-way and
  started again flies only the runs it has no row for.

Each flight is deterministic (seeded sensors, fixed steps, its world drawn from its own
seed), so the rows, and any summary of them, are the same bit for bit on 1 worker, 2 or a
cluster.

Dask over Ray: the runs are independent, seconds long, and few thousand; both engines do
that. Dask's local cluster starts in about a second within this process and its distributed
scheduler is one `pip install` away on a pool's workstations (Ray's wheels are several
hundred megabytes, with its own object store and dashboard processes), and `as_completed`
gives the resume-as-you-go writing for free.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

Row = dict[str, Any]


def finished_rows(out: Path) -> dict[str, Row]:
    """The rows already written under out/runs, by key."""
    rows = {}
    for path in sorted((out / 'runs').glob('*.json')):
        try:
            row = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # a row cut off by a kill: flown again
        rows[row['key']] = row
    return rows


def _write_row(out: Path, row: Row) -> None:
    path = out / 'runs' / f'{row["key"]}.json'
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(row, indent=1, sort_keys=True) + '\n')
    os.replace(tmp, path)  # whole or not at all


def run_sweep(fly: Callable[[dict[str, Any]], Row], tasks: Sequence[dict[str, Any]],
              out: Path, jobs: int = 2, address: str | None = None,
              progress: Callable[[Row, int, int], None] | None = None,
              stats: dict[str, Any] | None = None) -> list[Row]:
    """Fly every task not already finished under `out`, on `jobs` local worker processes or on
    the Dask scheduler at `address`; the rows in the tasks' order. `stats`, when given, gets
    `flown` (the runs flown now), `seconds` (the wall time they took) and `cores` (the
    worker threads they had)."""
    start = time.perf_counter()
    keys = [t['key'] for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError('sweep: task keys must be unique')
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    rows = finished_rows(out)
    pending = [t for t in tasks if t['key'] not in rows]
    if pending:
        from distributed import Client, LocalCluster, as_completed

        cluster = None
        if address:
            client = Client(address, timeout='30s')
        else:
            cluster = LocalCluster(n_workers=max(1, int(jobs)), threads_per_worker=1,
                                   processes=True, host='127.0.0.1', dashboard_address=None,
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
        try:
            cores = sum(w.get('nthreads', 1) for w in
                        client.scheduler_info()['workers'].values()) or max(1, int(jobs))
            futures = client.map(fly, pending, key=[f'hct-rov-{t["key"]}' for t in pending],
                                 pure=False)
            for done, future in enumerate(as_completed(futures), 1):
                row = future.result()
                _write_row(out, row)
                rows[row['key']] = row
                if progress is not None:
                    progress(row, done, len(pending))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        if stats is not None:
            stats.update(flown=len(pending), seconds=time.perf_counter() - start, cores=cores)
    elif stats is not None:
        stats.update(flown=0, seconds=0.0, cores=0)
    return [rows[k] for k in keys]


def throughput(stats: dict[str, Any]) -> str:
    """The line a report gives of a sweep's `stats` (run_sweep's)."""
    if not stats.get('flown'):
        return '- throughput: every run was already finished (resumed)'
    rate = stats['flown'] / stats['seconds']
    return (f"- throughput: {stats['flown']} runs in {stats['seconds']:.0f} s on "
            f"{stats['cores']} worker cores: {rate:.2f} runs/s, "
            f"{rate / stats['cores']:.2f} runs/s per core (start-up included)")

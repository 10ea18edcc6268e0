"""`hct-rov results`: every measured result of docs/results/, written by the command that
measures it, with its provenance (no rclpy here: the commands run as processes).

Each job is one `hct-rov` command. The ones that write their own file with its provenance
(`--write DIR`: the capacity benchmark, the fault matrix, the Monte Carlo) are passed DIR;
for the others the report they print (or the table they write into their output directory)
becomes DIR/<job>.md under the provenance header of `hct_rov_control.provenance`. A job that
fails writes nothing, so a results file is always a complete run; the others still run.
Exit 1 is not a failure: it is the command's verdict on what it measured (a world that did
not end as predicted, a driver check that failed), which the file then shows; exit 2 and
over (refused input, a crash) is.
check-driver runs against the bundled mock, started for it in the job's ROS domain.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from hct_rov_control.provenance import REPO, header


@dataclass(frozen=True)
class Job:
    """One result: its `hct-rov` arguments (`{out}`, `{dir}` and `{jobs}` filled in at run
    time), and where its report is: "stdout", a file under `{out}`, or "self" (the command
    writes DIR/<name>.md itself)."""

    name: str
    args: tuple[str, ...]
    report: str = 'stdout'
    needs_mock: bool = False


JOBS: tuple[Job, ...] = (
    Job('bench_allocation', ('bench', 'allocation')),
    Job('bench_estimation', ('bench', 'estimation')),
    Job('bench_scenario', ('bench', 'scenario')),
    Job('bench_graph', ('bench', 'graph')),
    Job('bench_wall_clock', ('bench', 'wall-clock')),
    Job('capacity', ('bench', 'capacity', '--write', '{dir}'), report='self'),
    Job('paper', ('paper', '--out', '{out}', '--jobs', '{jobs}'), report='comparison.md'),
    Job('robustness', ('robustness', '--out', '{out}', '--jobs', '{jobs}'),
        report='robustness.md'),
    Job('check_driver', ('check-driver',), needs_mock=True),
    Job('faults', ('faults', '--out', '{out}', '--jobs', '{jobs}', '--write', '{dir}'),
        report='self'),
    Job('uncalibrated', ('robustness', '--rigs', '30', '--seed', '1', '--out', '{out}',
                         '--jobs', '{jobs}', '--write', '{dir}'), report='self'),
    Job('calibration', ('calibrate', '--fly', '--seed', '7', '--out', '{out}')),
    Job('monte_carlo', ('robustness', '--monte-carlo', '1000', '--seed', '1', '--out', '{out}',
                        '--jobs', '{jobs}', '--write', '{dir}'), report='self'),
)
NAMES = tuple(job.name for job in JOBS)


def run_job(job: Job, directory: Path, scratch: Path, jobs: int, env: Mapping[str, str],
            say: Callable[[str], None] = print) -> bool:
    """Run one job; on success write (or let it write) directory/<name>.md. Returns whether
    it succeeded; a failure is said with the end of the command's output."""
    # Absolute: the command runs in the checkout, whatever directory `scratch` is relative to
    # (relative, it emptied one folder and resumed from another's old runs).
    out = (scratch / job.name).resolve()
    # (From nothing: the sweeps resume from what their output directory holds.)
    shutil.rmtree(out, ignore_errors=True)
    args = [a.format(out=out, dir=directory, jobs=jobs) for a in job.args]
    command = 'hct-rov ' + ' '.join(a.format(out='OUT', dir=str(_shown(directory)), jobs=jobs)
                                    for a in job.args)
    say(f'{job.name}: {command} ...')
    load = list(os.getloadavg())
    mock = _start_mock(env) if job.needs_mock else None
    try:
        proc = subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', *args], cwd=REPO,
                              env=dict(env), capture_output=True, text=True, check=False)
    finally:
        if mock is not None:
            mock.terminate()
            mock.wait(timeout=30)
    if proc.returncode not in (0, 1):
        say(f'{job.name}: FAILED (exit {proc.returncode}); nothing written\n'
            + (proc.stdout + proc.stderr)[-2000:])
        return False
    if job.report != 'self':
        body = proc.stdout if job.report == 'stdout' else (out / job.report).read_text()
        text = header(command, load) + '\n\n' + _as_markdown(body)
        (directory / f'{job.name}.md').write_text(text)
    say(f'{job.name}: written' + (' (the command reports a failure among its figures)'
                                   if proc.returncode else ''))
    return True


def run(names: Sequence[str], directory: Path, scratch: Path, jobs: int,
        env: Mapping[str, str], say: Callable[[str], None] = print) -> list[str]:
    """Run the jobs named (all of them when none is), in the order of JOBS; returns the names
    that failed."""
    directory.mkdir(parents=True, exist_ok=True)
    chosen = [job for job in JOBS if not names or job.name in names]
    return [job.name for job in chosen if not run_job(job, directory, scratch, jobs, env, say)]


def _shown(directory: Path) -> Path:
    """The directory as the provenance line names it: relative to the checkout when inside."""
    try:
        return directory.resolve().relative_to(REPO)
    except ValueError:
        return directory


def _as_markdown(body: str) -> str:
    """A report as printed: kept as Markdown when it has a table, else in a text block."""
    if '\n| ' in '\n' + body:
        return body.rstrip() + '\n'
    return '```text\n' + body.rstrip() + '\n```\n'


def _start_mock(env: Mapping[str, str]) -> subprocess.Popen:
    """The bundled mock, as the driver check-driver checks (its default namespace)."""
    return subprocess.Popen(
        [sys.executable, '-m', 'hct_rov_sim.mock_hardware_node', '--ros-args', '--params-file',
         str(REPO / 'config' / 'lirmm_pool.yaml'), '-r', '__ns:=/hct_rov'],
        cwd=REPO, env=dict(env), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

"""`hct-rov bench wall-clock`: the paper's HCT 250 kg mission through the node graph in
wall-clock time, quiet and with CPU hogs, against the lockstep run of the same graph measured
in the same call (no rclpy here: each run is an `hct-rov scenario` process).

The lockstep run (`--through-ros`) is the baseline: the same processes, messages and
estimator, but the mock's clock waits for every answer, so no message is late. In wall-clock
time (`--real-time`) nothing waits: messages arrive late, in bursts and out of step, which is
what the watchdogs, the actuator monitor's stamp matching and the stamp guards are for. With
`hogs` CPU-bound processes (`python3 -c 'while True: pass'`) competing for the cores, the
graph's processes are also preempted for tens to hundreds of milliseconds.

Each run reports what its `summary.json` says: the outcome, the tracking error, the judged
peak speed, the actuators declared failed and the limits violated. The ratio is each
condition's worst max error to the lockstep run's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hct_rov_control.rosenv import REPO

HOG = 'while True: pass'
#: The mission flown: the paper's, in hct mode with 250 kg, on the kinetostatic estimate.
SCENARIO = ('--mode', 'hct', '--payload', '250', '--through-ros', '--estimator',
            'kinetostatic')
TIMEOUT = 600.0  #: [s] of wall time for one run


def fly(out: Path, real_time: bool, config: Path | None, env: Mapping[str, str]) -> dict[str, Any]:
    """One run of `hct-rov scenario`; its summary, or {"error": ...} when it did not finish."""
    shutil.rmtree(out, ignore_errors=True)
    argv = [sys.executable, '-m', 'hct_rov_control.cli', 'scenario', *SCENARIO,
            '--out', str(out), '--allow-failure']
    if real_time:
        argv.append('--real-time')
    if config is not None:
        argv += ['--config', str(config)]
    wall0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=REPO, env=dict(env), capture_output=True, text=True,
                          timeout=TIMEOUT, check=False)
    summary_file = out / 'summary.json'
    if proc.returncode != 0 or not summary_file.exists():
        return {'error': f'exit {proc.returncode}: ' + (proc.stderr or proc.stdout)[-300:].strip(),
                'wall_time_s': time.perf_counter() - wall0}
    return json.loads(summary_file.read_text())


def run(work: Path, runs: int, hogs: int, config: Path | None = None,
        env: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The lockstep baseline once, then `runs` wall-clock runs quiet and `runs` with `hogs`
    CPU hogs. Returns the report `format_table` prints."""
    env = dict(os.environ if env is None else env)
    work.mkdir(parents=True, exist_ok=True)
    load_before = list(os.getloadavg())
    report: dict[str, Any] = {'runs': runs, 'hogs': hogs, 'cores': os.cpu_count(),
                              'load_before': load_before}
    report['lockstep'] = [fly(work / 'lockstep', False, config, env)]
    report['quiet'] = [fly(work / f'quiet_{i}', True, config, env) for i in range(runs)]
    hog_procs = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(hogs)]
    try:
        report['loaded'] = [fly(work / f'loaded_{i}', True, config, env) for i in range(runs)]
    finally:
        for proc in hog_procs:
            proc.kill()
            proc.wait()
    report['load_after'] = list(os.getloadavg())
    return report


def _worst_max_error_mm(runs: Sequence[Mapping[str, Any]]) -> float:
    errors = [r['max_position_error_m'] for r in runs if 'error' not in r]
    return 1e3 * max(errors) if errors else float('nan')


def _cell(run: Mapping[str, Any]) -> list[str]:
    if 'error' in run:
        return ['did not finish', '', '', '', '', '', run['error'].replace('|', '/')]
    failed = ', '.join(run.get('failed_actuators') or []) or 'none'
    violations = run.get('limit_violations')
    return ['yes' if run['success'] else f'no ({run.get("failure_reason", "")})',
            str(run.get('final_state', '')),
            f'{1e3 * run["rms_position_error_m"]:.1f} / {1e3 * run["max_position_error_m"]:.1f}',
            f'{1e3 * run["max_position_error_judged_m"]:.1f}',
            f'{run["peak_speed_judged_m_s"]:.3f}', failed,
            str(len(violations) if isinstance(violations, list) else violations)]


def format_table(report: Mapping[str, Any]) -> str:
    """The report as a Markdown table, a row per run, and the ratio to the baseline."""
    base = _worst_max_error_mm(report['lockstep'])
    lines = [f'the paper\'s HCT 250 kg mission, kinetostatic estimate, {report["cores"]} cores; '
             f'{report["runs"]} wall-clock runs quiet and {report["runs"]} with '
             f'{report["hogs"]} CPU hogs; load (1, 5, 15 min) '
             + ', '.join(f'{v:.2f}' for v in report['load_before']) + ' before, '
             + ', '.join(f'{v:.2f}' for v in report['load_after']) + ' after',
             '',
             '| run | success | final state | RMS / max error [mm] | max error judged [mm] | '
             'peak speed judged [m/s] | actuators declared failed | limit violations |',
             '| --- | --- | --- | ---: | ---: | ---: | --- | ---: |']
    for label, key in (('lockstep (baseline)', 'lockstep'), ('wall clock, quiet', 'quiet'),
                       (f'wall clock, {report["hogs"]} hogs', 'loaded')):
        for i, run in enumerate(report[key], 1):
            name = label if key == 'lockstep' else f'{label} #{i}'
            lines.append('| ' + ' | '.join([name, *_cell(run)]) + ' |')
    lines += ['', '| condition | runs succeeded | worst max error [mm] | / lockstep |',
              '| --- | ---: | ---: | ---: |']
    for label, key in (('lockstep', 'lockstep'), ('wall clock, quiet', 'quiet'),
                       (f'wall clock, {report["hogs"]} hogs', 'loaded')):
        runs = report[key]
        worst = _worst_max_error_mm(runs)
        ok = sum(1 for r in runs if r.get('success'))
        lines.append(f'| {label} | {ok} of {len(runs)} | {worst:.1f} | {worst / base:.2f} |')
    return '\n'.join(lines)

"""`hct-rov bench graph`: the control graph in wall-clock time against an rclpy floor measured
in the same run (no rclpy here: the processes are started and read from outside).

The floor is three minimal rclpy processes with the suite's middleware and environment
(`hct_rov_control.nodes.bench_floor`): a `sensor_msgs/JointState` published at the rate,
relayed once, received; its two hops are the floor of a sensor -> estimate -> command chain.
A second floor has the suite's messages (their types and sizes) and wake-ups per cycle with
no work in them, and the probe's subscriptions (bench_floor's `mimic`): rclpy's own cost of
the suite's graph, as four processes or composed.

The suite is the whole graph on the mock hardware (`hct-rov launch --mission paper.yaml`),
once as configured and once with the estimator and the allocator on their timers (the chain
before it was event-driven), each watched by `hct_rov_control.nodes.bench_probe`:

- a hop: a message's arrival at the probe minus its header stamp;
- end to end: `thrusters/command`'s arrival minus the stamp of the winch sample it answers.
  The command's `sample_stamp` is its estimate's stamp; the sample is the newest
  `winches/encoders` stamped at or before it (the same stamp with step_on "arrival");
- rates and stamp gaps (consecutive header stamps more than 1.5 of the topic's median period
  apart) per topic;
- CPU per process from /proc over the measured window [% of one core]; the probe's
  (`probe_cpu_percent`, as the same-counts floor's) is reported but not in the total.
"""

from __future__ import annotations

import bisect
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.arrays import Vector
from hct_rov_control.exceptions import HctRovError
from hct_rov_control.rosenv import ros_environment

NAMESPACE = '/hct_rov'
SUITE_NODES = ('mock_hardware_node', 'estimator_node', 'allocator_node', 'trajectory_node')
WARM_UP = 6.0  #: [s] after the start: discovery, the nodes' start-up, the mission's start


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time of a process so far [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def percentiles(values_ms: Vector) -> dict[str, float]:
    v = np.asarray(values_ms, dtype=float)
    if v.size == 0:
        return {'p50': float('nan'), 'p99': float('nan'), 'max': float('nan'), 'count': 0}
    return {'p50': float(np.percentile(v, 50)), 'p99': float(np.percentile(v, 99)),
            'max': float(v.max()), 'count': int(v.size)}


def _in_window(rows: list[list[int]], start_ns: int, end_ns: int) -> list[list[int]]:
    return [r for r in rows if start_ns <= r[0] <= end_ns]


def _stream(rows: list[list[int]], seconds: float) -> dict[str, float]:
    """Rate [Hz], and stamp gaps: consecutive stamps more than 1.5 of the topic's own median
    period apart (estimated_pose runs at its pose_rate, the chain at the rate)."""
    stamps = np.array([r[1] for r in rows], dtype=np.int64)
    gaps = np.diff(stamps) * 1e-6 if stamps.size > 1 else np.zeros(0)
    period = float(np.median(gaps)) if gaps.size else float('nan')
    return {'rate_hz': len(rows) / seconds,
            'gaps': int(np.sum(gaps > 1.5 * period)),
            'max_gap_ms': float(gaps.max()) if gaps.size else float('nan')}


class _Processes:
    """Child processes with CPU accounting over a window."""

    def __init__(self, env: Mapping[str, str]) -> None:
        self.env = dict(env)
        self.procs: dict[str, subprocess.Popen] = {}
        self.cpu_percent: dict[str, float] = {}

    def start(self, name: str, argv: list[str], log) -> None:
        self.procs[name] = subprocess.Popen(argv, env=self.env, stdout=log,
                                            stderr=subprocess.STDOUT, start_new_session=True)

    def measure(self, pids: Mapping[str, int], duration: float) -> tuple[int, int]:
        """Wait `duration` [s], accounting the CPU of `pids` over it (`cpu_percent`); returns
        the window's start and end on the system clock [ns], which the nodes stamp with."""
        cpu0 = {n: cpu_seconds(p) for n, p in pids.items()}
        t0, start_ns = time.monotonic(), time.time_ns()
        time.sleep(duration)
        end_ns, wall = time.time_ns(), time.monotonic() - t0
        self.cpu_percent = {n: 100.0 * (cpu_seconds(p) - cpu0[n]) / wall
                            for n, p in pids.items()}
        return start_ns, end_ns

    def stop(self, timeout: float = 10.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run_floor(domain_id: int, rate: float, duration: float, work: Path) -> dict[str, Any]:
    """The three-process rclpy floor: hops, rates, gaps, CPU of the publisher and the relay."""
    env = ros_environment(domain_id)
    work.mkdir(parents=True, exist_ok=True)
    out = work / 'floor.json'
    module = [sys.executable, '-m', 'hct_rov_control.nodes.bench_floor']
    procs = _Processes(env)
    with (work / 'floor.log').open('w') as log:
        procs.start('receiver', [*module, 'receiver', '--out', str(out)], log)
        procs.start('relay', [*module, 'relay'], log)
        procs.start('publisher', [*module, 'publisher', '--rate', str(rate)], log)
        try:
            time.sleep(WARM_UP / 2)
            start_ns, end_ns = procs.measure({n: p.pid for n, p in procs.procs.items()},
                                             duration)
        finally:
            procs.stop()
    seen = json.loads(out.read_text())
    sample = _in_window(seen['floor/sample'], start_ns, end_ns)
    relayed = _in_window(seen['floor/relayed'], start_ns, end_ns)
    cpu = {n: procs.cpu_percent[n] for n in ('publisher', 'relay')}
    return {'one_hop_ms': percentiles([(a - s) * 1e-6 for a, s in sample]),
            'end_to_end_ms': percentiles([(a - s) * 1e-6 for a, s in relayed]),
            'cpu_percent': {'total': sum(cpu.values()), **cpu,
                            'receiver': procs.cpu_percent['receiver']},
            'rate_hz': {'floor/relayed': _stream(relayed, duration)['rate_hz']},
            'stamp_gaps': {'floor/relayed': _stream(relayed, duration)['gaps']}}


def run_mimic(domain_id: int, rate: float, duration: float, work: Path, composed: bool = False
              ) -> dict[str, Any]:
    """The floor with the suite's messages and wake-ups: its four nodes' topics, types and
    triggers with no work (bench_floor MIMICS), as four processes or, `composed`, as the mock
    and one process of the other three, with the probe's subscriptions (its CPU not counted,
    as the suite's probe's is not). CPU per process [% of one core]."""
    from hct_rov_control.nodes.bench_floor import MIMICS
    from hct_rov_control.nodes.trajectory_node import RATE as REFERENCE_RATE

    # The suite's trajectory_node runs at its own rate as a process of its own, and at `rate`
    # in the container (one process gives its nodes one `rate`).
    reference_rate = rate if composed else REFERENCE_RATE
    env = ros_environment(domain_id)
    work.mkdir(parents=True, exist_ok=True)
    nodes = [role for role in MIMICS if role != 'probe']
    groups = [['mock_hardware'], ['estimator', 'allocator', 'trajectory']] if composed else \
        [[role] for role in nodes]
    procs = _Processes(env)
    label = 'composed' if composed else 'processes'
    with (work / f'mimic_{label}.log').open('w') as log:
        for group in [*groups, ['probe']]:
            procs.start('+'.join(group), [sys.executable, '-m', 'hct_rov_control.nodes.bench_floor',
                                          'mimic', '--as', ','.join(group), '--rate', str(rate),
                                          '--reference-rate', str(reference_rate)], log)
        try:
            time.sleep(WARM_UP / 2)
            procs.measure({n: p.pid for n, p in procs.procs.items()}, duration)
        finally:
            procs.stop()
    cpu = dict(procs.cpu_percent)
    probe_cpu = cpu.pop('probe')
    heard = {topic for _t, subs, _p in MIMICS.values() for topic in subs}
    share = {role: reference_rate / rate if role == 'trajectory' else 1.0 for role in nodes}
    return {'composed': composed, 'messages_per_cycle': {
                'published': sum(share[role] / every for role in nodes
                                 for topic, every in MIMICS[role][2] if topic in heard),
                'received': sum(len(MIMICS[role][1]) for role in nodes)},
            'cpu_percent': {'total': sum(cpu.values()), **cpu}, 'probe_cpu_percent': probe_cpu}


def run_suite(config: Path, mission: Path, domain_id: int, rate: float, duration: float,
              work: Path, chain: str = 'arrival', compose: bool = False,
              callbacks: bool = False) -> dict[str, Any]:
    """The graph on the mock in wall-clock time, watched by the probe. `chain`: "arrival"
    (the estimator and the allocator as configured by default: on each sample and estimate)
    or "timer" (each on its own timer at the rate); `compose`: the control nodes in one
    process (control_container); `callbacks`: each process's callbacks timed
    (`nodes.callback_cpu`), in the report's `callbacks`."""
    from hct_rov_control.launcher import CONTAINER, Launcher
    from hct_rov_control.nodes import callback_cpu

    estimator_on, allocator_on = ('arrival', 'arrival') if chain == 'arrival' else ('timer', 'timer')
    overrides: dict[str, dict[str, object]] = {'mock_hardware_node': {'publish_rate': float(rate)},
                 'estimator_node': {'rate': float(rate), 'step_on': estimator_on},
                 'allocator_node': {'rate': float(rate), 'step_on': allocator_on},
                 'trajectory_node': {'mission_start_delay': 1.0}}
    work.mkdir(parents=True, exist_ok=True)
    label = chain + ('_composed' if compose else '')
    out = work / f'suite_{label}.json'
    with (work / f'suite_{label}.log').open('w') as log:
        launcher = Launcher(config, NAMESPACE, mission, domain_id=domain_id, out=log,
                            overrides=overrides, respawn_limit=0, compose=compose)
        processes = ('mock_hardware_node', CONTAINER.executable) if compose else SUITE_NODES
        timed = work / f'callbacks_{label}'
        if callbacks:
            for old in timed.glob('*.json'):
                old.unlink()
            launcher.env[callback_cpu.ENV] = str(timed)
        # (The probe's own callbacks are not the suite's.)
        procs = _Processes({k: v for k, v in launcher.env.items() if k != callback_cpu.ENV})
        try:
            launcher.start()
            procs.start('probe', [sys.executable, '-m', 'hct_rov_control.nodes.bench_probe',
                                  '--out', str(out), '--ros-args', '-r', f'__ns:={NAMESPACE}'],
                        log)
            time.sleep(WARM_UP)
            dead = {n: p.returncode for n, p in launcher.procs.items() if p.poll() is not None}
            if dead:
                raise HctRovError(f'bench graph: node(s) exited during the warm-up: {dead}; '
                                   f'see {work / f"suite_{label}.log"}')
            start_ns, end_ns = procs.measure({'probe': procs.procs['probe'].pid,
                                              **{n: launcher.procs[n].pid for n in processes}},
                                             duration)
        finally:
            procs.stop()
            launcher.stop()
    seen = json.loads(out.read_text())
    topics = {t: _in_window(rows, start_ns, end_ns) for t, rows in seen['topics'].items()}
    encoder_stamps = sorted(r[1] for r in seen['topics']['winches/encoders'])
    e2e = []
    for arrival, _stamp, sample in topics['thrusters/command']:
        k = bisect.bisect_right(encoder_stamps, sample) - 1
        if sample > 0 and k >= 0:
            e2e.append((arrival - encoder_stamps[k]) * 1e-6)
    streams = {t: _stream(rows, duration) for t, rows in topics.items()}
    cpu = dict(procs.cpu_percent)
    probe_cpu = cpu.pop('probe')
    return {'chain': chain, 'composed': compose,
            'end_to_end_ms': percentiles(e2e),
            'hops_ms': {t: percentiles([(r[0] - r[1]) * 1e-6 for r in rows])
                        for t, rows in topics.items()},
            'cpu_percent': {'total': sum(cpu.values()), **cpu}, 'probe_cpu_percent': probe_cpu,
            'rate_hz': {t: s['rate_hz'] for t, s in streams.items()},
            'stamp_gaps': {t: s['gaps'] for t, s in streams.items()},
            'max_stamp_gap_ms': {t: s['max_gap_ms'] for t, s in streams.items()},
            'failed_actuators': seen['failed_actuators'],
            **({'callbacks': callback_cpu.read(timed)} if callbacks else {})}


def run(config: Path, mission: Path, domain_id: int, work: Path, duration: float = 20.0,
        rate: float = 100.0, callbacks: bool = False) -> dict[str, Any]:
    """The floors, then the suite event-driven and on timers; the ratios between them.
    `callbacks`: the event-driven suite's callbacks timed, as four processes and composed."""
    load = list(os.getloadavg())
    floor = run_floor(domain_id, rate, duration, work)
    mimic = run_mimic(domain_id, rate, duration, work)
    mimic_composed = run_mimic(domain_id, rate, duration, work, composed=True)
    suite = run_suite(config, mission, domain_id, rate, duration, work, callbacks=callbacks)
    composed = run_suite(config, mission, domain_id, rate, duration, work, compose=True,
                         callbacks=callbacks)
    timer = run_suite(config, mission, domain_id, rate, duration, work, chain='timer')

    def ratio(a: float, b: float) -> float:
        return a / b if b > 0 else float('nan')
    f = floor['end_to_end_ms']

    def ratios_of(run: Mapping[str, Any], same_counts: Mapping[str, Any]) -> dict[str, float]:
        e = run['end_to_end_ms']
        return {'end_to_end_p50': ratio(e['p50'], f['p50']),
                'end_to_end_p99': ratio(e['p99'], f['p99']),
                'cpu_total': ratio(run['cpu_percent']['total'], floor['cpu_percent']['total']),
                'cpu_total_vs_same_counts_floor': ratio(run['cpu_percent']['total'],
                                                        same_counts['cpu_percent']['total']),
                'thrusters_command_hop_p50': ratio(run['hops_ms']['thrusters/command']['p50'],
                                                   floor['one_hop_ms']['p50']),
                'rate_achieved': ratio(run['rate_hz']['thrusters/command'], rate)}
    ratios = {**ratios_of(suite, mimic),
              'timer_chain_over_arrival_p50': ratio(timer['end_to_end_ms']['p50'],
                                                    suite['end_to_end_ms']['p50']),
              'composed': ratios_of(composed, mimic_composed), 'timer': ratios_of(timer, mimic)}
    return {'load': load, 'rate_hz': rate, 'duration_s': duration, 'floor': floor,
            'floor_same_counts': mimic, 'floor_same_counts_composed': mimic_composed,
            'suite': suite, 'suite_composed': composed,
            'suite_timer': timer, 'ratios': ratios, 'load_after': list(os.getloadavg())}


def format_table(report: dict[str, Any]) -> str:
    f = report['floor']
    mimic, mimic_c = report['floor_same_counts'], report['floor_same_counts_composed']
    runs = (report['suite'], report['suite_composed'], report['suite_timer'])
    r = report['ratios']

    def lat(p: Mapping[str, float]) -> str:
        return f"{p['p50']:.2f} / {p['p99']:.2f} / {p['max']:.1f}"

    def cpu(run: Mapping[str, Any]) -> str:
        per = ', '.join(f"{n.replace('_node', '')} {v:.1f}"
                        for n, v in run['cpu_percent'].items() if n != 'total')
        return f"{per}: **{run['cpu_percent']['total']:.1f}**"

    def row(label: str, floor_cell: str, cell, ratio_cell: str) -> str:
        return f'| {label} | {floor_cell} | ' + ' | '.join(cell(x) for x in runs) + \
            f' | {ratio_cell} |'
    load = ', '.join(f'{v:.2f}' for v in report['load'])
    after = ', '.join(f'{v:.2f}' for v in report['load_after'])
    c = r['composed']
    lines = [f"rate {report['rate_hz']:g} Hz, {report['duration_s']:g} s per run, load "
             f"(1, 5, 15 min) {load} before, {after} after", '',
             '| | floor | suite: 4 processes, event-driven | suite: composed, event-driven | '
             'suite: 4 processes, timers | suite / floor (4 processes; composed) |',
             '| --- | --- | --- | --- | --- | ---: |',
             row('one hop, p50 / p99 / max [ms]', lat(f['one_hop_ms']),
                 lambda x: 'thrusters/command ' + lat(x['hops_ms']['thrusters/command']),
                 f"{r['thrusters_command_hop_p50']:.1f}; {c['thrusters_command_hop_p50']:.1f}"),
             row('sensor stamp -> command received, p50 / p99 / max [ms]',
                 'two hops: ' + lat(f['end_to_end_ms']), lambda x: lat(x['end_to_end_ms']),
                 f"{r['end_to_end_p50']:.1f} / {r['end_to_end_p99']:.1f}; "
                 f"{c['end_to_end_p50']:.1f} / {c['end_to_end_p99']:.1f}"),
             row('CPU [% of one core]', f"{f['cpu_percent']['publisher']:.1f} (publisher) + "
                 f"{f['cpu_percent']['relay']:.1f} (relay)", cpu,
                 f"{r['cpu_total']:.1f}; {c['cpu_total']:.1f}"),
             row('CPU of the floor with the same messages and wake-ups [% of one core]',
                 f"{mimic['messages_per_cycle']['published']:.1f} published and "
                 f"{mimic['messages_per_cycle']['received']} received a cycle",
                 lambda x: '' if x['chain'] == 'timer' else
                 f"{(mimic_c if x['composed'] else mimic)['cpu_percent']['total']:.1f}",
                 f"suite / it: {r['cpu_total_vs_same_counts_floor']:.2f}; "
                 f"{c['cpu_total_vs_same_counts_floor']:.2f}"),
             row("the probe's CPU, not in the totals [% of one core]",
                 f"same-counts floor's: {mimic['probe_cpu_percent']:.1f}",
                 lambda x: f"{x['probe_cpu_percent']:.1f}", ''),
             row('rate [Hz] (thrusters/command)', f"{f['rate_hz']['floor/relayed']:.1f}",
                 lambda x: f"{x['rate_hz']['thrusters/command']:.1f}",
                 f"{r['rate_achieved']:.3f}; {c['rate_achieved']:.3f} of the rate"),
             row('stamp gaps > 1.5 median periods', str(f['stamp_gaps']['floor/relayed']),
                 lambda x: ', '.join(f'{k} {v}' for k, v in x['stamp_gaps'].items()), ''),
             row('actuators declared failed', '',
                 lambda x: ', '.join(x['failed_actuators']) or 'none', '')]
    if any('callbacks' in report[key] for key in ('suite', 'suite_composed')):
        lines += ['', format_callbacks(report)]
    return '\n'.join(lines)


def format_callbacks(report: dict[str, Any], top: int = 6) -> str:
    """Per process of the event-driven suite (four processes, then composed): its costliest
    callbacks, and the rest of its CPU (the executor taking and converting the messages, the
    middleware's threads, the nodes' start-up and stop), over the run."""
    lines = ['| process | callback | calls per s | CPU per call [us] | % of one core |',
             '| --- | --- | ---: | ---: | ---: |']
    for run in (report['suite'], report['suite_composed']):
        for node, data in run.get('callbacks', {}).items():
            wall = max(data['wall_s'], 1e-9)
            ranked = sorted(data['callbacks'].items(), key=lambda kv: -kv[1][1])
            for label, (calls, cpu) in ranked[:top]:
                lines.append(f'| {node} | {label} | {calls / wall:.1f} | '
                             f'{1e6 * cpu / max(calls, 1):.0f} | {100 * cpu / wall:.1f} |')
            inside = sum(cpu for _calls, cpu in data['callbacks'].values())
            lines.append(f'| {node} | outside the callbacks | | | '
                         f'{100 * (data["process_cpu_s"] - inside) / wall:.1f} |')
    return '\n'.join(lines)

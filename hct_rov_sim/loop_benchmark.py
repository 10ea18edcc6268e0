"""`hct-rov bench scenario`: the in-process loop against real time, and the compiled simulator
against its Python specification, measured in the same run.

Three figures:
- the simulator's step alone (plant, winches, thrusters), compiled and in Python, on the same
  state [us per 1 ms step];
- the paper's four missions (ground truth) and the HCT 250 kg one with the estimator, each run
  with the compiled step and with the Python one: wall time, real-time factor, the ratio;
- the largest distance between the two runs' trajectories [mm] (the compiled step's accuracy
  against the 1 kHz Python reference).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.model import HctRovModel
from hct_rov_sim.closed_loop import run_scenario
from hct_rov_sim.hardware import SimulatedHardware

#: (mode, payload [kg], estimator)
CASES = (('rov', 15.0, 'ground_truth'), ('rov', 250.0, 'ground_truth'),
         ('hct', 15.0, 'ground_truth'), ('hct', 250.0, 'ground_truth'),
         ('hct', 250.0, 'kinetostatic'))


def step_cost(model: HctRovModel, params: Mapping[str, Any], steps: int = 5000) -> dict[str, float]:
    """Microseconds per 1 ms simulator step, compiled and Python, hanging on its cables."""
    out = {}
    for name, native in (('compiled_us', True), ('python_us', False)):
        hw = SimulatedHardware(model, params, model.home, native=native)
        hw.command_winches([0] * model.m, hw.winches.paid_out, np.full(model.m, 150.0))
        t0 = time.perf_counter()
        for _ in range(steps // 10):
            hw.step(1e-3, 10)
        out[name] = (time.perf_counter() - t0) / steps * 1e6
    out['speedup'] = out['python_us'] / out['compiled_us']
    return out


def run(model: HctRovModel, params: Mapping[str, Any], mission: Path) -> dict[str, Any]:
    rows = {}
    for mode, kg, estimator in CASES:
        runs = {native: run_scenario(model, params, mode, kg, mission, estimator=estimator,
                                     compiled_sim=native) for native in (True, False)}
        c = {n: k for k, n in enumerate(runs[True].columns)}
        xyz = [c['true_x'], c['true_y'], c['true_z']]
        s, base = runs[True].summary, runs[False].summary
        name = f'{mode}_{kg:g}kg' + ('' if estimator == 'ground_truth' else '_estimator')
        rows[name] = {
            'sim_time_s': s['sim_time_s'], 'wall_time_s': s['wall_time_s'],
            'real_time_factor': s['sim_time_s'] / s['wall_time_s'],
            'python_sim_wall_time_s': base['wall_time_s'],
            'python_sim_real_time_factor': base['sim_time_s'] / base['wall_time_s'],
            'speedup': base['wall_time_s'] / s['wall_time_s'],
            'max_trajectory_difference_mm': 1e3 * float(np.max(np.linalg.norm(
                runs[True].rows[:, xyz] - runs[False].rows[:, xyz], axis=1))),
            'success': s['success'], 'python_sim_success': base['success']}
    return {'step': step_cost(model, params), 'scenarios': rows}


def format_table(report: dict[str, Any]) -> str:
    st = report['step']
    lines = [f"simulator step (1 ms of plant, winches, thrusters): compiled "
             f"{st['compiled_us']:.2f} us, Python {st['python_us']:.1f} us: "
             f"{st['speedup']:.0f}x", '',
             '| scenario | simulated [s] | wall [s] | x real time | Python sim: wall [s] | '
             'x real time | speed-up | trajectories apart [mm] | success |',
             '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |']
    for name, r in report['scenarios'].items():
        lines.append(f"| {name} | {r['sim_time_s']:.1f} | {r['wall_time_s']:.2f} | "
                     f"{r['real_time_factor']:.1f} | {r['python_sim_wall_time_s']:.2f} | "
                     f"{r['python_sim_real_time_factor']:.1f} | {r['speedup']:.2f} | "
                     f"{r['max_trajectory_difference_mm']:.2g} | "
                     f"{r['success']} ({r['python_sim_success']}) |")
    return '\n'.join(lines)

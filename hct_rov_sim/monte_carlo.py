"""Monte Carlo over the world: seeded random worlds within documented ranges, flown offline
with the estimator in the loop, judged against the capacity model (no rclpy).

World `k` of a sweep seeded `S` is drawn from `numpy.random.default_rng([S, k])` alone, so
any world can be flown again by itself (`--case k`), on any worker, bit for bit. The ranges
(`RANGES`, in docs/faults.md), each drawn uniformly:

- payload: the plan's +-20 %, or (one world in four) unknown to the plan at 50-300 kg;
- trim: displaced mass +-3 kg; COM within 2 cm, COB within 1 cm of the model's (each axis);
- each thruster's efficiency 0.7-1.0;
- a steady disturbance of up to 40 N (each force axis) and 5 N m (each moment axis), a
  current of up to 0.15 m/s (each horizontal axis);
- waves of up to 2 cm of height. The plant takes a wave as a sinusoidal force
  (`wave_amplitude` [N]): a wave of height H and period T moves the water by
  a = (H / 2) (2 pi / T)^2, which pushes the vehicle with (1 + C_a) rho V a (Froude-Krylov
  plus added mass, C_a = 1 for a bluff body): 2 cm at 4 s is 3.8 N on the 76 kg vehicle,
  given on x and z;
- a tape-and-level survey (`SURVEY`): each anchor coordinate within +-10 mm, each cable
  attachment coordinate within +-5 mm, each drum's zero offset within +-5 mm, each load
  cell's bias within +-5 N and its scale within +-3 %, all independent;
- the sensors' noise seed.

`--rigs N` flies N rigs that differ from the model by the survey alone, on the plan's payload:
what the vehicle must fly uncalibrated (docs/results/uncalibrated.md), each rig ending nominal
with no true tension above the rating. Each rig is flown again with the length residuals
weighted by the encoders' noise alone (`estimator.geometry_sigma` 0, `BASELINE`): the report
shows what the geometry's sigma changes.

A world beyond the capacity model's limit succeeds when it ends as predicted
(outcome_model.predict_final_state).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

RANGES: dict[str, Any] = {
    'payload_fraction': (-0.2, 0.2), 'unknown_payload_kg': (50.0, 300.0),
    'unknown_share': 0.25, 'trim_kg': 3.0, 'com_m': 0.02, 'cob_m': 0.01,
    'thruster_efficiency': (0.7, 1.0), 'disturbance_N': 40.0, 'disturbance_Nm': 5.0,
    'current_m_s': 0.15, 'wave_height_m': 0.02, 'wave_period_s': 4.0,
}
ADDED_MASS_COEFFICIENT = 1.0
#: A tape-and-level survey's errors, each drawn uniformly within +-: anchor and attachment
#: coordinates [m], the drums' zero offsets [m], the load cells' bias [N] and scale [-].
SURVEY: dict[str, float] = {'anchor_m': 0.01, 'attachment_m': 0.005, 'encoder_offset_m': 0.005,
                            'load_cell_bias_N': 5.0, 'load_cell_scale': 0.03}


#: The estimator's settings a rig is flown again with, for comparison: the length residuals
#: weighted by the encoders' noise alone.
BASELINE: dict[str, Any] = {'estimator.geometry_sigma': 0.0}


def survey_errors(rng: np.random.Generator, cables: int) -> dict[str, Any]:
    """The `sim.truth.*` keys of one rig's survey and sensor errors (`SURVEY`), independent
    per anchor, attachment, encoder and load cell."""
    r = SURVEY

    def within(half: float, size: int) -> list[float]:
        return np.round(rng.uniform(-half, half, size), 6).tolist()
    return {'anchor_offsets': within(r['anchor_m'], 3 * cables),
            'attachment_offsets': within(r['attachment_m'], 3 * cables),
            'encoder_offset': within(r['encoder_offset_m'], cables),
            'load_cell_bias': within(r['load_cell_bias_N'], cables),
            'load_cell_scale': (1.0 + np.asarray(within(r['load_cell_scale'], cables))).tolist()}


def wave_force(height: float, period: float, displaced_mass: float) -> float:
    """The force amplitude [N] of a wave of `height` [m] and `period` [s] on a body of
    `displaced_mass` [kg] (module docstring)."""
    return (1.0 + ADDED_MASS_COEFFICIENT) * displaced_mass * 0.5 * height * \
        (2.0 * math.pi / period) ** 2


def draw_world(seed: int, k: int, plan_kg: float, displaced_mass: float, thrusters: int,
               cables: int) -> dict[str, Any]:
    """World `k` of the sweep seeded `seed`: the plan's payload (a mass or "unknown") and the
    `sim.truth.*` keys (without the prefix), with the noise seed."""
    rng = np.random.default_rng([seed, k])
    r = RANGES
    unknown = bool(rng.random() < r['unknown_share'])
    world_kg = float(rng.uniform(*r['unknown_payload_kg'])) if unknown else \
        plan_kg * (1.0 + float(rng.uniform(*r['payload_fraction'])))
    force = rng.uniform(-1.0, 1.0, 3) * r['disturbance_N']
    moment = rng.uniform(-1.0, 1.0, 3) * r['disturbance_Nm']
    wave = wave_force(float(rng.uniform(0.0, r['wave_height_m'])), r['wave_period_s'],
                      displaced_mass)
    low, high = r['thruster_efficiency']
    truth = {
        'payload_kg': round(world_kg, 6),
        'displaced_mass': round(displaced_mass + float(rng.uniform(-1, 1)) * r['trim_kg'], 6),
        'com': np.round(rng.uniform(-1, 1, 3) * r['com_m'], 6).tolist(),
        'cob': np.round(rng.uniform(-1, 1, 3) * r['cob_m'], 6).tolist(),
        'thruster_efficiency': np.round(rng.uniform(low, high, thrusters), 6).tolist(),
        'disturbance': np.round(np.r_[force, moment], 6).tolist(),
        'current': np.round(np.r_[rng.uniform(-1, 1, 2) * r['current_m_s'], 0.0], 6).tolist(),
        'wave_amplitude': [round(wave, 6), 0.0, round(wave, 6), 0.0, 0.0, 0.0],
    }
    noise_seed = int(rng.integers(1, 2**31 - 1))
    truth.update(survey_errors(rng, cables))  # (drawn last: the draws above are as they were)
    return {'plan_payload': 'unknown' if unknown else plan_kg, 'truth': truth,
            'noise_seed': noise_seed}


def draw_rig(seed: int, k: int, plan_kg: float, cables: int) -> dict[str, Any]:
    """Rig `k` of the sweep seeded `seed`: the model's world but for a survey's errors
    (`survey_errors`), carrying the plan's payload, with the noise seed."""
    rng = np.random.default_rng([seed, k])
    truth = {'payload_kg': plan_kg, **survey_errors(rng, cables)}
    return {'plan_payload': plan_kg, 'truth': truth, 'must_fly': True,
            'noise_seed': int(rng.integers(1, 2**31 - 1))}


def tasks(seed: int, count: int, config: Path, mission: Path,
          cases: Sequence[int] | None = None, rigs: bool = False) -> list[dict[str, Any]]:
    """The sweep's worlds (`rigs`: the survey's rigs) as tasks for `fly_task` (only
    `cases`, when given)."""
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_control.trajectory import Limits, load_mission

    params = read_parameters_file(config)
    model = model_from_parameters(params)
    plan = load_mission(mission, model, Limits.from_parameters(params))
    plan_kg = next((e.mass_in_water for e in plan.events if e.kind == 'attach_payload'), 0.0)
    chosen = range(count) if cases is None else cases
    worlds = [{'key': f'{"rig" if rigs else "world"}{k:05d}', 'seed': seed, 'k': k,
               'config': str(config), 'mission': str(mission),
               **(draw_rig(seed, k, plan_kg or 0.0, model.m) if rigs else
                  draw_world(seed, k, plan_kg or 0.0, model.vehicle.displaced_mass, model.p,
                             model.m))}
              for k in chosen]
    if rigs:  # each again on the baseline estimator (BASELINE), for the comparison
        worlds += [{**w, 'key': w['key'] + '-baseline', 'estimator': BASELINE} for w in worlds]
    return worlds


def fly_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One world, flown and judged."""
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_sim.closed_loop import node_parameters, run_scenario
    from hct_rov_sim.outcome_model import predict_final_state

    config, mission = Path(task['config']), Path(task['mission'])
    params = read_parameters_file(config)
    model = model_from_parameters(params)
    world = {**params, **{f'sim.truth.{k}': v for k, v in task['truth'].items()},
             'sim.noise.seed': task['noise_seed']}
    node_params = node_parameters(config)
    if task.get('estimator'):
        node_params['estimator_node'] = {**node_params['estimator_node'], **task['estimator']}
    s = run_scenario(model, world, 'hct', task['plan_payload'], mission, 'kinetostatic',
                     node_params=node_params).summary
    weighed = s['weighed_object_kg']
    predicted = predict_final_state({**world, **node_params['allocator_node']}, mission, 'hct',
                                    task['plan_payload'], weighed_kg=weighed)
    alarms = sorted({r['actuator'] for r in s['response'] if r['kind'] == 'failure'})
    overload = s['tension_over_rating']
    ok = not alarms and s['limit_violations'] == 0 and predicted.admits(s['final_state']) \
        and (s['final_state'] != 'nominal' or s['success'])
    if task.get('must_fly'):  # a rig the model should fly: nominal, and no true overload
        ok = ok and s['final_state'] == 'nominal' and bool(s['success']) and \
            not overload['true']
    return {'key': task['key'], 'k': task['k'], 'seed': task['seed'],
            'baseline': bool(task.get('estimator')),
            'plan_payload': task['plan_payload'], 'truth': task['truth'],
            'predicted': '/'.join((predicted.final_state, *predicted.also)),
            'marginal': bool(predicted.also), 'final_state': s['final_state'],
            'weighed_kg': weighed,
            'weigh_error_kg': None if weighed is None else
            weighed - float(task['truth']['payload_kg']),
            'success': bool(ok), 'false_alarms': alarms,
            'rms_error_mm': 1e3 * s['rms_position_error_m'],
            'max_error_mm': 1e3 * s['max_position_error_m'],
            'peak_speed_m_s': s['peak_speed_judged_m_s'],
            'true_over_rating': overload['true'],
            'true_max_over_N': overload['true_max_over_N'],
            'failure_reason': s['failure_reason']}


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize(rows: Sequence[Mapping[str, Any]], worst: int = 5) -> dict[str, Any]:
    """The success rate with its Wilson interval, p50/p95/p99 of the errors, the worst cases."""
    n = len(rows)
    ok = sum(r['success'] for r in rows)
    low, high = wilson(ok, n)
    rms = np.array([r['rms_error_mm'] for r in rows]) if rows else np.zeros(1)
    top = np.array([r['max_error_mm'] for r in rows]) if rows else np.zeros(1)
    pct = {q: (float(np.percentile(rms, q)), float(np.percentile(top, q))) for q in (50, 95, 99)}
    ranked = sorted(rows, key=lambda r: (r['success'], -r['max_error_mm']))[:worst]
    weigh = np.abs([r['weigh_error_kg'] for r in rows if r.get('weigh_error_kg') is not None])
    return {'worlds': n, 'successes': ok, 'success_rate': ok / n if n else 0.0,
            'wilson_95': [low, high],
            'marginal': sum(bool(r.get('marginal')) for r in rows),
            'weigh_error_kg': {'weighed': int(weigh.size), **(
                {f'p{q}': float(np.percentile(weigh, q)) for q in (50, 95, 99)} |
                {'max': float(np.max(weigh))} if weigh.size else {})},
            'rms_error_mm': {f'p{q}': v[0] for q, v in pct.items()},
            'max_error_mm': {f'p{q}': v[1] for q, v in pct.items()},
            'final_states': {s: sum(r['final_state'] == s for r in rows)
                             for s in sorted({r['final_state'] for r in rows})},
            'worst': [{'k': r['k'], 'success': r['success'], 'predicted': r['predicted'],
                       'final_state': r['final_state'], 'max_error_mm': r['max_error_mm'],
                       'failure_reason': r['failure_reason']} for r in ranked]}


def report(summary: Mapping[str, Any], seed: int) -> str:
    """monte_carlo.md."""
    low, high = summary['wilson_95']
    lines = [f"{summary['successes']} of {summary['worlds']} worlds (seed {seed}) succeed: "
             f"{100 * summary['success_rate']:.1f} % (Wilson 95 %: {100 * low:.1f}-"
             f"{100 * high:.1f} %). {summary['marginal']} of the worlds are marginal: the "
             f"capacity model gives them more than one end (its weighed mass or a flight at "
             f"the world's limit can tip the supervisor's decision; docs/faults.md), and any "
             f"of those is as predicted.", '',
             '| error [mm] | p50 | p95 | p99 |', '| --- | ---: | ---: | ---: |']
    for name in ('rms_error_mm', 'max_error_mm'):
        v = summary[name]
        lines.append(f"| {name[:3]} | {v['p50']:.2f} | {v['p95']:.2f} | {v['p99']:.2f} |")
    weigh = summary['weigh_error_kg']
    if weigh['weighed']:
        lines += ['', f"The weigh at the grasp, off the object's true mass in water by [kg] "
                      f"(|error|, {weigh['weighed']} worlds): p50 {weigh['p50']:.2f}, p95 "
                      f"{weigh['p95']:.2f}, p99 {weigh['p99']:.2f}, max {weigh['max']:.2f}."]
    lines += ['', 'Final states: ' + ', '.join(f'{k} {v}' for k, v in
                                               summary['final_states'].items()), '',
              '| world (`--case`) | passed | predicted | final state | max error [mm] | why |',
              '| ---: | --- | --- | --- | ---: | --- |']
    for w in summary['worst']:
        lines.append(f"| {w['k']} | {'yes' if w['success'] else '**no**'} | {w['predicted']} | "
                     f"{w['final_state']} | {w['max_error_mm']:.1f} | "
                     f"{w['failure_reason'] or '-'} |")
    return '\n'.join(lines) + '\n'


def write(rows: Sequence[Mapping[str, Any]], out: Path, seed: int, provenance: str = '',
          with_json: bool = True) -> dict[str, Any]:
    """monte_carlo.md, and monte_carlo.json (the summary and every world) unless not
    `with_json` (docs/results keeps the report only)."""
    summary = summarize(rows)
    out.mkdir(parents=True, exist_ok=True)
    if with_json:
        (out / 'monte_carlo.json').write_text(json.dumps(
            {'seed': seed, 'summary': summary, 'worlds': list(rows)}, indent=1) + '\n')
    (out / 'monte_carlo.md').write_text((provenance + '\n' if provenance else '') +
                                        report(summary, seed))
    return summary


def rigs_report(all_rows: Sequence[Mapping[str, Any]], seed: int) -> str:
    """uncalibrated.md: every rig, its survey's largest errors and how it flew, and how it
    flew on the baseline estimator."""
    rows = [r for r in all_rows if not r.get('baseline')]
    baseline = {r['k']: r for r in all_rows if r.get('baseline')}
    ok = sum(r['success'] for r in rows)
    overloaded = sum(bool(r['true_over_rating']) for r in rows)
    r = SURVEY
    lines = [f"{ok} of {len(rows)} rigs (seed {seed}) fly the mission uncalibrated, with the "
             f"estimator in the loop, to its end within `mission.tolerance` (nominal), with no "
             f"false alarm; {overloaded or 'none'} with a true tension above the rating. Each "
             f"rig differs from the model by a survey's errors, independent and uniform: "
             f"anchor coordinates +-{1e3 * r['anchor_m']:g} mm, attachment coordinates "
             f"+-{1e3 * r['attachment_m']:g} mm, drum zero offsets "
             f"+-{1e3 * r['encoder_offset_m']:g} mm, load-cell bias +-{r['load_cell_bias_N']:g} N "
             f"and scale +-{100 * r['load_cell_scale']:g} %."]
    if baseline:
        flown = sum(b['success'] for b in baseline.values())
        ends = sorted({b['final_state'] for b in baseline.values()})
        lines += ['', f"With the length residuals weighted by the encoders' noise alone "
                      f"({', '.join(f'`{k}` {v:g}' for k, v in BASELINE.items())}), "
                      f"{flown} of {len(baseline)} fly: "
                      + ', '.join(f"{sum(b['final_state'] == e for b in baseline.values())} "
                                  f"{e}" for e in ends) + '.']
    lines += ['', '| rig (`--case`) | anchor [mm] | attachment [mm] | drum zero [mm] | '
                  'bias [N] | scale [%] | final state | rms / max error [mm] | true tension '
                  'over the rating | passed | baseline estimator |',
              '| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | --- | --- | --- |']
    def largest(truth: Mapping[str, Any], key: str, scale: float = 1.0,
                less: float = 0.0) -> float:
        return scale * float(np.max(np.abs(np.asarray(truth[key], dtype=float) - less)))
    for row in rows:
        t = row['truth']
        over = (f"{row['true_over_rating']} samples, up to {row['true_max_over_N']:.0f} N"
                if row['true_over_rating'] else 'none')
        lines.append(
            f"| {row['k']} | {largest(t, 'anchor_offsets', 1e3):.1f} | "
            f"{largest(t, 'attachment_offsets', 1e3):.1f} | "
            f"{largest(t, 'encoder_offset', 1e3):.1f} | {largest(t, 'load_cell_bias'):.1f} | "
            f"{largest(t, 'load_cell_scale', 100, 1.0):.1f} | "
            f"{row['final_state']} | {row['rms_error_mm']:.1f} / {row['max_error_mm']:.1f} | "
            f"{over} | {'yes' if row['success'] else '**no**'} | "
            f"{baseline[row['k']]['final_state'] if row['k'] in baseline else '-'} |")
    return '\n'.join(lines) + '\n'


def write_rigs(rows: Sequence[Mapping[str, Any]], out: Path, seed: int, provenance: str = '',
               with_json: bool = True) -> int:
    """uncalibrated.md (and uncalibrated.json, every rig, unless not `with_json`); returns how
    many rigs passed."""
    out.mkdir(parents=True, exist_ok=True)
    if with_json:
        (out / 'uncalibrated.json').write_text(json.dumps(
            {'seed': seed, 'rigs': list(rows)}, indent=1) + '\n')
    (out / 'uncalibrated.md').write_text((provenance + '\n' if provenance else '') +
                                         rigs_report(rows, seed))
    return sum(r['success'] for r in rows if not r.get('baseline'))

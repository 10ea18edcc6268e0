"""`hct-rov robustness`: the paper's mission in worlds that differ from the model (no rclpy).

Each case changes only `sim.truth.*` (hct_rov_sim.truth) or the plan's payload; the
controller keeps the model. Cases run in parallel processes, offline with the estimator in
the loop; the table says, per case, what differs, whether the mission succeeded, the tracking
and estimation errors, the peaks, the payload estimate's error, the false alarms (no fault is
injected, so every actuator declared failed is one) and the final state. The matrix flies
the world-aware controller (`WORLD_AWARE`: the disturbance observer, the weigh holds, the
state filter; the shipped default), whatever the configuration says.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.exceptions import ModelError
from hct_rov_sim.monte_carlo import survey_errors


@dataclass(frozen=True)
class Case:
    """A named world: `truth` holds `sim.truth.*` keys (without the prefix); `payload_kg` is
    what the plan carries (a mass or "unknown"). Its expected outcome is the final state the
    capacity model predicts (`expected_outcome`): "nominal", or the safe end of a world beyond
    the actuators' capacity ("grasp_refused", "released", "abandoned")."""

    name: str
    what: str
    truth: Mapping[str, Any] = field(default_factory=dict)
    payload_kg: float | str = 250.0


#: The world-aware controller the matrix flies (the shipped default; set here so that a
#: configuration that turns a piece off still gets the matrix's verdicts on the whole).
WORLD_AWARE = {'control.disturbance_bandwidth': 2.0, 'control.weigh_payload': True}
WORLD_AWARE_ESTIMATOR = {'state_filter.enabled': True}
#: The paper's controller: the plan's payload fed forward plus PD, nothing learned
#: (allocator_node parameters; the comparisons and the stored pre-observer references).
PAPERS_CONTROLLER = {'control.disturbance_bandwidth': 0.0, 'control.weigh_payload': False,
                     'safety.proof_tension': 0.0, 'safety.overload_response': 'hold'}

#: Each anchor 1 cm off in a pattern that nearly rotates the frame: benign, the estimate
#: moves with it.
ANCHORS_1CM = [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, -0.01, 0.0, 0.0, 0.0, -0.01, 0.0]
#: A survey's anchors, each coordinate off on its own (`monte_carlo.survey_errors`, seed 35).
ANCHORS_INDEPENDENT = survey_errors(np.random.default_rng(35), 4)['anchor_offsets']

CASES: tuple[Case, ...] = (
    Case('nominal', 'the world is the model'),
    Case('payload_-20pct', 'payload 200 kg, plan 250 kg', {'payload_kg': 200.0}),
    Case('payload_+5pct', 'payload 262.5 kg, plan 250 kg', {'payload_kg': 262.5}),
    Case('payload_unknown', 'payload 250 kg, plan: unknown', {'payload_kg': 250.0}, 'unknown'),
    Case('trim_+2kg', 'buoyant by 2 kg (displaced 78.35 kg)', {'displaced_mass': 78.35}),
    Case('trim_-2kg', 'heavy by 2 kg (displaced 74.35 kg)', {'displaced_mass': 74.35}),
    Case('com_1cm', 'COM 1 cm off in x', {'com': [0.01, 0.0, 0.0]}),
    Case('disturbance', 'constant (5, 0, -30) N and 2 N m of yaw',
         {'disturbance': [5.0, 0.0, -30.0, 0.0, 0.0, 2.0]}),
    Case('current_0.1', '0.1 m/s current along x', {'current': [0.1, 0.0, 0.0]}),
    Case('thrusters_80pct', 'every thruster gives 80 % of its command',
         {'thruster_efficiency': 0.8}),
    Case('thruster5_50pct', 't5 (vertical) gives 50 %',
         {'thruster_efficiency': [1.0, 1.0, 1.0, 1.0, 0.5, 1.0, 1.0, 1.0]}),
    Case('load_cell_bias_+5N', 'every load cell reads 5 N high', {'load_cell_bias': 5.0}),
    Case('EA_-30pct', 'cables 30 % softer (EA 8.4e5 N)', {'cable_axial_stiffness': 8.4e5}),
    Case('anchors_1cm', 'each anchor 1 cm off its survey, the frame nearly rotated',
         {'anchor_offsets': ANCHORS_1CM}),
    Case('anchor_high_1cm', 'anchor 2 surveyed 1 cm low (the true one 1 cm higher)',
         {'anchor_offsets': [0.0] * 5 + [0.01] + [0.0] * 6}),
    Case('anchors_independent', 'every anchor coordinate off by up to 1 cm, independently',
         {'anchor_offsets': ANCHORS_INDEPENDENT}),
    Case('combined', 'payload 240 kg, trim +1 kg, COM 5 mm, current 0.05 m/s, thrusters 90 %',
         {'payload_kg': 240.0, 'displaced_mass': 77.35, 'com': [0.005, 0.0, 0.0],
          'current': [0.05, 0.0, 0.0], 'thruster_efficiency': 0.9}),
    Case('nominal_15kg', 'the 15 kg mission: the world is the model', payload_kg=15.0),
    Case('payload_unknown_15kg', 'payload 15 kg, plan: unknown', {'payload_kg': 15.0},
         'unknown'),
    Case('trim_+2kg_15kg', 'the 15 kg mission, buoyant by 2 kg', {'displaced_mass': 78.35},
         15.0),
    Case('beyond_capacity_300kg', 'payload 300 kg, plan 250 kg', {'payload_kg': 300.0}),
)


def case_named(name: str) -> Case:
    for case in CASES:
        if case.name == name:
            return case
    raise ModelError('case', name, 'unknown; known: ' + ', '.join(c.name for c in CASES))


def world_of(case: Case, params: Mapping[str, Any]) -> dict[str, Any]:
    """The case's world: the model's parameters with its `sim.truth.*` keys."""
    return {**params, **{f'sim.truth.{k}': v for k, v in case.truth.items()}}


def expected_outcome(case: Case, config: str | Path, mission: str | Path) -> str:
    """The final state the capacity model predicts the case ends in
    (hct_rov_sim.outcome_model.predict_final_state)."""
    from hct_rov_control.model import read_parameters_file
    from hct_rov_sim.outcome_model import predict_final_state

    params = read_parameters_file(config)
    allocator = read_parameters_file(config, 'allocator_node')
    return predict_final_state({**world_of(case, params), **allocator, **WORLD_AWARE},
                               Path(mission), 'hct', case.payload_kg).final_state


def run_case(case: Case, config: str, mission: str, out: str) -> dict[str, Any]:
    """One case offline, estimator in the loop; its row (and its scenario files under out)."""
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_sim.closed_loop import node_parameters, run_scenario

    params = read_parameters_file(config)
    model = model_from_parameters(params)
    world = world_of(case, params)
    node_params = node_parameters(config)
    node_params['allocator_node'].update(WORLD_AWARE)
    node_params['estimator_node'].update(WORLD_AWARE_ESTIMATOR)
    result = run_scenario(model, world, 'hct', case.payload_kg, mission, 'kinetostatic',
                          node_params=node_params)
    result.write(Path(out) / case.name)
    return row_of(case, result.summary, expected_outcome(case, config, mission))


#: The cases `--through-ros` flies through the node graph by default.
THROUGH_ROS = ('nominal', 'payload_unknown', 'trim_+2kg')


def run_through_ros_subset(config: Path, mission: Path, out: Path, cases: Sequence[Case],
                           domain_id: int, jobs: int = 1) -> list[dict[str, Any]]:
    """Each case through the node graph in lockstep, `jobs` graphs at once (each in a ROS
    domain of its own, the first in `domain_id`: hct_rov_sim.concurrent_runs), with the same
    world-aware controller; writes out/robustness.{json,md}."""
    from functools import partial

    from hct_rov_sim.concurrent_runs import run_concurrently

    rows = run_concurrently([partial(fly_case_through_ros, config, mission, out, case)
                             for case in cases], jobs, domain_id)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'robustness.json').write_text(json.dumps({'cases': rows}, indent=2) + '\n')
    (out / 'robustness.md').write_text('Through the ROS graph (lockstep).\n\n' + table(rows))
    return rows


def fly_case_through_ros(config: Path, mission: Path, out: Path, case: Case,
                         domain_id: int) -> dict[str, Any]:
    """One case through the node graph in `domain_id`; writes out/<case>, returns its row."""
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_sim.graph_scenario import run_through_ros

    params = read_parameters_file(config)
    world = world_of(case, params)
    result = run_through_ros(model_from_parameters(params), config, world, 'hct',
                             case.payload_kg, mission, out / case.name, domain_id,
                             'kinetostatic', node_params={'allocator_node': WORLD_AWARE,
                                                          'estimator_node': WORLD_AWARE_ESTIMATOR})
    result.write(out / case.name)
    return row_of(case, result.summary, expected_outcome(case, config, mission))


def row_of(case: Case, s: Mapping[str, Any], expected: str) -> dict[str, Any]:
    """A case's verdict and figures from its scenario summary, against its `expected` final
    state (the capacity model's). No fault is injected: "nominal" is met by a successful
    flight (a sensor left out on the way, "degraded", included)."""
    final = s['final_state']
    # Every actuator declared failed, recovered or not, is a false alarm.
    alarms = sorted({r['actuator'] for r in s['response'] if r['kind'] == 'failure'})
    passed = not alarms and s['limit_violations'] == 0 and (
        s['success'] if expected == 'nominal' else final == expected)
    return {
        'case': case.name, 'differs': case.what, 'expected': expected, 'passed': bool(passed),
        'success': s['success'],
        'rms_error_mm': 1e3 * s['rms_position_error_m'],
        'max_error_mm': 1e3 * s['max_position_error_m'],
        'estimation_rms_mm': 1e3 * s.get('estimation_rms_position_error_m', float('nan')),
        'peak_thrust_N': s['max_abs_thrust_N'], 'peak_tension_N': s['max_tension_N'],
        'thrust_step_rms_N': s['thrust_step_rms_N'],
        'payload_estimate_error_kg': s.get('payload_estimate_error_kg'),
        'payload_identified_s': s.get('payload_identified_s'),
        'false_alarms': alarms, 'final_state': final,
        'reason': s['failure_reason']}


def run_matrix(config: Path, mission: Path, out: Path, jobs: int = 2,
               cases: Sequence[Case] = CASES) -> list[dict[str, Any]]:
    """Every case in `jobs` processes; writes robustness.json, robustness.md and
    robustness.png into out."""
    out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        rows = list(pool.map(run_case, cases, [str(config)] * len(cases),
                             [str(mission)] * len(cases), [str(out)] * len(cases)))
    (out / 'robustness.json').write_text(json.dumps({'cases': rows}, indent=2) + '\n')
    (out / 'robustness.md').write_text(table(rows))
    plot(rows, out / 'robustness.png')
    return rows


def table(rows: Sequence[Mapping[str, Any]]) -> str:
    """robustness.md: one row per case."""
    def num(v: Any, fmt: str = '.1f') -> str:
        return '-' if v is None else format(v, fmt)
    lines = ['| case | what differs | passed | RMS / max error [mm] | estimate RMS [mm] | '
             'peak thrust [N] | peak tension [N] | payload error [kg] | identified [s] | '
             'false alarms | final state |',
             '| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |']
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['differs']} | {'yes' if r['passed'] else '**no**'} | "
            f"{r['rms_error_mm']:.2f} / {r['max_error_mm']:.1f} | {num(r['estimation_rms_mm'], '.2f')} | "
            f"{r['peak_thrust_N']:.1f} | {r['peak_tension_N']:.0f} | "
            f"{num(r['payload_estimate_error_kg'], '.2f')} | {num(r['payload_identified_s'], '.2f')} | "
            f"{', '.join(r['false_alarms']) or 'none'} | {r['final_state']}"
            + (f" ({r['reason']})" if r['expected'] != 'nominal' else '') + ' |')
    return '\n'.join(lines) + '\n'


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """One figure: RMS and max tracking error per case, the tolerance marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = [r['case'] for r in rows]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    x = range(len(rows))
    ax.bar([k - 0.2 for k in x], [r['rms_error_mm'] for r in rows], 0.4, label='RMS')
    ax.bar([k + 0.2 for k in x], [r['max_error_mm'] for r in rows], 0.4, label='max')
    ax.axhline(50.0, color='k', ls='--', lw=0.8, label='mission tolerance (50 mm)')
    ax.set_xticks(list(x), names, rotation=40, ha='right', fontsize=8)
    ax.set_ylabel('tracking error [mm]')
    ax.set_title('HCT 250 kg mission, estimator in the loop, world != model')
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""The fault x phase matrix: every fault kind at every phase of a mission, with the outcome
the capacity model predicts (no rclpy).

Phases, from the mission's plan (its first attach event at `ta`, its payload ramp `r`, its
end `T`): descending (0.25 ta), before_grasp (0.75 ta), grasp (ta + r / 2), carrying
((ta + r + T) / 2) and home (T + 1 s, the vehicle back and holding). Fault kinds: each
cable, each slipping winch, each thruster, each encoder, each load cell, the IMU, the
pressure sensor, and a drop (from the grasp on: before it the gripper holds nothing).
Payloads: 15 kg, 250 kg, and a plan that does not know it ("unknown") with 250 kg in the
world. Each run flies offline with the estimator in the loop.

A run passes when its final state meets the prediction
(outcome_model.predict_final_state, `outcome_matches`), its true speed stays within
`MAX_SPEED` (outside the 0.5 s after an uncommanded load transfer, where physics
decides), it meets no floor or wall faster than 0.1 m/s, and no command leaves its limits.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hct_rov_control.model import HctRovModel

PHASES = ('descending', 'before_grasp', 'grasp', 'carrying', 'home')
PAYLOADS: tuple[float | str, ...] = (15.0, 250.0, 'unknown')
UNKNOWN_WORLD_KG = 250.0   #: the world's object when the plan does not know it [kg]
MAX_SPEED = 0.25           #: the judged speed bound [m/s]: 2.5 times the planner's limit
MAX_CONTACT_SPEED = 0.1    #: the fastest a floor or wall may be met [m/s]


def fault_kinds(model: HctRovModel) -> list[str]:
    """`KIND:INDEX` of every fault the matrix flies."""
    kinds = [f'{kind}:{i}' for kind in ('cable', 'slack') for i in range(1, model.m + 1)]
    kinds += [f'thruster:{j}' for j in range(1, model.p + 1)]
    kinds += [f'{kind}:{i}' for kind in ('encoder', 'load_cell') for i in range(1, model.m + 1)]
    return kinds + ['imu:1', 'pressure:1', 'drop:1']


def phase_times(plan) -> dict[str, float]:
    """The instant [s] of each phase of `plan` (hct_rov_control.trajectory.Plan).

    Raises:
        ValueError: the plan has no attach event (no grasp to put faults around).
    """
    attach = next((e.t for e in plan.events if e.kind == 'attach_payload'), None)
    if attach is None:
        raise ValueError('the mission has no attach_payload event: no phases to fault')
    ramp, end = plan.payload_ramp, plan.duration
    return {'descending': round(0.25 * attach, 3), 'before_grasp': round(0.75 * attach, 3),
            'grasp': round(attach + 0.5 * ramp, 3),
            'carrying': round(0.5 * (attach + ramp + end), 3), 'home': round(end + 1.0, 3)}


def tasks(model: HctRovModel, plan, config: Path, mission: Path,
          phases: Sequence[str] = PHASES, payloads: Sequence[float | str] = PAYLOADS,
          kinds: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The matrix's runs, each a task for `fly_task`."""
    times = phase_times(plan)
    out = []
    for payload in payloads:
        for kind in kinds or fault_kinds(model):
            for phase in phases:
                if kind.startswith('drop') and phase in ('descending', 'before_grasp'):
                    continue
                label = payload if isinstance(payload, str) else f'{payload:g}kg'
                out.append({'key': f'{kind.replace(":", "")}-{phase}-{label}',
                            'fault': f'{kind}@{times[phase]:g}', 'phase': phase,
                            'payload': payload, 'config': str(config), 'mission': str(mission)})
    return out


def fly_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One run of the matrix, and its verdict against the capacity model's prediction."""
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_sim.closed_loop import node_parameters, run_scenario
    from hct_rov_sim.faults import Fault
    from hct_rov_sim.outcome_model import outcome_matches, predict_final_state

    config, mission = Path(task['config']), Path(task['mission'])
    params = read_parameters_file(config)
    if task['payload'] == 'unknown':
        params = {**params, 'sim.truth.payload_kg': UNKNOWN_WORLD_KG}
    model = model_from_parameters(params)
    node_params = node_parameters(config)
    fault = Fault.parse(task['fault'], model)
    s = run_scenario(model, params, 'hct', task['payload'], mission, 'kinetostatic',
                     faults=[fault], node_params=node_params).summary
    predicted = predict_final_state({**params, **node_params['allocator_node']}, mission,
                                    'hct', task['payload'], [fault])
    checks = {
        'outcome': outcome_matches(predicted.final_state, s['final_state']),
        'speed': s['peak_speed_judged_m_s'] <= MAX_SPEED,
        'contact': s['contact_speed_m_s'] <= MAX_CONTACT_SPEED,
        'limits': s['limit_violations'] == 0,
    }
    return {
        'key': task['key'], 'fault': task['fault'], 'phase': task['phase'],
        'payload': task['payload'], 'predicted': predicted.final_state,
        'predicted_reason': predicted.reason, 'final_state': s['final_state'],
        'passed': all(checks.values()), 'failed_checks': [k for k, v in checks.items() if not v],
        'peak_speed_m_s': s['peak_speed_judged_m_s'], 'contact_speed_m_s': s['contact_speed_m_s'],
        'max_error_mm': 1e3 * s['max_position_error_m'],
        'said': [f"{r['t']:.2f} s {r['kind']}" + (f" {r.get('actuator') or r.get('channel')}"
                                                  if r.get('actuator') or r.get('channel')
                                                  else '') for r in s['response']],
        'failure_reason': s['failure_reason'],
    }


def table(rows: Sequence[Mapping[str, Any]]) -> str:
    """faults.md: one row a run."""
    passed = sum(r['passed'] for r in rows)
    lines = [f'{passed} of {len(rows)} runs end as the capacity model predicts, within '
             f'{MAX_SPEED:g} m/s and without meeting the floor or a wall faster than '
             f'{MAX_CONTACT_SPEED:g} m/s.', '',
             '| fault | phase | payload | predicted | final state | passed | peak speed [m/s] '
             '| max error [mm] | what the suite said |',
             '| --- | --- | --- | --- | --- | --- | ---: | ---: | --- |']
    for r in rows:
        payload = r['payload'] if isinstance(r['payload'], str) else f"{r['payload']:g} kg"
        verdict = 'yes' if r['passed'] else f"**no** ({', '.join(r['failed_checks'])})"
        lines.append(f"| `{r['fault']}` | {r['phase']} | {payload} | {r['predicted']} | "
                     f"{r['final_state']} | {verdict} | {r['peak_speed_m_s']:.3f} | "
                     f"{r['max_error_mm']:.1f} | {'; '.join(r['said']) or 'nothing'} |")
    return '\n'.join(lines) + '\n'


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """faults.png: per payload, fault kind x phase, coloured by the final state, crossed
    where the run failed its checks."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    states = ['nominal', 'degraded', 'grasp_refused', 'released', 'dropped', 'abandoned',
              'failed']
    payloads = list(dict.fromkeys(str(r['payload']) for r in rows))
    kinds = list(dict.fromkeys(r['fault'].split('@')[0] for r in rows))
    fig, axes = plt.subplots(1, len(payloads), figsize=(4 * len(payloads), 0.28 * len(kinds) + 2),
                             squeeze=False)
    cmap = plt.get_cmap('tab10', len(states))
    for ax, payload in zip(axes[0], payloads):
        grid = np.full((len(kinds), len(PHASES)), np.nan)
        for r in rows:
            if str(r['payload']) != payload:
                continue
            i, j = kinds.index(r['fault'].split('@')[0]), PHASES.index(r['phase'])
            grid[i, j] = states.index(r['final_state']) if r['final_state'] in states else 6
            if not r['passed']:
                ax.text(j, i, 'x', ha='center', va='center', color='k')
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(states) - 0.5, aspect='auto')
        ax.set_xticks(range(len(PHASES)), PHASES, rotation=45, ha='right', fontsize=7)
        ax.set_yticks(range(len(kinds)), kinds, fontsize=7)
        ax.set_title(f'payload {payload}', fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=cmap(k)) for k in range(len(states))]
    fig.legend(handles, states, loc='lower center', ncol=len(states), fontsize=7)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(rows: Sequence[Mapping[str, Any]], out: Path, provenance: str = '',
          with_json: bool = True) -> None:
    """faults.md (with the provenance header first), faults.png and faults.json."""
    out.mkdir(parents=True, exist_ok=True)
    if with_json:
        (out / 'faults.json').write_text(json.dumps(list(rows), indent=1) + '\n')
    (out / 'faults.md').write_text((provenance + '\n' if provenance else '') + table(rows))
    plot(rows, out / 'faults.png')

"""The in-process closed loop reproduces the paper's four outcomes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hct_rov_control.model import model_from_parameters, read_parameters_file
from hct_rov_sim.closed_loop import run_scenario

from conftest import REPO, hct_rov

PAPER = REPO / 'config' / 'missions' / 'paper.yaml'


@pytest.fixture(scope='module')
def params():
    return read_parameters_file(REPO / 'config' / 'lirmm_pool.yaml')


def _outcome(params, mode: str, kg: float) -> dict:
    return run_scenario(model_from_parameters(params), params, mode, kg, PAPER).summary


@pytest.fixture(scope='module')
def outcomes(params):
    """The paper's four, two at a time (one process per core)."""
    from concurrent.futures import ProcessPoolExecutor

    keys = [(mode, kg) for mode in ('rov', 'hct') for kg in (15.0, 250.0)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        summaries = list(pool.map(_outcome, [params] * len(keys), *zip(*keys)))
    return dict(zip(keys, summaries))


REQUIRED = {'mode', 'payload_kg', 'success', 'failure_reason', 'max_abs_thrust_N',
            'max_tension_N', 'rms_position_error_m', 'max_position_error_m', 'goal_reached_s',
            'home_reached_s', 'saturation_fraction', 'limit_violations', 'sim_time_s',
            'wall_time_s'}


def test_summaries_have_every_key_and_no_limit_violation(outcomes):
    for key, summary in outcomes.items():
        assert REQUIRED <= set(summary)
        assert summary['limit_violations'] == 0
        assert summary['sim_time_s'] == pytest.approx(85.0, abs=0.05)
        # No false alarm from the actuator monitor on a healthy vehicle; beyond capacity
        # (rov, 250 kg) the grasp is refused, no actuator blamed.
        if key == ('rov', 250.0):
            assert summary['final_state'] == 'grasp_refused'
            assert summary['failed_actuators'] == []
            assert [r['kind'] for r in summary['response']] == ['grasp_refused']
        else:
            assert summary['final_state'] == 'nominal' and summary['response'] == []
    hct, rov = outcomes[('hct', 15.0)], outcomes[('rov', 15.0)]
    assert 1 - hct['max_abs_thrust_carrying_N'] / rov['max_abs_thrust_carrying_N'] >= 0.95


def test_rov_15kg_succeeds_on_thrusters_alone(outcomes):
    s = outcomes[('rov', 15.0)]
    assert s['success'], s['failure_reason']
    assert s['max_tension_N'] == 0.0  # the cables stay slack
    assert 36.0 < s['max_abs_thrust_N'] <= 60.0
    assert s['goal_reached_s'] < 40.0 < s['home_reached_s'] <= 80.0


def test_rov_250kg_fails_and_says_why(outcomes):
    """The thrusters alone hold 23 kg at the grasp: the supervisor refuses the 250 kg object
    at the first instant of its ramp, says what the thrusters hold, and flies home empty."""
    s = outcomes[('rov', 250.0)]
    assert not s['success']
    assert s['failure_reason'].startswith('grasp refused at t = 40.0')
    assert 'beyond the capacity here without cable1, cable2, cable3, cable4' in \
        s['failure_reason']
    assert s['home_reached_s'] is not None and s['max_position_error_m'] < 0.05
    assert s['max_abs_thrust_N'] < 60.0 and s['limit_violations'] == 0


def proof_thrust(model) -> float:
    """The largest thrust [N] each of the four vertical thrusters needs to hold down the
    empty vehicle's cables at the supervisor's proof tension (25 N), home or 1 m deeper."""
    from hct_rov_control.kinematics import wrench_matrices

    pull = []
    for z in (0.0, 1.0):
        _, W_c, _ = wrench_matrices(model, np.array([1.6, 2.211, z, 0.0, 0.0, -0.322645]))
        pull.append(float(np.sum(W_c[2])) * 25.0)
    return max(pull) / 4


@pytest.mark.parametrize('kg', [15.0, 250.0])
def test_hct_succeeds_with_both_payloads(outcomes, params, kg):
    s = outcomes[('hct', kg)]
    assert s['success'], s['failure_reason']
    assert s['max_position_error_m'] < 0.05
    assert s['rms_position_error_m'] < 0.005
    assert s['max_tension_N'] <= 1000.0
    # Empty, the thrusters hold the cables down at their proof tension; carrying, the
    # cables take the load.
    assert s['max_abs_thrust_N'] <= proof_thrust(model_from_parameters(params)) + 1.0
    assert s['max_abs_thrust_carrying_N'] < 15.0


def test_hct_cuts_the_peak_thrust_of_the_15kg_mission(outcomes):
    """Carrying, the load sharing the paper is about; over the whole mission the empty
    vehicle's proof tension sets the HCT peak."""
    rov, hct = outcomes[('rov', 15.0)], outcomes[('hct', 15.0)]
    assert 1 - hct['max_abs_thrust_carrying_N'] / rov['max_abs_thrust_carrying_N'] > 0.85
    assert 1 - hct['max_abs_thrust_N'] / rov['max_abs_thrust_N'] > 0.4


def test_runs_repeat_exactly(params, tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text('payload_kg: 15\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.3], '
                       'duration: 3}\n  - {event: attach_payload}\n  - {goto: home, duration: 3}\n')
    model = model_from_parameters(params)
    params = dict(params, **{'sim.settle_time': 0.5})
    a = run_scenario(model, params, 'hct', 15.0, mission)
    b = run_scenario(model, params, 'hct', 15.0, mission)
    np.testing.assert_array_equal(a.rows, b.rows)


def test_scenario_cli_writes_csv_summary_and_plots(tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text('payload_kg: 15\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], '
                       'duration: 3}\n  - {event: attach_payload}\n  - {goto: home, until: 6}\n')
    out = tmp_path / 'run'
    proc = hct_rov('scenario', '--mode', 'hct', '--payload', '15', '--mission', str(mission),
                   '--offline', '--out', str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['success'] and REQUIRED <= set(summary)
    header = (out / 'timeseries.csv').read_text().splitlines()[0].split(',')
    assert header[:4] == ['t', 'ref_x', 'ref_y', 'ref_z']
    assert {'tension_cable1', 'thrust_t8', 'payload_kg', 'position_error'} <= set(header)
    assert sorted(p.name for p in (out / 'plots').glob('*.png')) == [
        'pose.png', 'tensions.png', 'thrusters.png', 'tracking_error.png',
        'velocity_acceleration.png']
    bad = hct_rov('scenario', '--mode', 'hct', '--payload', '-1', '--offline', '--out', str(out))
    assert bad.returncode == 2 and '--payload: expected a mass in water >= 0' in bad.stderr


def test_hct_250kg_on_the_estimate_from_noisy_sensors(params):
    """The loop closed on the forward-kinetostatics estimate (default noise, IMU and depth)."""
    model = model_from_parameters(params)
    s = run_scenario(model, params, 'hct', 250.0, PAPER, 'kinetostatic').summary
    assert s['success'], s['failure_reason']
    assert s['estimation_rms_position_error_m'] <= 0.005
    assert s['estimator'] == 'kinetostatic (with IMU and depth)'
    assert s['limit_violations'] == 0


def test_paper_command_writes_the_comparison(tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text('payload_kg: 15\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], '
                       'duration: 3}\n  - {event: attach_payload}\n  - {goto: home, until: 6}\n')
    out = tmp_path / 'paper'
    proc = hct_rov('paper', '--mission', str(mission), '--out', str(out), timeout=600)
    assert proc.returncode == 0, proc.stderr
    comparison = json.loads((out / 'comparison.json').read_text())
    assert set(comparison['scenarios']) == {'rov_15kg', 'rov_250kg', 'hct_15kg', 'hct_250kg'}
    runs = comparison['scenarios']
    assert not runs['rov_250kg']['success']
    assert runs['rov_250kg']['final_state'] == 'grasp_refused'
    assert 'beyond the capacity here' in runs['rov_250kg']['failure_reason']
    assert runs['hct_250kg']['success'] and runs['rov_15kg']['success']
    expected = 1 - runs['hct_15kg']['max_abs_thrust_N'] / runs['rov_15kg']['max_abs_thrust_N']
    assert comparison['thrust_reduction_15kg'] == expected
    assert '| hct_250kg | yes |' in (out / 'comparison.md').read_text()
    # Each of the four ends as the capacity model predicts from the plan alone.
    from hct_rov_control.model import default_config_path, read_parameters_file
    from hct_rov_sim.outcome_model import predict_final_state

    params = read_parameters_file(default_config_path())
    for name, run in runs.items():
        mode, kg = name.split('_')
        predicted = predict_final_state(params, mission, mode, float(kg[:-2]))
        assert predicted.final_state == run['final_state'], (name, predicted, run)
    assert (out / 'hct_250kg' / 'plots' / 'pose.png').is_file()

"""Faults in the in-process loop: each actuator and sensor failure has a specified outcome, no
command leaves its limits or carries NaN, and the summary says what happened and when."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import model_from_parameters, read_parameters_file
from hct_rov_sim.closed_loop import run_scenario
from hct_rov_sim.faults import Fault
from hct_rov_sim.outcome_model import outcome_matches, predict_final_state

from conftest import REPO, hct_rov

#: The lift: 0.2 m down in 3 s, the object attached at 3 s (ramp to 4 s), home by 6 s.
SHORT = ('payload_kg: 250\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], duration: 3}\n'
         '  - {event: attach_payload}\n  - {goto: home, until: 6}\n')
FAULT_T = 4.5  # mid-lift, the 250 kg hanging


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    params = read_parameters_file(REPO / 'config' / 'lirmm_pool.yaml')
    params = dict(params, **{'sim.settle_time': 2.0})
    mission = tmp_path_factory.mktemp('faults') / 'short.yaml'
    mission.write_text(SHORT)
    return model_from_parameters(params), params, mission


def fly(setup, *faults, payload=250.0, estimator='ground_truth'):
    model, params, mission = setup
    result = run_scenario(model, params, 'hct', payload, mission, estimator,
                          faults=[Fault.parse(f, model) for f in faults])
    commands = np.hstack([result.rows[:, [result.columns.index(c) for c in result.columns
                                          if c.startswith(('tension_cmd_', 'thrust_cmd_'))]]])
    assert np.all(np.isfinite(commands)), 'a NaN command'
    assert result.summary['limit_violations'] == 0
    return result.summary


@pytest.mark.parametrize('index', range(1, 9))
def test_one_thruster_stops_mid_lift_and_the_mission_goes_on(setup, index):
    s = fly(setup, f'thruster:{index}@{FAULT_T}')
    assert s['success'], s['failure_reason']
    assert s['faults'] == [{'kind': 'thruster', 'index': index, 'target': f't{index}',
                            't': FAULT_T}]
    assert s['failed_actuators'] in ([], [f't{index}'])
    if index >= 5:  # the vertical ones carry the lift: a dead one is seen and left out
        assert s['failed_actuators'] == [f't{index}']
        detected = s['response'][0]
        assert FAULT_T < detected['t'] <= FAULT_T + 0.5
        assert 'ESC reports' in detected['reason']
        assert s['final_state'] == 'degraded'


@pytest.mark.parametrize('index', range(1, 5))
def test_one_cable_breaks_under_250_kg_and_the_object_is_let_go_of_at_once(setup, index):
    """Three cables cannot hold 250 kg: the supervisor lets go of it in the tick the monitor
    declares the cable broken, and the vehicle flies home empty, every command within
    limits."""
    s = fly(setup, f'cable:{index}@{FAULT_T}')
    assert not s['success'] and s['final_state'] == 'released'
    detected = s['response'][0]
    released = next(r for r in s['response'] if r['kind'] == 'release')
    assert detected['action'].startswith(f'cable{index} left out')
    assert FAULT_T < detected['t'] <= FAULT_T + 0.2
    assert 'load cell reads' in detected['reason']
    assert released['t'] == detected['t']
    assert f'without cable{index}' in released['reason']
    assert s['failure_reason'].startswith(f"released at t = {released['t']:.2f} s")
    assert s['home_reached_s'] is not None


@pytest.mark.parametrize('kind', ['cable', 'slack'])
@pytest.mark.parametrize('estimator', ['ground_truth', 'kinetostatic'])
def test_a_cable_lost_with_15_kg_leaves_three_cables_to_finish_the_mission(setup, kind,
                                                                           estimator):
    """Broken or slack (its winch slipping): the load cell shows it within 0.1 s. On the
    estimate too: the cable is then commanded slack, and the estimator leaves it out."""
    s = fly(setup, f'{kind}:2@{FAULT_T}', payload=15.0, estimator=estimator)
    assert s['success'], s['failure_reason']
    assert s['final_state'] == 'degraded' and s['failed_actuators'] == ['cable2']
    assert FAULT_T < s['response'][0]['t'] <= FAULT_T + 0.2
    if estimator == 'kinetostatic':
        assert s['estimation_rms_position_error_m'] < 0.01


def test_a_slipping_winch_under_250_kg_is_handled_as_a_broken_cable(setup):
    s = fly(setup, f'slack:3@{FAULT_T}')
    assert s['faults'] == [{'kind': 'slack', 'index': 3, 'target': 'cable3', 't': FAULT_T}]
    assert s['final_state'] == 'released' and s['failed_actuators'] == ['cable3']
    assert 'cable broken or slipped' in s['response'][0]['reason']


@pytest.mark.parametrize('fault', ['encoder:2@4.5', 'load_cell:3@4.5', 'imu:1@4.5'])
def test_a_lost_sensor_channel_degrades_the_estimate_and_the_mission_goes_on(setup, fault):
    s = fly(setup, fault, estimator='kinetostatic')
    assert s['success'], s['failure_reason']
    assert s['estimation_rms_position_error_m'] < 0.005


def test_an_imu_lost_while_the_cables_are_nearly_slack_is_flown_through(setup):
    """At 1.5 s, before the grasp, the cables at their 5 N minimum: the kinetostatic pose
    alone is then poorly determined; the state filter's dynamics carry it (before the filter
    was the default the mission was abandoned)."""
    s = fly(setup, 'imu:1@1.5', estimator='kinetostatic')
    assert s['success'], s['failure_reason']
    assert s['max_position_error_m'] < 0.05 and s['failed_actuators'] == []


@pytest.mark.parametrize('estimator', ['ground_truth', 'kinetostatic'])
def test_a_dropped_payload_is_a_surprise_not_four_broken_cables(setup, estimator):
    """The object falls off mid-lift: every cable goes slack at once as the freed vehicle
    rises. No cable is declared broken; the payload is taken as gone and the vehicle comes
    back to its reference in the water."""
    s = fly(setup, 'drop:1@4.5', estimator=estimator)
    kinds = [r['kind'] for r in s['response']]
    assert kinds[:2] == ['load_lost', 'dropped'] and set(kinds) == {'load_lost', 'dropped'}, \
        s['response']
    assert FAULT_T < s['response'][0]['t'] <= FAULT_T + 0.05
    assert 'not 4 broken cables' in s['response'][0]['reason']
    assert s['failed_actuators'] == [] and s['final_state'] == 'dropped'
    assert not s['success'] and s['failure_reason'].startswith('dropped at t = ')
    assert s['max_position_error_m'] < 0.15 and s['home_reached_s'] is not None
    # What is left is the observer's drift in the 1.5 s since (the cables back at their
    # proof tension): under 4 % of the object.
    assert s['payload_estimate_kg'] < 10.0


@pytest.mark.parametrize('text, message', [
    ('cable:9@1', 'cable index must be in 1..4'),
    ('laser:1@2', "unknown kind 'laser'"),
    ('cable:2', 'expected KIND:INDEX@TIME_S'),
    ('thruster:1@-3', 'time must be finite and >= 0'),
    ('thruster:1@soon', "time 'soon' is not a number"),
])
def test_bad_fault_specs_name_the_flag(setup, text, message):
    with pytest.raises(ModelError, match=message) as err:
        Fault.parse(text, setup[0])
    assert str(err.value).startswith('--fault')


def test_scenario_cli_replays_a_fault(tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text(SHORT)
    proc = hct_rov('scenario', '--mode', 'hct', '--payload', '250', '--mission', str(mission),
                   '--offline', '--out', str(tmp_path / 'run'), '--fault', 'cable:2@4.5',
                   '--allow-failure')
    assert proc.returncode == 0, proc.stderr
    assert '"final_state": "released"' in proc.stdout
    bad = hct_rov('scenario', '--mode', 'hct', '--payload', '1', '--offline',
                  '--out', str(tmp_path / 'x'), '--fault', 'cable:7@4.5')
    assert bad.returncode == 2
    assert "--fault: cable index must be in 1..4 (1-based) (got 'cable:7@4.5')" in bad.stderr


def test_the_readme_fault_table_matches_what_the_suite_does(setup):
    """Each row of the fault table (docs/faults.md) is replayed; its final_state column must hold."""
    import re
    import shlex

    text = (REPO / 'docs' / 'faults.md').read_text()
    table = text[text.index('| fault | replay |'):].split('\n\n')[0].splitlines()[2:]
    assert len(table) >= 20
    for row in table:
        cells = [c.strip() for c in row.strip('|').split('|')]
        if '--fault' not in cells[1]:
            for ref in re.findall(r'`([\w/]+\.py)::(\w+)`', cells[1]):
                source = (REPO / 'test' / ref[0]).read_text()
                assert f'def {ref[1]}(' in source, (row, ref)
            assert re.search(r'`[\w/]+\.py::\w+`', cells[1]), row
            continue
        args = shlex.split(re.sub(r'`', '', cells[1]))
        fault = args[args.index('--fault') + 1]
        payload = float(args[args.index('--payload') + 1]) if '--payload' in args else 250.0
        estimator = args[args.index('--estimator') + 1] if '--estimator' in args else 'ground_truth'
        s = fly(setup, fault, payload=payload, estimator=estimator)
        assert s['final_state'] == cells[4], (row, s['final_state'], s['response'])
        # The capacity model, from the plan and the fault alone, says how it ends.
        model, params, mission = setup
        predicted = predict_final_state(params, mission, 'hct', payload,
                                        [Fault.parse(fault, model)])
        assert outcome_matches(predicted.final_state, s['final_state']), \
            (row, predicted, s['failure_reason'])


GRAPH_FAULTS = [
    ('thruster:5@4.5', '250', 'ground_truth', 'degraded'),
    ('cable:2@4.5', '250', 'ground_truth', 'released'),
    ('slack:2@4.5', '15', 'kinetostatic', 'degraded'),
    ('drop:1@4.5', '250', 'kinetostatic', 'dropped'),
]


@pytest.fixture(scope='module')
def fault_runs(request, tmp_path_factory):
    """The selected cases' runs, offline and through the graph, two at a time (each graph in
    a ROS domain of its own): {(fault, where): summary}."""
    import json

    from conftest import hct_rov_concurrently

    selected = [tuple(item.callspec.params[k] for k in ('fault', 'payload', 'estimator'))
                for item in request.session.items
                if getattr(item, 'originalname', '') == 'test_faults_through_the_ros_graph_match_'
                                                        'the_offline_loop']
    base = tmp_path_factory.mktemp('fault_runs')
    mission = base / 'short.yaml'
    mission.write_text(SHORT)
    # The graphs first: the offline runs fill in beside the last one.
    keys = [(case, where) for where in ('through-ros', 'offline') for case in selected]
    procs = hct_rov_concurrently(
        [('scenario', '--mode', 'hct', '--payload', payload, '--mission', str(mission),
          f'--{where}', '--out', str(base / f'{fault}-{where}'), '--fault', fault,
          '--estimator', estimator, '--allow-failure')
         for (fault, payload, estimator), where in keys])
    runs = {}
    for ((fault, _, _), where), proc in zip(keys, procs):
        runs[fault, where] = proc.stderr[-3000:] if proc.returncode else \
            json.loads((base / f'{fault}-{where}' / 'summary.json').read_text())
    return runs


@pytest.mark.parametrize('fault, payload, estimator, final_state', GRAPH_FAULTS)
def test_faults_through_the_ros_graph_match_the_offline_loop(fault_runs, fault, payload,
                                                             estimator, final_state):
    """The mock hardware injects the fault; allocator_node's monitor finds it from the load
    cells and the ESC telemetry and responds as the offline loop does, at the same times, for
    the same reason. The slack case flies on estimator_node's estimate, which must leave the
    released cable out as the offline estimator does; the drop (the mock lets the object go
    whatever the plan says) must be a load lost, not four broken cables, in both."""
    runs = {}
    for where in ('offline', 'through-ros'):
        run = fault_runs[fault, where]
        assert isinstance(run, dict), f'{where}: {run}'  # else the CLI's stderr
        runs[where] = run
    offline, ros = runs['offline'], runs['through-ros']
    assert offline['final_state'] == ros['final_state'] == final_state
    assert offline['failed_actuators'] == ros['failed_actuators']
    assert ros['limit_violations'] == 0
    assert len(ros['response']) == len(offline['response'])
    for a, b in zip(offline['response'], ros['response']):
        assert a['action'] == b['action']
        assert abs(a['t'] - b['t']) <= 0.05
        # The same words, the measured figures aside: "load cell reads ...", "ESC reports ...".
        assert a['reason'].split()[:2] == b['reason'].split()[:2], (a['reason'], b['reason'])
    assert ros['faults'] == offline['faults']
    assert ros['success'] == offline['success']
    if estimator == 'kinetostatic':
        assert ros['estimation_rms_position_error_m'] < 0.01

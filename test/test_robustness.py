"""A world unlike the model: sim.truth, the weigh hold, the disturbance observer, the state
filter and the robustness matrix (plain pytest, no rclpy)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import default_config_path, read_parameters_file
from hct_rov_sim.closed_loop import run_scenario
from hct_rov_sim.hardware import SimulatedHardware
from hct_rov_sim.robustness import CASES, PAPERS_CONTROLLER, Case, run_matrix
from hct_rov_sim.truth import Truth, parse_assignment

REPO = Path(__file__).resolve().parents[1]
CONFIG = default_config_path()
# Half the paper's depth at its speeds: a grasp, a lift with the object, the same physics.
MISSION = ('payload_kg: 250\nsteps:\n  - {goto: [1.6, 2.211, 0.5, 0, 0, -0.322645], '
           'duration: 12}\n  - {event: attach_payload}\n  - {goto: home, until: 26}\n')


@pytest.fixture(scope='module')
def mission(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('mission') / 'half.yaml'
    path.write_text(MISSION)
    return path


@pytest.fixture(scope='module')
def matrix(tmp_path_factory, mission) -> dict[str, dict]:
    out = tmp_path_factory.mktemp('robustness')
    rows = run_matrix(CONFIG, mission, out, jobs=2)
    assert json.loads((out / 'robustness.json').read_text())['cases'] == rows
    assert (out / 'robustness.png').stat().st_size > 0
    assert (out / 'robustness.md').read_text().count('\n') == len(CASES) + 2
    return {r['case']: r for r in rows}


def test_the_capacity_model_predicts_both_outcomes_of_the_matrix(matrix, mission):
    """The expected outcomes are the capacity model's, not a label: it tells the heavy world
    (300 kg against 296 kg at home, less the disturbance box on the way) from every other,
    which hold their payload with room."""
    from hct_rov_sim.robustness import expected_outcome

    predicted = {c.name: expected_outcome(c, CONFIG, mission) for c in CASES}
    assert {name: row['expected'] for name, row in matrix.items()} == predicted
    assert {n: o for n, o in predicted.items() if o != 'nominal'} == \
        {'beyond_capacity_300kg': 'released'}


@pytest.mark.parametrize('case', CASES, ids=lambda c: c.name)
def test_every_case_ends_as_the_capacity_model_predicts(matrix, case: Case):
    row = matrix[case.name]
    assert row['passed'], row
    if row['expected'] != 'nominal':
        assert row['final_state'] == row['expected'], row
        assert 'beyond the capacity' in row['reason'], row
        return
    assert row['success'], row
    assert row['false_alarms'] == [] and row['final_state'] == 'nominal'
    assert row['thrust_step_rms_N'] <= 1.0, row
    sensed = not ({'load_cell_bias', 'load_cell_scale', 'cable_axial_stiffness',
                   'anchor_offsets', 'attachment_offsets', 'encoder_offset'} & set(case.truth))
    if case.payload_kg == 'unknown' or not sensed:
        # (A geometry the model does not know biases the estimate: the vehicle flies where
        # the wrong geometry says, within the tolerance.)
        assert row['max_error_mm'] <= 50.0, row
    elif sensed:
        assert row['rms_error_mm'] <= 5.0 and row['max_error_mm'] <= 30.0, row


def test_an_unknown_payload_is_weighed_within_2_percent_within_2_s(matrix):
    row = matrix['payload_unknown']
    assert row['payload_identified_s'] is not None and row['payload_identified_s'] <= 2.0, row
    assert abs(row['payload_estimate_error_kg']) <= 0.02 * 250.0


def test_a_payload_beyond_capacity_is_let_go_of_where_the_capacity_model_says(matrix):
    """The weigh finds 300 kg; where the capacity (less the disturbance box) falls below it on
    the way home, the supervisor lets go of it, and the vehicle flies home empty."""
    row = matrix['beyond_capacity_300kg']
    assert row['passed'] and row['final_state'] == 'released' and row['false_alarms'] == []
    assert 'beyond the capacity here with every actuator' in row['reason'], row
    assert 'ends' not in row['reason'], row  # home reached
    assert row['peak_tension_N'] <= 1000.0 + 1.0


def test_the_shipped_controller_weighs_what_the_papers_pd_flies_blind(mission):
    """The shipped configuration is the world-aware controller: a 20 % lighter payload is
    weighed and flown; the paper's PD alone flies the plan's 250 kg and fails."""
    params = read_parameters_file(CONFIG)
    world = {**params, 'sim.truth.payload_kg': 200.0}
    shipped = run_scenario(_model(), world, 'hct', 250.0, mission, 'ground_truth').summary
    assert shipped['success'] and abs(shipped['payload_estimate_kg'] - 200.0) < 1.0, shipped
    papers = run_scenario(_model(), world, 'hct', 250.0, mission, 'ground_truth',
                          node_params={'allocator_node': PAPERS_CONTROLLER}).summary
    assert papers['payload_estimate_kg'] == 250.0 and not papers['success']


def test_a_heavier_payload_is_a_surprise_not_a_broken_cable(mission):
    """The issue's false alarm: 100 kg planned, 120 kg true, cables far below their limit.
    The monitor must not call the cables broken; the weigh finds 120 kg."""
    params = read_parameters_file(CONFIG)
    s = run_scenario(_model(), {**params, 'sim.truth.payload_kg': 120.0}, 'hct', 100.0,
                     mission, 'kinetostatic').summary
    assert [r for r in s['response'] if r['kind'] == 'failure'] == [], s['response']
    assert s['success'] and abs(s['payload_estimate_kg'] - 120.0) < 2.4, s


def test_a_released_payload_is_weighed_off(tmp_path):
    """Attach 250 kg, lift it 0.3 m, detach it, go home: the weigh at the detach takes the
    feedforward back to nothing, on the estimate, with no false alarm."""
    params = read_parameters_file(CONFIG)
    mission = tmp_path / 'release.yaml'
    mission.write_text('payload_kg: 250\nsteps:\n'
                       '  - {goto: [1.6, 2.211, 0.5, 0, 0, -0.322645], duration: 12}\n'
                       '  - {event: attach_payload}\n'
                       '  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], duration: 8}\n'
                       '  - {event: detach_payload}\n  - {goto: home, until: 32}\n')
    result = run_scenario(_model(), params, 'hct', 250.0, mission, 'kinetostatic')
    s = result.summary
    assert s['success'] and s['max_position_error_m'] < 0.03, s
    assert [r for r in s['response'] if r['kind'] == 'failure'] == []
    t, weighed = result.column('t'), result.column('payload_estimate_kg')
    assert np.all(np.abs(weighed[t >= 22.0]) < 0.02 * 250.0)  # 1 s after the release
    assert weighed[(t > 14.0) & (t < 20.0)].min() > 0.98 * 250.0


def test_a_vehicle_on_the_floor_is_not_a_failed_actuator(tmp_path):
    """Sent below a floor it cannot pass (the plant's floor raised to z = 0.8), the vehicle
    rests on it: no cable or thruster is declared failed, no limit is violated, and the
    mission ends in the specified safe state, with the missing wrench named."""
    params = read_parameters_file(CONFIG)
    mission = tmp_path / 'floor.yaml'
    mission.write_text('payload_kg: 15\nsteps:\n  - {goto: [1.6, 2.211, 0.7, 0, 0, -0.322645], '
                       'duration: 6}\n  - {dwell: 2}\n  - {goto: home, until: 14}\n')
    s = run_scenario(_model(), {**params, 'sim.floor_z': 0.8}, 'hct', 15.0, mission,
                     'kinetostatic').summary
    assert [r for r in s['response'] if r['kind'] == 'failure'] == [], s['response']
    assert s['limit_violations'] == 0 and s['final_state'] == 'abandoned', s
    assert 'beyond capacity' in s['failure_reason'] and 'missing [' in s['failure_reason']


def test_the_truth_changes_the_world_and_never_the_controller(mission):
    from hct_rov_sim.robustness import WORLD_AWARE

    params = read_parameters_file(CONFIG)
    lighter = run_scenario(_model(), {**params, 'sim.truth.payload_kg': 200.0}, 'hct', 250.0,
                           mission, 'ground_truth', node_params={'allocator_node': WORLD_AWARE})
    s = lighter.summary
    assert s['world_payload_kg'] == 200.0 and s['truth'] == {'payload_kg': 200.0}
    held = lighter.column('payload_kg')
    assert held.max() == pytest.approx(200.0)  # the plant held 200 kg ...
    assert s['payload_kg'] == 250.0            # ... where the plan said 250
    assert abs(s['payload_estimate_kg'] - 200.0) < 1.0, s['payload_estimate_kg']


def test_truth_keys_are_checked_by_name():
    model = _model()
    with pytest.raises(ModelError, match='sim.truth.payload_g'):
        Truth.from_parameters({'sim.truth.payload_g': 3.0}, model)
    with pytest.raises(ModelError, match='sim.truth.anchor_offsets.*12'):
        Truth.from_parameters({'sim.truth.anchor_offsets': [0.01, 0.0]}, model)
    with pytest.raises(ModelError, match='sim.truth.thruster_efficiency.*\\[0, 2\\]'):
        Truth.from_parameters({'sim.truth.thruster_efficiency': -0.5}, model)
    assert parse_assignment('disturbance=[4,-3,-15,0,0,1.5]') == \
        ('sim.truth.disturbance', [4, -3, -15, 0, 0, 1.5])
    with pytest.raises(ModelError, match='--truth'):
        parse_assignment('payload_kg')


def test_attachment_truth_moves_the_worlds_attachments_in_base_link():
    """`attachment_offsets` (per cable, base_link) move the plant's attachments, not the
    model's; the cables the world pays out follow."""
    from hct_rov_control.kinematics import cable_geometry

    params = read_parameters_file(CONFIG)
    model = _model()
    offsets = np.random.default_rng(4).uniform(-0.005, 0.005, 3 * model.m)
    world = SimulatedHardware(model, {**params, 'sim.truth.attachment_offsets':
                                      offsets.tolist()}, model.home)
    np.testing.assert_allclose(world.world.cables.attachments,
                               model.cables.attachments + offsets.reshape(-1, 3))
    np.testing.assert_array_equal(world.world.cables.anchors, model.cables.anchors)
    longer = cable_geometry(world.world, model.home).lengths - \
        cable_geometry(model, model.home).lengths
    assert np.all(np.abs(longer) > 1e-5) and np.all(np.abs(longer) < 0.009)
    with pytest.raises(ModelError, match='sim.truth.attachment_offsets.*12'):
        Truth.from_parameters({'sim.truth.attachment_offsets': [0.01]}, model)


def test_sensor_truth_biases_the_readings_and_anchor_truth_moves_the_world():
    params = read_parameters_file(CONFIG)
    model = _model()
    pose = model.home
    plain = SimulatedHardware(model, params, pose)
    offsets = [0.0, 0.0, 0.05] * model.m
    world = SimulatedHardware(model, {**params, 'sim.truth.anchor_offsets': offsets,
                                      'sim.truth.load_cell_bias': 5.0,
                                      'sim.truth.encoder_offset': 0.01,
                                      'sim.noise.load_cell_noise': 0.0,
                                      'sim.noise.encoder_noise': 0.0,
                                      'sim.noise.encoder_resolution': 0.0}, pose)
    plain_z = SimulatedHardware(model, {**params, 'sim.noise.load_cell_noise': 0.0,
                                        'sim.noise.encoder_noise': 0.0,
                                        'sim.noise.encoder_resolution': 0.0}, pose)
    # The plant's water damps it (sim.damping_*); the controller's model keeps the paper's 0.
    assert np.any(plain.world.vehicle.damping_linear > 0) and \
        not np.any(model.vehicle.damping_linear)
    np.testing.assert_array_equal(plain.world.cables.anchors, model.cables.anchors)
    np.testing.assert_allclose(world.world.cables.anchors[:, 2], model.cables.anchors[:, 2] + 0.05)
    a, b = world.measure(), plain_z.measure()
    np.testing.assert_allclose(a.load_cells - world.winches.tension, 5.0)
    # The reels hold the cables that reach the higher anchors (longer by the geometry), and
    # the encoders read 1 cm more on top.
    from hct_rov_control.kinematics import cable_geometry
    longer = cable_geometry(world.world, pose).lengths - cable_geometry(model, pose).lengths
    assert np.all(longer > 0.03)
    np.testing.assert_allclose(a.encoders - b.encoders, longer + 0.01, atol=1e-4)


def test_a_vehicle_far_off_its_reference_comes_back_at_the_planners_speed():
    """An allocator restarted 0.5 m from the reference: the approach speed is capped, the
    cables stay taut, and the vehicle arrives."""
    from hct_rov_control.controller import Controller, ControllerSettings, Reference
    from hct_rov_control.kinematics import pose_to_se3
    from hct_rov_sim.hardware import SimulatedHardware

    params = read_parameters_file(CONFIG)
    model = _model()
    controller = Controller(model, ControllerSettings.from_parameters(model, params))
    start = model.home.copy()
    start[2] -= 0.5
    hw = SimulatedHardware(model, params, start)
    ref = Reference(pose_to_se3(model.home), np.zeros(6), np.zeros(6), 0.0)
    speeds, slack = [], 0
    for tick in range(1200):
        t = tick * 0.01
        z = hw.measure()
        controller.receive_state(hw.plant.oMb, hw.plant.twist_world, t)
        controller.receive_reference(ref, t)
        controller.receive_load_cells(z.load_cells, t)
        controller.receive_esc(z.true_thrusts, t)
        out = controller.step(t)
        hw.command_thrusters(out.commands.thrusts)
        hw.command_winches(out.commands.modes, out.commands.lengths, out.commands.tensions)
        for _ in range(10):
            hw.step(1e-3)
        speeds.append(float(np.linalg.norm(hw.plant.twist_world[:3])))
        slack += int(tick > 100 and np.any(hw.winches.tension < 1.0))
    assert max(speeds) <= 0.1 * 1.15, max(speeds)
    assert slack == 0
    assert np.linalg.norm(hw.plant.oMb.translation - model.home[:3]) < 0.01


def test_the_hull_loses_buoyancy_above_the_surface_and_the_walls_push_back():
    from hct_rov_sim.plant import Environment, Plant

    params = read_parameters_file(CONFIG)
    model = _model()
    env = Environment.from_parameters(params)
    up = model.home.copy()
    up[2] += 0.3
    assert Plant(model, env, model.home).submerged_fraction() == 1.0
    assert Plant(model, env, up).submerged_fraction() == pytest.approx(0.5, abs=0.02)
    out = model.home.copy()
    out[0] = env.walls[1] + 0.01
    assert Plant(model, env, out).floor_wrench()[0] < -1000.0


def _model():
    from hct_rov_control.model import load_model
    return load_model()


def test_through_the_graph_the_cases_get_the_offline_verdicts(processes, tmp_path):
    """An unknown payload and a buoyant vehicle through the node graph (lockstep), with the
    world-aware controller: the mock's world differs from the model, the allocator weighs the
    object and publishes payload_estimate, and the verdicts are the offline ones."""
    from conftest import hct_rov

    mission = tmp_path / 'grasp.yaml'
    mission.write_text('payload_kg: 250\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], '
                       'duration: 4}\n  - {event: attach_payload}\n  - {dwell: 1.5}\n'
                       '  - {goto: home, until: 9.5}\n')
    out = tmp_path / 'rob'
    proc = hct_rov('robustness', '--through-ros', '--case', 'payload_unknown', '--case',
                   'trim_+2kg', '--mission', str(mission), '--out', str(out), '--jobs', '2',
                   env=processes.env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'payload_unknown: offline passed, through ROS passed' in proc.stdout
    assert 'trim_+2kg: offline passed, through ROS passed' in proc.stdout
    ros = {r['case']: r for r in json.loads((out / 'ros' / 'robustness.json').read_text())['cases']}
    unknown = ros['payload_unknown']
    assert unknown['payload_identified_s'] is not None and unknown['payload_identified_s'] <= 2.0
    assert abs(unknown['payload_estimate_error_kg']) <= 0.02 * 250.0
    assert unknown['max_error_mm'] <= 50.0 and unknown['false_alarms'] == []
    summary = json.loads((out / 'ros' / 'payload_unknown' / 'summary.json').read_text())
    assert summary['truth'] == {'payload_kg': 250.0} and summary['payload_kg'] == 'unknown'

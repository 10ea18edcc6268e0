"""The capacity model against an independent LP, the design notes' figures, and its commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hct_rov_control.capacity import (Capacity, FaultCase, check_actuators, fault_cases,
                                      lp_payload, static_wrenches)
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import rotation, wrench_matrices
from hct_rov_control.model import model_from_parameters
from hct_rov_control.preflight import check_plan
from hct_rov_control.trajectory import Limits, Plan, Segment, load_mission

from conftest import REPO, hct_rov

MISSION = REPO / 'config' / 'missions' / 'paper.yaml'
GOAL = [1.6, 2.211, 0.0, 0.0, 0.0, -0.322645]


def _offset_model(lirmm, rng):
    """The LIRMM vehicle with its COM and COB off the origin and out of trim."""
    params = dict(lirmm.parameters)
    params['vehicle.com'] = rng.uniform(-0.03, 0.03, 3).tolist()
    params['vehicle.cob'] = rng.uniform(-0.03, 0.03, 3).tolist()
    params['vehicle.displaced_mass'] = float(lirmm.vehicle.mass + rng.uniform(-3.0, 3.0))
    return model_from_parameters(params)


def _random_case(model, rng) -> FaultCase:
    names = model.cables.names + model.thrusters.names
    kind = rng.integers(0, 3)
    if kind == 0:
        return FaultCase()
    return FaultCase(tuple(rng.choice(names, size=int(kind), replace=False).tolist()))


def _relative(a: float, b: float) -> float:
    return abs(a - b) / max(1.0, abs(b))


def test_hyperplane_shifting_agrees_with_the_lp_on_200_random_poses_and_faults(lirmm):
    """Random poses in the workspace (tilted, any yaw), nominal, single and pair losses, half of
    them on vehicles whose COM and COB are off the origin and out of trim."""
    rng = np.random.default_rng(2024)
    limits = Limits.from_parameters(lirmm.parameters)
    worst, compared = 0.0, 0
    for k in range(200):
        model = lirmm if k % 2 == 0 else _offset_model(lirmm, rng)
        case = _random_case(model, rng)
        pose = np.r_[rng.uniform(limits.workspace_min, limits.workspace_max),
                     rng.uniform(-0.25, 0.25, 2), rng.uniform(-np.pi, np.pi)]
        ours = Capacity(model, [case]).at_pose(pose)[0]
        hi, lo, _ = lp_payload(model, pose, case.lost, None)
        assert ours.method == 'hyperplane shifting'
        if ours.max_payload_kg is None:
            assert not hi >= lo, (pose, case)  # the LP finds no payload either
            continue
        worst = max(worst, _relative(ours.max_payload_kg, hi), _relative(ours.min_payload_kg, lo))
        compared += 1
    assert compared >= 190
    assert worst < 1e-6


def test_every_corner_of_the_disturbance_box_is_held_as_the_lp_holds_them(lirmm):
    rng = np.random.default_rng(5)
    for _ in range(12):
        pose = np.r_[rng.uniform([1.0, 1.5, 0.0], [2.2, 2.9, 1.2]), rng.uniform(-0.1, 0.1, 2),
                     rng.uniform(-np.pi, np.pi)]
        margin = rng.uniform(0.0, [40.0, 40.0, 40.0, 5.0, 5.0, 5.0])
        margin[rng.integers(0, 6)] = 0.0  # a box flat along one axis
        case = _random_case(lirmm, rng)
        ours = Capacity(lirmm, [case], margin).at_pose(pose)[0]
        hi, lo, _ = lp_payload(lirmm, pose, case.lost, margin)
        plain = Capacity(lirmm, [case]).at_pose(pose)[0]
        assert _relative(ours.max_payload_kg, hi) < 1e-6 and _relative(ours.min_payload_kg, lo) < 1e-6
        assert ours.max_payload_kg < plain.max_payload_kg  # the box costs payload


@pytest.mark.parametrize('pose, case, kg', [
    (GOAL, (), 350.7), (GOAL, ('t5',), 338.5),
    ([1.6, 2.211, 1.0, 0.0, 0.0, -0.322645], (), 296.4),
    ([0.5, 0.5, 0.2, 0.0, 0.0, 0.0], (), 35.1),
])
def test_the_design_notes_reference_capacities(lirmm, pose, case, kg):
    assert Capacity(lirmm, [FaultCase(case)]).at_pose(pose)[0].max_payload_kg == \
        pytest.approx(kg, abs=0.05)


def test_one_cable_lost_at_the_goal_and_at_home_leaves_the_design_notes_range(lirmm):
    cases = fault_cases(lirmm, 'single')
    at_goal = Capacity(lirmm, cases).at_pose(GOAL)
    at_home = Capacity(lirmm, cases).at_pose(lirmm.home)
    cables = [r.max_payload_kg for r in at_goal if r.case.lost[0:1] in [(c,) for c in lirmm.cables.names]]
    assert len(cables) == 4 and all(193.5 < kg < 196.5 for kg in cables)
    home = [r.max_payload_kg for r in at_home if r.case.lost and r.case.lost[0].startswith('cable')]
    assert all(167.5 < kg < 170.5 for kg in home)


def test_the_limiting_actuators_are_those_the_lp_puts_at_a_bound(lirmm):
    """At the largest payload the LP's vertex has the facet's actuators at the named bounds."""
    names = lirmm.cables.names + lirmm.thrusters.names
    for pose in (GOAL, lirmm.home, [1.2, 1.8, 0.5, 0.0, 0.0, 0.4]):
        ours = Capacity(lirmm).at_pose(pose)[0]
        _, _, x = lp_payload(lirmm, pose, (), None)
        assert ours.limiting
        for limit in ours.limiting:
            assert x[names.index(limit.name)] == pytest.approx(limit.value, abs=1e-6), limit
        if list(pose[:2]) == GOAL[:2]:  # under the frame's centre, all four cables carry it
            assert {lim.name for lim in ours.limiting} >= set(lirmm.cables.names)


def test_the_capacity_margin_is_the_radius_of_the_ball_the_set_holds(lirmm):
    """CASPR's capacity margin: every wrench within the margin of w is available (the LP finds
    tensions and thrusts for it), and a wrench just beyond it along the limiting facet is not."""
    from scipy.optimize import linprog

    rng = np.random.default_rng(3)
    pose = np.array([1.5, 2.0, 0.4, 0.05, -0.05, 0.2])
    result = Capacity(lirmm).at_pose(pose, payload_kg=30.0)[0]
    w0, d = static_wrenches(lirmm, rotation(pose[3:]))
    w = w0 + 30.0 * d
    _, W_c, W_t = wrench_matrices(lirmm, pose)
    W = np.hstack([W_c, W_t])
    bounds = list(zip(np.r_[lirmm.cables.tension_min, lirmm.thrusters.force_min],
                      np.r_[lirmm.cables.tension_max, lirmm.thrusters.force_max]))

    def available(wrench) -> bool:
        return linprog(np.zeros(12), A_eq=W, b_eq=wrench, bounds=bounds, method='highs').status == 0

    assert result.margin > 1.0
    for _ in range(30):
        u = rng.normal(size=6)
        assert available(w + 0.999 * result.margin * u / np.linalg.norm(u))
    # Beyond the margin in some direction: the support in random directions bounds it above.
    gaps = []
    for _ in range(3000):
        u = rng.normal(size=6)
        u /= np.linalg.norm(u)
        support = np.sum(np.maximum((u @ W) * np.array([b[1] for b in bounds]),
                                    (u @ W) * np.array([b[0] for b in bounds])))
        gaps.append(support - u @ w)
    assert result.margin <= min(gaps) + 1e-9


def test_fault_cases_and_names_are_checked_by_name(lirmm):
    cases = fault_cases(lirmm, 'single')
    assert [c.name for c in cases][:3] == ['nominal', 'cable1', 'cable2'] and len(cases) == 13
    assert len(fault_cases(lirmm, 'pairs')) == 1 + 12 + 66
    declared = fault_cases(lirmm, 'single', disabled=['cable2'])
    assert declared[0].name == 'cable2' and len(declared) == 12
    with pytest.raises(ModelError, match='did you mean cable2'):
        check_actuators(lirmm, ['cabel2'], '--fault')


def test_the_grid_is_the_pose_by_pose_answer(lirmm):
    cases = fault_cases(lirmm, 'single')
    cap = Capacity(lirmm, cases)
    axes = [np.array([0.6, 1.6, 2.4]), np.array([0.8, 2.211, 3.5]), np.array([0.0, 0.9])]
    grid, lp_cells = cap.grid(axes, [0.0, 0.0, -0.3], threads=2)
    assert grid.shape == (13, 3, 3, 2) and lp_cells == 0
    for ix, iy, iz in [(0, 0, 0), (1, 1, 1), (2, 2, 0), (1, 0, 1)]:
        pose = [axes[0][ix], axes[1][iy], axes[2][iz], 0.0, 0.0, -0.3]
        for k, r in enumerate(cap.at_pose(pose)):
            assert grid[k, ix, iy, iz] == pytest.approx(r.max_payload_kg, rel=1e-12)


# -- the pre-flight check -------------------------------------------------------------------


@pytest.fixture(scope='module')
def paper(lirmm):
    return load_mission(MISSION, lirmm, Limits.from_parameters(lirmm.parameters))


def test_the_paper_mission_is_accepted_at_250_kg_and_refused_at_320(lirmm, paper):
    ok = check_plan(lirmm, paper, payload_kg=250.0)
    assert ok.feasible and ok.reason() == '' and 40.0 < ok.min_spare_kg < 50.0
    assert ok.min_spare_t == pytest.approx(80.0)  # home, the highest pose, holds the least
    heavy = check_plan(lirmm, paper, payload_kg=320.0)
    assert not heavy.feasible
    reason = heavy.reason()
    assert reason.startswith('beyond capacity at t = ') and 'case nominal' in reason
    assert 'pose [1.600, 2.211' in reason and 'missing wrench [' in reason


@pytest.mark.parametrize('cable', ['cable1', 'cable2', 'cable3', 'cable4'])
def test_the_paper_mission_at_250_kg_is_refused_with_any_one_cable_declared_failed(lirmm, paper,
                                                                                  cable):
    report = check_plan(lirmm, paper, disabled=[cable], payload_kg=250.0)
    assert not report.feasible
    s = report.shortfall
    # Refused at the grasp: the payload ramps on over a second from t = 40 s.
    assert 40.0 < s.t <= 41.0 and s.case.name == cable and s.max_payload_kg < 200.0
    assert np.max(np.abs(s.missing_wrench)) > 0.1


def test_fault_tolerance_names_every_single_loss_that_leaves_the_payload_beyond_capacity(lirmm,
                                                                                        paper):
    report = check_plan(lirmm, paper, fault_tolerance=True, payload_kg=250.0)
    assert report.feasible and report.fault_tolerant is False
    assert sorted(s.case.name for s in report.fault_shortfalls) == list(lirmm.cables.names)
    assert report.reason(require_fault_tolerance=True).startswith('not fault-tolerant: 4 single')
    light = check_plan(lirmm, paper, fault_tolerance=True, payload_kg=15.0)
    assert light.fault_tolerant is True


def test_a_goal_carried_rov_only_is_refused_from_its_start(lirmm):
    goal = lirmm.home.copy()
    goal[2] = 0.0
    plan = Plan([Segment(lirmm.home, goal, 40.0)], [])
    assert check_plan(lirmm, plan, carried_kg=250.0).feasible
    rov = check_plan(lirmm, plan, disabled=lirmm.cables.names, carried_kg=250.0)
    assert not rov.feasible and rov.shortfall.t == 0.0
    assert rov.shortfall.case.name == 'cable1+cable2+cable3+cable4'
    assert rov.shortfall.missing_wrench[2] > 2000.0  # 2452 N asked, 240 N available


def test_the_plan_accelerations_count(lirmm):
    """A fast lift asks more than the static payload: 0.5 kg under the least static capacity
    of a 0.1 m lift to home passes in 20 s, and is refused in 0.6 s (1.6 m/s^2 up at the start,
    where the static capacity is some 5 kg higher)."""
    start = lirmm.home.copy()
    start[2] -= 0.1
    slow = Plan([Segment(start, lirmm.home, 20.0)], [])
    fast = Plan([Segment(start, lirmm.home, 0.6)], [])
    least = check_plan(lirmm, slow).min_spare_kg  # empty: the spare is the capacity itself
    assert check_plan(lirmm, slow, carried_kg=least - 0.5).feasible
    refused = check_plan(lirmm, fast, carried_kg=least - 0.5, rate=50.0)
    assert not refused.feasible and 0.0 <= refused.shortfall.t < 0.3


# -- the commands ---------------------------------------------------------------------------


def test_capacity_pose_json(lirmm):
    zero = ['--margin', *['0'] * 6]
    out = hct_rov('capacity', '--pose', *map(str, GOAL), '--fault', 't5', '--json', *zero)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc['fault'] == 't5' and doc['max_payload_kg'] == pytest.approx(338.5, abs=0.05)
    assert {'max_payload_kg', 'margin', 'limiting', 'fault'} <= doc.keys()
    assert all({'name', 'bound', 'value'} == set(x) for x in doc['limiting'])
    nominal = json.loads(hct_rov('capacity', '--pose', *map(str, GOAL), '--json').stdout)
    assert nominal['fault'] is None
    # The config's disturbance box by default: it costs payload.
    assert nominal['margin_box'] == [10.0, 10.0, 10.0, 2.0, 2.0, 2.0]
    assert nominal['max_payload_kg'] < 350.7


@pytest.mark.parametrize('args, message', [
    (['--pose', '1', '2', '0.5', '0', '0', '0', '--fault', 'cabel2'], 'did you mean cable2'),
    (['--grid', '0.5'], '--out: required with --grid'),
    ([], 'expected --pose X Y Z ROLL PITCH YAW or --grid STEP'),
    (['--grid', '0.0001', '--out', 'x'], '--grid: expected a step in [0.005, 1] m'),
    (['--pose', '1', '2', '0.5', '0', '0', '0', '--margin', '1', '1', '1', '1', '1', '-1'],
     '--margin'),
])
def test_capacity_refuses_bad_input_with_one_line(args, message):
    out = hct_rov('capacity', *args)
    assert out.returncode == 2 and message in out.stderr and 'Traceback' not in out.stderr


def test_capacity_grid_writes_the_map_the_tables_and_the_plot(tmp_path):
    out = hct_rov('capacity', '--grid', '0.25', '--out', str(tmp_path), '--jobs', '2')
    assert out.returncode == 0, out.stderr
    data = np.load(tmp_path / 'capacity.npz')
    assert data['max_payload_kg'].shape == (13, len(data['x']), len(data['y']), len(data['z']))
    assert list(data['cases'][:2]) == ['nominal', 'cable1']
    doc = json.loads((tmp_path / 'capacity.json').read_text())
    assert set(doc['volumes_m3']['nominal']) == {'15', '100', '250', '300'}
    v = doc['volumes_m3']
    assert v['fault_tolerant']['100'] <= min(v[c]['100'] for c in doc['cases'])
    assert v['nominal']['15'] >= v['nominal']['100'] >= v['nominal']['250'] >= v['nominal']['300']
    assert '| fault-tolerant (any single loss) |' in (tmp_path / 'capacity.md').read_text()
    assert (tmp_path / 'capacity.png').stat().st_size > 10_000


def test_check_mission_accepts_250_refuses_320_and_a_lost_cable(tmp_path):
    ok = hct_rov('check-mission', str(MISSION), '--payload', '250', '--json')
    assert ok.returncode == 0 and json.loads(ok.stdout)['feasible'] is True
    heavy = hct_rov('check-mission', str(MISSION), '--payload', '320', '--json')
    doc = json.loads(heavy.stdout)
    assert heavy.returncode == 1 and doc['feasible'] is False
    assert doc['shortfall']['fault'] is None and 'beyond capacity' in doc['reason']
    cable = hct_rov('check-mission', str(MISSION), '--payload', '250', '--fault', 'cable3')
    assert cable.returncode == 1 and 'REFUSED: beyond capacity' in cable.stdout
    assert 'case cable3' in cable.stdout
    missing = hct_rov('check-mission', str(tmp_path / 'nope.yaml'))
    assert missing.returncode == 2 and 'no such file' in missing.stderr

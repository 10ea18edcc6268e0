"""The allocation QP: the paper's outcomes, agreement with an independent solver, bounds."""

from __future__ import annotations

import json

import numpy as np
import pytest
import quadprog

from hct_rov_control.allocation import AllocationSettings, Allocator, Mode, Status
from hct_rov_control.dynamics import Payload, payload_wrench
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import pose_to_se3, rotation, wrench_matrices

from conftest import hct_rov

RNG = np.random.default_rng(3)


def support(model, pose, kg):
    """The wrench that holds a payload of `kg` in water at the gripper."""
    return -payload_wrench(model, rotation(pose[3:]), Payload(mass_in_water=kg))


def goal(model):
    pose = model.home.copy()
    pose[2] = 0.0
    return pose


def random_pose(model):
    pose = model.home.copy()
    pose[:3] += RNG.uniform([-0.5, -0.7, -0.9], [0.5, 0.7, 0.0])
    pose[3:5] = RNG.uniform(-0.15, 0.15, 2)
    pose[5] += RNG.uniform(-0.5, 0.5)
    return pose


def quadprog_solve(H, g, A, b, lb, ub):
    """The identical QP through quadprog (Goldfarb-Idnani): min 1/2 z'Hz + g'z, Az = b, box.

    Variables with lb == ub (disabled actuators) are substituted out: quadprog calls the pair
    of opposite inequalities inconsistent."""
    free = lb < ub
    z = lb.copy()
    H_f, A_f = H[np.ix_(free, free)], A[:, free]
    g_f = g[free] + H[np.ix_(free, ~free)] @ lb[~free]
    b_f = b - A[:, ~free] @ lb[~free]
    n = int(free.sum())
    C = np.vstack([A_f, np.eye(n), -np.eye(n)]).T
    d = np.r_[b_f, lb[free], -ub[free]]
    z[free] = quadprog.solve_qp(H_f, -g_f, C, d, meq=A.shape[0])[0]
    return z


def test_rov_mode_15kg_vertical_thrusters_share_the_weight(lirmm):
    result = Allocator(lirmm, mode='rov').solve(lirmm.home, support(lirmm, lirmm.home, 15))
    assert result.status is Status.OK
    np.testing.assert_allclose(result.tensions, 0.0)
    np.testing.assert_allclose(result.thrusts[4:], 15 * 9.81 / 4, rtol=1e-5)
    np.testing.assert_allclose(result.thrusts[:4], 0.0, atol=1e-4)
    assert set(result.disabled) == set(lirmm.cables.names)


def test_hct_15kg_cuts_peak_thrust_by_more_than_95_percent(lirmm):
    w = support(lirmm, lirmm.home, 15)
    rov = Allocator(lirmm, mode='rov').solve(lirmm.home, w)
    hct = Allocator(lirmm, mode='hct').solve(lirmm.home, w)
    reduction = 1 - np.max(np.abs(hct.thrusts)) / np.max(np.abs(rov.thrusts))
    assert reduction >= 0.95
    assert np.max(np.abs(hct.thrusts)) < 1.0
    assert hct.status is Status.OK


def test_250kg_is_infeasible_for_rov_and_ok_for_hct(lirmm):
    for pose in (lirmm.home, goal(lirmm)):
        w = support(lirmm, pose, 250)
        rov = Allocator(lirmm, mode='rov').solve(pose, w)
        assert rov.status is Status.INFEASIBLE_BEST_EFFORT
        # Closest achievable: every vertical thruster at its 60 N limit, the rest is error.
        np.testing.assert_allclose(rov.thrusts[4:], 60.0, atol=1e-6)
        assert rov.wrench_error[2] == pytest.approx(250 * 9.81 - 240.0, abs=1e-3)
        assert set(rov.saturated) == {'t5', 't6', 't7', 't8'}
        hct = Allocator(lirmm, mode='hct').solve(pose, w)
        assert hct.status is Status.OK
        assert np.all(hct.tensions <= 1000.0)
        assert np.max(np.abs(hct.thrusts)) < 15.0
        assert np.max(np.abs(hct.wrench_error)) < 1e-3
    home = Allocator(lirmm).solve(lirmm.home, support(lirmm, lirmm.home, 250))
    at_goal = Allocator(lirmm).solve(goal(lirmm), support(lirmm, goal(lirmm), 250))
    np.testing.assert_allclose(home.tensions, 900, atol=5)
    np.testing.assert_allclose(at_goal.tensions, 755, atol=5)


def random_wrench(scale):
    return RNG.normal(size=6) * np.r_[scale, scale, scale, scale / 5, scale / 5, scale / 5]


@pytest.mark.parametrize('mode', ['hct', 'rov'])
def test_agrees_with_quadprog_on_the_identical_qp(lirmm, mode):
    allocator = Allocator(lirmm, mode=mode)
    feasible = 0
    for _ in range(150):
        pose = random_pose(lirmm)
        w = support(lirmm, pose, RNG.uniform(0, 150 if mode == 'hct' else 20)) + random_wrench(10)
        _, W_c, W_t = wrench_matrices(lirmm, pose)
        result = allocator.solve(pose, w)
        if result.status is Status.INFEASIBLE_BEST_EFFORT:
            continue
        feasible += 1
        z = quadprog_solve(*allocator.qp_matrices(W_c, W_t, w))
        cols = allocator.active_columns
        x_ref = np.zeros(lirmm.m + lirmm.p)
        x_ref[cols] = z[:len(cols)]
        x = result.forces
        scale = max(1.0, np.max(np.abs(x_ref)))
        assert np.max(np.abs(x - x_ref)) / scale <= 1e-6
    assert feasible >= 50


def test_bounds_hold_to_1e_9_on_random_problems_feasible_or_not(lirmm):
    for mode in ('hct', 'rov'):
        allocator = Allocator(lirmm, mode=mode)
        lo = np.r_[lirmm.cables.tension_min, lirmm.thrusters.force_min]
        hi = np.r_[lirmm.cables.tension_max, lirmm.thrusters.force_max]
        if mode == 'rov':
            lo[:lirmm.m] = hi[:lirmm.m] = 0.0
        for k in range(200):
            pose = random_pose(lirmm)
            w = support(lirmm, pose, RNG.uniform(0, 400)) + random_wrench(300 if k % 3 else 3000)
            result = allocator.solve(pose, w)
            x = result.forces
            assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
            assert np.all(np.isfinite(x))
            np.testing.assert_allclose(result.wrench_achieved + result.wrench_error, w)


def test_an_impossible_wrench_gives_the_nearest_one_without_exception(lirmm):
    w = np.array([0.0, 0.0, 1e5, 0.0, 0.0, 0.0])
    result = Allocator(lirmm).solve(lirmm.home, w)
    assert result.status is Status.INFEASIBLE_BEST_EFFORT
    np.testing.assert_allclose(result.tensions, 1000.0, atol=1e-6)
    # Nothing closer: the best vertical force is every cable and thruster at its limit.
    _, W_c, W_t = wrench_matrices(lirmm, lirmm.home)
    assert result.wrench_achieved[2] <= W_c[2].sum() * 1000 + 4 * 60 + 1e-6


def test_disabling_a_thruster_reallocates_without_it(lirmm):
    allocator = Allocator(lirmm, mode='rov')
    w = support(lirmm, lirmm.home, 5) + np.r_[10.0, 0, 0, 0, 0, 2.0]
    before = allocator.solve(lirmm.home, w)
    allocator.set_enabled('t5', False)
    after = allocator.solve(lirmm.home, w)
    assert after.thrusts[4] == 0.0
    assert 't5' in after.disabled
    assert after.status in (Status.OK, Status.SATURATED)
    assert np.max(np.abs(after.wrench_error)) < 1e-3
    assert not np.allclose(before.thrusts, after.thrusts)
    allocator.set_enabled('t5', True)
    np.testing.assert_allclose(allocator.solve(lirmm.home, w).thrusts, before.thrusts, atol=1e-6)


def test_a_broken_cable_is_carried_by_the_other_three(lirmm):
    allocator = Allocator(lirmm)
    allocator.set_disabled(['cable2'])
    result = allocator.solve(goal(lirmm), support(lirmm, goal(lirmm), 15))
    assert result.tensions[1] == 0.0
    assert result.status is not Status.INFEASIBLE_BEST_EFFORT


def test_an_actuator_on_trial_stays_in_its_narrowed_band_and_is_not_called_saturated(lirmm):
    """The monitor's trial: a cable and a thruster back in the allocation, held near their
    probe forces; the others carry the rest, and the narrowed band is not "saturated"."""
    allocator = Allocator(lirmm)
    w = support(lirmm, goal(lirmm), 15)
    allocator.set_disabled(['cable2', 't3'])
    allocator.set_disabled([], {'cable2': (36.0, 44.0), 't3': (3.6, 4.4)})
    result = allocator.solve(goal(lirmm), w)
    assert 36.0 - 1e-6 <= result.tensions[1] <= 44.0 + 1e-6
    assert 3.6 - 1e-6 <= result.thrusts[2] <= 4.4 + 1e-6
    assert result.status is Status.OK and result.saturated == () and result.disabled == ()
    np.testing.assert_allclose(result.wrench_achieved, w, atol=1e-3)
    with pytest.raises(ModelError, match='cable9'):
        allocator.set_disabled([], {'cable9': (1.0, 2.0)})


def test_unknown_actuator_name_is_an_error_naming_it(lirmm):
    from hct_rov_control.exceptions import ModelError
    with pytest.raises(ModelError, match="actuator: unknown actuator.*got 'cable9'"):
        Allocator(lirmm).set_enabled('cable9', False)


def test_mode_switch_and_warm_start_give_the_same_answer_as_a_fresh_solver(lirmm):
    allocator = Allocator(lirmm)
    pose = goal(lirmm)
    w = support(lirmm, pose, 250)
    allocator.set_mode(Mode.ROV)
    allocator.solve(pose, support(lirmm, pose, 15))
    allocator.set_mode(Mode.HCT)
    for z in np.linspace(1.0, 0.0, 5):  # walk down, warm-starting each step
        pose[2] = z
        warm = allocator.solve(pose, support(lirmm, pose, 250))
        fresh = Allocator(lirmm).solve(pose, support(lirmm, pose, 250))
        np.testing.assert_allclose(warm.tensions, fresh.tensions, rtol=1e-7)
    assert warm.iterations < 20
    del w


def test_smoothing_pulls_toward_the_previous_solution(lirmm):
    params = {'allocation.smoothing_weight': 10.0}
    smooth = Allocator(lirmm, AllocationSettings.from_parameters(lirmm, params))
    plain = Allocator(lirmm)
    w0 = support(lirmm, lirmm.home, 15)
    w1 = w0 + np.r_[0, 0, 0, 0, 0, 20.0]
    ref = smooth.solve(lirmm.home, w0)
    plain.solve(lirmm.home, w0)
    a, b = smooth.solve(lirmm.home, w1), plain.solve(lirmm.home, w1)
    x_prev = ref.forces
    assert np.linalg.norm(a.forces - x_prev) < \
        np.linalg.norm(b.forces - x_prev)
    assert np.max(np.abs(a.wrench_error)) < 1e-3


@pytest.mark.parametrize('name, value', [
    ('allocation.thruster_weight', [1.0, 2.0]),
    ('allocation.cable_weight', -1.0),
    ('allocation.slack_weight', float('nan')),
])
def test_bad_weights_are_rejected_naming_the_parameter(lirmm, name, value):
    from hct_rov_control.exceptions import ModelError
    with pytest.raises(ModelError) as err:
        AllocationSettings.from_parameters(lirmm, {name: value})
    assert err.value.parameter == name


def test_cli_allocate_json_and_batch(lirmm):
    pose = ['1.6', '2.211', '1.0', '0', '0', '-0.322645']
    proc = hct_rov('allocate', '--pose', *pose, '--payload', '250', '--mode', 'rov', '--json')
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert {'status', 'tensions', 'thrusts', 'cable_lengths', 'achieved_wrench',
            'wrench_error'} <= set(result)
    assert result['status'] == 'infeasible_best_effort'
    lines = '\n'.join(json.dumps(item) for item in [
        {'pose': lirmm.home.tolist(), 'payload': 15, 'mode': 'rov'},
        {'pose': lirmm.home.tolist(), 'payload': 15},
        {'pose': lirmm.home.tolist(), 'wrench': [0, 0, 100, 0, 0, 0]},
    ])
    proc = hct_rov('allocate', '--batch', '-', input=lines)
    assert proc.returncode == 0, proc.stderr
    results = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r['mode'] for r in results] == ['rov', 'hct', 'hct']
    assert max(map(abs, results[1]['thrusts'])) < 0.05 * max(map(abs, results[0]['thrusts']))
    bad = hct_rov('allocate', '--batch', '-', input='{"pose": [1, 2]}\n')
    assert bad.returncode == 2
    assert 'line 1: pose: expected 6 finite numbers' in bad.stderr


def test_bench_allocation_json_schema_and_quality():
    """The benchmark runs and reports every method; numbers of quality, never of speed."""
    proc = hct_rov('bench', 'allocation', '--problems', '200', '--json')
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report['problems'] == 200
    methods = report['methods']
    assert {'hct_rov', 'qpsolvers_quadprog', 'qpsolvers_daqp', 'scipy_slsqp',
            'pinv_clip_thrusters', 'pinv_clip_hybrid'} <= set(methods)
    for entry in methods.values():
        assert {'median_us', 'p99_us', 'max_wrench_error', 'max_bound_violation',
                'median_us_alone'} <= set(entry)
        assert entry['median_us_alone'] > 0.0
    assert methods['hct_rov']['median_alone_ratio_to_hct_rov'] == 1.0
    ours = methods['hct_rov']
    assert ours['max_bound_violation'] <= 1e-9
    assert ours['max_wrench_error'] <= 1e-3
    # The same QP through quadprog reaches the same wrench; clipping does not.
    assert methods['qpsolvers_quadprog']['max_wrench_error'] <= 1e-3
    assert methods['pinv_clip_thrusters']['max_wrench_error'] > 100.0


@pytest.mark.parametrize('mode', ['hct', 'rov'])
def test_allocating_at_a_placement_is_allocating_at_its_pose(lirmm, mode):
    """The controller hands over oMb itself: the same allocation as at its roll, pitch and
    yaw, to the rounding of the angles' round trip."""
    by_pose, by_placement = Allocator(lirmm, mode=mode), Allocator(lirmm, mode=mode)
    for _ in range(20):
        pose = random_pose(lirmm)
        w = support(lirmm, pose, RNG.uniform(0, 250)) + RNG.normal(0, 20, 6)
        a = by_pose.solve(pose, w)
        b = by_placement.solve(pose_to_se3(pose), w)
        assert (a.status, a.saturated) == (b.status, b.saturated)
        np.testing.assert_allclose(np.r_[b.tensions, b.thrusts], np.r_[a.tensions, a.thrusts],
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.cable_lengths, a.cable_lengths, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.wrench_achieved, a.wrench_achieved, rtol=0, atol=1e-9)

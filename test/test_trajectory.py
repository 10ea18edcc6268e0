"""Quintic segments on SE(3), limits, pre-emption, goal checks and missions."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.exceptions import GoalRejected, ModelError
from hct_rov_control.kinematics import pose_to_se3
from hct_rov_control.trajectory import (PEAK_ACCELERATION, PEAK_VELOCITY, Limits, Segment,
                                        check_goal, load_mission, quintic, shortest_duration)

from conftest import REPO

RNG = np.random.default_rng(11)
LIMITS = Limits()


def random_pose():
    return np.r_[RNG.uniform([0.5, 0.5, 0.1], [2.7, 3.9, 1.2]), RNG.uniform(-0.3, 0.3, 2),
                 RNG.uniform(-math.pi, math.pi)]


def dense(segment, n=801):
    return [segment.sample(t) for t in np.linspace(segment.t0, segment.t_end, n)]


def test_scaling_peaks_are_the_closed_form_values():
    taus = np.linspace(0, 1, 100001)
    ds = [quintic(t)[1] for t in taus]
    dds = [abs(quintic(t)[2]) for t in taus]
    assert max(ds) == pytest.approx(PEAK_VELOCITY, rel=1e-8)
    assert max(dds) == pytest.approx(PEAK_ACCELERATION, rel=1e-6)
    assert quintic(0.0)[:3] == (0.0, 0.0, 0.0) and quintic(1.0) == (1.0, 0.0, 0.0)


@pytest.mark.parametrize('trial', range(15))
def test_random_segments_start_and_end_at_rest_on_the_poses(trial):
    a, b = random_pose(), random_pose()
    seg = Segment(a, b, shortest_duration(a, b, LIMITS), t0=3.0)
    start, end = seg.sample(seg.t0), seg.sample(seg.t_end)
    for sp, pose in ((start, a), (end, b)):
        err = pin.log6(pose_to_se3(pose).actInv(sp.oMb)).vector
        assert np.max(np.abs(err)) < 1e-9
        np.testing.assert_allclose(sp.twist, 0.0, atol=1e-12)
        np.testing.assert_allclose(sp.accel, 0.0, atol=1e-12)


@pytest.mark.parametrize('trial', range(15))
def test_shortest_duration_respects_and_reaches_the_limits(trial):
    a, b = random_pose(), random_pose()
    seg = Segment(a, b, shortest_duration(a, b, LIMITS))
    samples = dense(seg)
    v = max(np.linalg.norm(s.twist[:3]) for s in samples)
    w = max(np.linalg.norm(s.twist[3:]) for s in samples)
    acc = max(np.linalg.norm(s.accel[:3]) for s in samples)
    alpha = max(np.linalg.norm(s.accel[3:]) for s in samples)
    tol = 1 + 1e-6
    assert v <= LIMITS.max_linear_velocity * tol
    assert w <= LIMITS.max_angular_velocity * tol
    assert acc <= LIMITS.max_linear_acceleration * tol
    assert alpha <= LIMITS.max_angular_acceleration * tol
    # Shortest: one of the four limits is reached (to the sampling resolution).
    ratios = [v / LIMITS.max_linear_velocity, w / LIMITS.max_angular_velocity,
              acc / LIMITS.max_linear_acceleration, alpha / LIMITS.max_angular_acceleration]
    assert max(ratios) > 0.999 or seg.T == LIMITS.min_duration


@pytest.mark.parametrize('trial', range(8))
def test_twist_and_accel_are_the_derivatives_of_the_pose(trial):
    a, b = random_pose(), random_pose()
    seg = Segment(a, b, 30.0)
    h = 1e-4
    for t in RNG.uniform(0.5, 29.5, 5):
        p0, p1 = seg.sample(t - h), seg.sample(t + h)
        mid = seg.sample(t)
        np.testing.assert_allclose(mid.twist[:3], (p1.pose[:3] - p0.pose[:3]) / (2 * h), atol=1e-7)
        omega = pin.log3(p1.oMb.rotation @ p0.oMb.rotation.T) / (2 * h)  # world axes
        np.testing.assert_allclose(mid.twist[3:], omega, atol=1e-7)
        np.testing.assert_allclose(mid.accel, (p1.twist - p0.twist) / (2 * h), atol=1e-6)


def numpy_sample(seg: Segment, tau: float) -> np.ndarray:
    """The sample of the module docstring in numpy: [pose; twist; accel] (18,) at tau."""
    c, T, R0 = seg.coefficients, seg.T, seg.oM0.rotation

    def q(tau):
        powers = np.array([1.0, tau, tau**2, tau**3, tau**4, tau**5])
        d1 = np.array([0.0, 1.0, 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
        d2 = np.array([0.0, 0.0, 2.0, 6 * tau, 12 * tau**2, 20 * tau**3])
        return powers @ c, d1 @ c / T, d2 @ c / T**2

    def omega(r, dr):  # d/dt exp(r) = exp(r) [Jr(r) r']x: the world rate R0 exp(r) Jr(r) r'
        return R0 @ pin.exp3(r) @ pin.Jexp3(r) @ dr

    qs, dq, ddq = q(tau)
    R = R0 @ pin.exp3(qs[3:])
    twist, accel = np.zeros(6), np.zeros(6)
    if 0.0 < tau < 1.0 and seg.one_axis:
        twist = np.r_[dq[:3], R @ dq[3:]]
        accel = np.r_[ddq[:3], R @ ddq[3:]]
    elif 0.0 < tau < 1.0:
        h = 1e-5 * T
        qa, dqa, _ = q(min(tau + h / T, 1.0))
        qb, dqb, _ = q(max(tau - h / T, 0.0))
        twist = np.r_[dq[:3], omega(qs[3:], dq[3:])]
        accel = np.r_[ddq[:3], (omega(qa[3:], dqa[3:]) - omega(qb[3:], dqb[3:])) / (2 * h)]
    elif tau == 0.0:
        twist = np.r_[dq[:3], omega(qs[3:], dq[3:])]
        accel = np.r_[ddq[:3], R0 @ ddq[3:]]
    return np.r_[qs[:3], pin.rpy.matrixToRpy(R), twist, accel]


@pytest.mark.parametrize('trial', range(20))
def test_the_compiled_sample_is_its_equations(trial):
    """From rest (one rotation axis) and leaving a moving reference (the general rate), at the
    ends, just inside them and in between."""
    moving = trial % 2 == 1
    seg = Segment(random_pose(), random_pose(), RNG.uniform(1.0, 60.0), t0=RNG.uniform(0, 100),
                  start_twist=RNG.normal(0, 0.1, 6) if moving else None,
                  start_accel=RNG.normal(0, 0.05, 6) if moving else None)
    assert seg.one_axis is not moving
    for tau in (0.0, 1e-9, *RNG.uniform(0, 1, 20), 1 - 1e-9, 1.0):
        sp = seg.sample(seg.t0 + tau * seg.T)
        got = np.r_[sp.pose, sp.twist, sp.accel]
        want = numpy_sample(seg, sp.progress)
        np.testing.assert_allclose(got[:15], want[:15], rtol=0, atol=1e-12)
        # The general angular acceleration is a difference over 2e-5 T: the rates' last bits
        # (Eigen's products, not numpy's) come out 1e5 / T larger.
        np.testing.assert_allclose(got[15:], want[15:], rtol=0,
                                   atol=1e-9 if moving else 1e-12)
        assert sp.holding is (sp.progress >= 1.0)
    # A pickled segment (a plan handed to a worker process) samples the same.
    copy = pickle.loads(pickle.dumps(seg))
    tau = RNG.uniform(0, 1)
    np.testing.assert_array_equal(copy.sample(copy.t0 + tau * copy.T).accel,
                                  seg.sample(seg.t0 + tau * seg.T).accel)
    # Outside the segment it holds its ends.
    before, after = seg.sample(seg.t0 - 5.0), seg.sample(seg.t_end + 5.0)
    assert before.progress == 0.0 and after.progress == 1.0 and after.holding
    np.testing.assert_allclose(np.r_[after.twist, after.accel], 0.0, atol=0)


def test_yaw_takes_the_short_way_across_pi():
    a = np.array([1.6, 2.2, 0.5, 0.0, 0.0, math.pi - 0.1])
    b = np.array([1.6, 2.2, 0.5, 0.0, 0.0, -math.pi + 0.1])
    seg = Segment(a, b, 10.0)
    yaws = np.unwrap([s.pose[5] for s in dense(seg, 101)])
    assert abs(yaws[-1] - yaws[0]) == pytest.approx(0.2, abs=1e-9)
    assert shortest_duration(a, b, LIMITS) == pytest.approx(
        max(LIMITS.min_duration, PEAK_VELOCITY * 0.2 / LIMITS.max_angular_velocity,
            math.sqrt(PEAK_ACCELERATION * 0.2 / LIMITS.max_angular_acceleration)))


def test_orientation_follows_the_geodesic_not_raw_rpy():
    a = np.array([1.0, 1.0, 0.5, 0.3, 0.0, 0.0])
    b = np.array([1.0, 1.0, 0.5, 0.0, 0.3, 1.2])
    seg = Segment(a, b, 10.0)
    R0, R1 = pose_to_se3(a).rotation, pose_to_se3(b).rotation
    axis = pin.log3(R0.T @ R1)
    for sp in dense(seg, 11):
        rel = pin.log3(R0.T @ sp.oMb.rotation)
        # Every intermediate rotation lies on the one axis from R0 to R1.
        assert np.linalg.norm(np.cross(rel, axis)) < 1e-9


@pytest.mark.parametrize('trial', range(10))
def test_pre_emption_is_continuous_in_pose_twist_and_accel(trial):
    a, b, c = random_pose(), random_pose(), random_pose()
    first = Segment(a, b, 30.0)
    t_switch = RNG.uniform(2.0, 28.0)
    now = first.sample(t_switch)
    second = Segment(now.pose, c, 40.0, t0=t_switch, start_twist=now.twist,
                     start_accel=now.accel, index=1)
    after = second.sample(t_switch)
    err = pin.log6(now.oMb.actInv(after.oMb)).vector
    assert np.max(np.abs(err)) < 1e-9
    np.testing.assert_allclose(after.twist, now.twist, atol=1e-8)
    np.testing.assert_allclose(after.accel, now.accel, atol=1e-6)
    end = second.sample(second.t_end)
    assert np.max(np.abs(pin.log6(pose_to_se3(c).actInv(end.oMb)).vector)) < 1e-9
    np.testing.assert_allclose(end.twist, 0.0, atol=1e-12)


@pytest.mark.parametrize('pose, frame, field, message', [
    ([1.6, 2.2, float('nan'), 0, 0, 0], 'pool', 'z', 'must be finite'),
    ([1.6, 2.2, 0.5, 0, 0, float('inf')], 'pool', 'yaw', 'must be finite'),
    ([1.6, 2.2, 0.5, 0, 0, 0], 'map', 'frame_id', 'goals must be in "pool"'),
    ([5.0, 2.2, 0.5, 0, 0, 0], 'pool', 'x', 'outside the workspace box'),
    ([1.6, 2.2, -0.5, 0, 0, 0], 'pool', 'z', 'outside the workspace box'),
    ([1.6, 2.2, 0.5, 0.6, 0, 0], 'pool', 'roll', 'beyond the tilt limit'),
    ([1.6, 2.2, 0.5, 0, -0.5, 0], 'pool', 'pitch', 'beyond the tilt limit'),
])
def test_bad_goals_are_rejected_naming_the_problem(lirmm, pose, frame, field, message):
    with pytest.raises(GoalRejected) as err:
        check_goal(pose, frame, lirmm, LIMITS)
    assert err.value.field == field
    assert message in str(err.value)


def test_paper_mission_file(lirmm):
    plan = load_mission(REPO / 'config' / 'missions' / 'paper.yaml', lirmm, LIMITS)
    assert plan.duration == pytest.approx(80.0)
    assert [(e.t, e.kind, e.mass_in_water) for e in plan.events] == [(40.0, 'attach_payload', 15.0)]
    assert plan.sample(40.0).pose[2] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(plan.sample(80.0).pose, lirmm.home, atol=1e-12)
    assert plan.sample(100.0).holding
    heavy = load_mission(REPO / 'config' / 'missions' / 'paper.yaml', lirmm, LIMITS, 250.0)
    assert heavy.events[0].mass_in_water == 250.0


@pytest.mark.parametrize('text, name', [
    ('steps: [{goto: [1, 2, 3]}]', 'mission.steps[0].goto'),
    ('steps: [{goto: home, until: -1}]', 'mission.steps[0].until'),
    ('steps: [{event: explode}]', 'mission.steps[0].event'),
    ('steps: [{fly: home}]', 'mission.steps[0]'),
    ('payload_kg: -3\nsteps: [{goto: home}]', 'mission.payload_kg'),
    ('nothing: here', 'mission.steps'),
    ('payload: 15\nsteps: [{goto: home}]', 'mission.payload'),
    ('steps: [{goto: home, util: 80}]', 'mission.steps[0].util'),
    ('steps: [{goto: home, duration: 5, until: 80}]', 'mission.steps[0].until'),
    ('steps: [{goto: home}, {dwell: 2, duration: 3}]', 'mission.steps[1].duration'),
])
def test_bad_mission_files_name_the_step(lirmm, tmp_path, text, name):
    path = tmp_path / 'm.yaml'
    path.write_text(text)
    with pytest.raises(ModelError) as err:
        load_mission(path, lirmm, LIMITS)
    assert err.value.parameter == name


def test_a_misspelt_mission_key_is_refused_with_the_nearest_one(lirmm, tmp_path):
    """`util: 80` would otherwise fly the shortest duration, and `payload: 250` no object."""
    path = tmp_path / 'm.yaml'
    for text, said in (('steps: [{goto: home, util: 80}]', 'unknown key; did you mean until?'),
                       ('payload: 250\nsteps: [{goto: home}]',
                        'unknown key; did you mean payload_kg?')):
        path.write_text(text)
        with pytest.raises(ModelError, match=said):
            load_mission(path, lirmm, LIMITS)


def test_limits_parameters_are_validated():
    with pytest.raises(ModelError, match='trajectory.max_linear_velocity'):
        Limits.from_parameters({'trajectory.max_linear_velocity': 0.0})
    with pytest.raises(ModelError, match='workspace.min'):
        Limits.from_parameters({'workspace.min': [0, 0, 2.0]})


def _track(speed: float, duration: float, start: float = 0.0, rate: float = 50.0,
           offset: float = 0.0):
    """Estimates at `rate` [Hz] for `duration` [s], moving along x at `speed` [m/s] and
    arriving at x = `offset` [m] at the end."""
    times = start + np.arange(0.0, duration + 1e-9, 1.0 / rate)
    end = times[-1]
    return [(float(t), np.array([offset - speed * (end - t), 0.0, 0.0])) for t in times]


@pytest.mark.parametrize('speed', [0.0, 0.005, 0.015, 0.025, 0.05, 0.1])
@pytest.mark.parametrize('duration', [0.2, 0.49, 0.52, 1.0, 3.0])
@pytest.mark.parametrize('offset', [0.0, 0.03, 0.049, 0.06])
def test_a_goal_is_reached_only_within_the_tolerance_slow_and_held(speed, duration, offset):
    """The space of arrivals: within 5 cm, under 2 cm/s, for 0.5 s; the expected verdict is
    the rule's, from the track's own figures (the speed held, how long it was in tolerance)."""
    from hct_rov_control.trajectory import Settling

    rule = Settling(tolerance=0.05, max_speed=0.02, hold=0.5)
    track = _track(speed, duration, offset=offset)
    in_tolerance = [abs(p[0]) <= rule.tolerance for _, p in track]
    held = track[-1][0] - track[0][0] >= rule.hold and all(
        ok for (t, _), ok in zip(track, in_tolerance) if t >= track[-1][0] - rule.hold)
    expected = bool(in_tolerance[-1] and held and speed <= rule.max_speed)
    said = rule.unsettled(track, np.zeros(3))
    assert (said is None) is expected, said
    if not expected:
        assert said  # and says why


def test_noise_at_rest_is_no_motion_and_an_empty_track_no_arrival():
    from hct_rov_control.trajectory import Settling

    rng = np.random.default_rng(3)
    track = [(0.02 * k, rng.normal(0.0, 1e-3, 3)) for k in range(100)]  # 1 mm noise, 50 Hz
    assert Settling().unsettled(track, np.zeros(3)) is None
    assert Settling().unsettled([], np.zeros(3)) == 'no estimated pose to confirm it'
    moving = _track(0.1, 2.0)
    assert 'still moving: 0.100 m/s' in Settling().unsettled(moving, np.zeros(3))


@pytest.mark.parametrize('depth', [None, 0.4])
def test_a_2d_click_sets_x_y_and_yaw_and_keeps_the_rest(depth):
    """x, y and yaw from the click (its z, on the floor, ignored), roll and pitch from the
    current pose, z from it or from the configured depth; a click without a rotation is
    refused by name."""
    from hct_rov_control.trajectory import goal_from_2d_click

    current = np.array([1.6, 2.2, 0.9, 0.05, -0.02, 1.0])
    yaw = -2.5
    goal = goal_from_2d_click([1.1, 2.7, 0.0], [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)],
                              current, depth)
    np.testing.assert_allclose(goal, [1.1, 2.7, 0.9 if depth is None else depth, 0.05, -0.02,
                                      yaw], atol=1e-12)
    with pytest.raises(GoalRejected, match='orientation'):
        goal_from_2d_click([1.0, 2.0, 0.0], [0.0, 0.0, 0.0, 0.0], current)

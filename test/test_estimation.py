"""Forward kinetostatics: exact recovery from consistent measurements, Jacobians, statuses."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.allocation import Allocator, Status
from hct_rov_control.dynamics import Payload, RigidBody, required_wrench
from hct_rov_control.estimation import (Estimator, EstimatorSettings, EstimateStatus,
                                        Measurement)
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import cable_geometry, pose_to_se3, rotation, se3_to_pose

from conftest import hct_rov

RNG = np.random.default_rng(5)
EA = EstimatorSettings().axial_stiffness


def random_pose(model):
    pose = model.home.copy()
    pose[:3] += RNG.uniform([-0.5, -0.7, -0.9], [0.5, 0.7, 0.0])
    pose[3:5] = RNG.uniform(-0.1, 0.1, 2)
    pose[5] += RNG.uniform(-0.3, 0.3)
    return pose


def consistent(model, pose, kg=15.0, imu=True, depth=True, disabled=()):
    """Noise-free measurements of a vehicle in equilibrium at `pose` (redrawn, in place, while
    the actuators cannot hold that pose: such data would be inconsistent); the `disabled`
    actuators carry nothing."""
    allocator = Allocator(model)
    allocator.set_disabled(disabled)
    while True:
        tau = required_wrench(RigidBody(model, Payload(kg)), pose_to_se3(pose), np.zeros(6),
                              np.zeros(6))
        alloc = allocator.solve(pose, tau)
        if alloc.status is not Status.INFEASIBLE_BEST_EFFORT:
            break
        pose[:] = random_pose(model)
    lengths = cable_geometry(model, pose).lengths
    return Measurement(lengths=lengths / (1.0 + alloc.tensions / EA), tensions=alloc.tensions,
                       thrusts=alloc.thrusts, payload_kg=kg,
                       imu_rpy=pose[3:] if imu else None, depth=pose[2] if depth else None)


def pose_error(a, b):
    e = pin.log6(pose_to_se3(a).actInv(pose_to_se3(b))).vector
    return np.linalg.norm(pose_to_se3(a).translation - pose_to_se3(b).translation), \
        np.linalg.norm(e[3:])


@pytest.mark.parametrize('trial', range(10))
def test_noise_free_inputs_recover_the_pose_exactly(lirmm, trial):
    truth = random_pose(lirmm)
    z = consistent(lirmm, truth)
    guess = truth + np.r_[RNG.normal(0, 0.02, 3), RNG.normal(0, 0.02, 3)]
    est = Estimator(lirmm, initial_pose=guess).estimate(z)
    dp, da = pose_error(est.pose, truth)
    assert dp < 1e-6 and da < 1e-6, (dp, da, est.status, est.iterations)
    assert est.status is EstimateStatus.OK


@pytest.mark.parametrize('trial', range(5))
def test_without_imu_and_depth_the_equilibrium_closes_the_gap(lirmm, trial):
    truth = random_pose(lirmm)
    z = consistent(lirmm, truth, kg=60.0, imu=False, depth=False)
    guess = truth + np.r_[RNG.normal(0, 0.01, 3), RNG.normal(0, 0.01, 3)]
    est = Estimator(lirmm, initial_pose=guess).estimate(z)
    dp, da = pose_error(est.pose, truth)
    assert dp < 1e-5 and da < 1e-5, (dp, da, est.status)


@pytest.mark.parametrize('imu', [True, False])
def test_jacobian_matches_finite_differences(lirmm, imu):
    truth = random_pose(lirmm)
    z = consistent(lirmm, truth, kg=60.0, imu=imu)
    est = Estimator(lirmm)
    problem = est.prepare(z)
    # Off the solution, so that every block is non-trivial.
    oMb = pose_to_se3(truth + np.r_[0.01, -0.02, 0.01, 0.02, -0.01, 0.03])
    x = np.r_[z.tensions + 3.0, z.thrusts - 0.5]
    r0, J = est.residuals(problem, oMb, x)
    h = 1e-6
    J_fd = np.zeros_like(J)
    for k in range(J.shape[1]):
        d = np.zeros(J.shape[1])
        d[k] = h
        oM = pin.SE3(pin.exp3(d[3:6]) @ oMb.rotation, oMb.translation + d[:3])
        J_fd[:, k] = (est.residuals(problem, oM, x + d[6:])[0] - r0) / h
    scale = np.maximum(np.abs(J).max(axis=1, keepdims=True), 1.0)
    np.testing.assert_allclose(J / scale, J_fd / scale, atol=2e-4)


def test_the_compiled_residuals_refuse_unknowns_of_the_wrong_size(lirmm):
    """Eigen does not check sizes in a release build: the compiled core does, and names the
    vector, rather than read past its end."""
    truth = random_pose(lirmm)
    est = Estimator(lirmm)
    problem = est.prepare(consistent(lirmm, truth))
    with pytest.raises(ValueError, match='x: expected 12 entries, got 11'):
        est.residuals(problem, pose_to_se3(truth), np.zeros(11))


def test_slack_cable_is_excluded_and_said(lirmm):
    truth = random_pose(lirmm)
    z = consistent(lirmm, truth)
    tensions = z.tensions.copy()
    tensions[1] = 0.2
    z = Measurement(z.lengths, tensions, z.thrusts, z.payload_kg, z.imu_rpy, depth=z.depth)
    est = Estimator(lirmm, initial_pose=truth).estimate(z)
    assert est.status is EstimateStatus.SLACK_CABLE_EXCLUDED
    assert est.excluded_cables == ('cable2',)


def test_a_released_cable_is_left_out_whatever_its_load_cell_reads(lirmm):
    """A cable the allocator commands slack (broken, or its winch slipping): the drum has paid
    out 0.2 m beyond the gap and the load cell's noise reads 2.7 N, over `slack_tension`.
    Taken as taut it drags the estimate; released, three cables and the IMU give the pose."""
    truth = lirmm.home + np.array([0.05, -0.03, -0.2, 0.0, 0.0, 0.02])
    z = consistent(lirmm, truth, disabled=['cable2'])
    lengths, tensions = z.lengths.copy(), z.tensions.copy()
    lengths[1] += 0.2
    tensions[1] = 2.7
    kwargs = dict(lengths=lengths, tensions=tensions, thrusts=z.thrusts, payload_kg=z.payload_kg,
                  imu_rpy=z.imu_rpy, depth=z.depth)
    fooled = Estimator(lirmm, initial_pose=truth).estimate(Measurement(**kwargs))
    assert fooled.status is EstimateStatus.DIVERGED or pose_error(fooled.pose, truth)[0] > 0.01
    est = Estimator(lirmm, initial_pose=truth).estimate(
        Measurement(**kwargs, released=[False, True, False, False]))
    assert est.status is EstimateStatus.SLACK_CABLE_EXCLUDED
    assert est.excluded_cables == ('cable2',)
    assert est.tensions[1] == 0.0
    dp, da = pose_error(est.pose, truth)
    assert dp < 1e-6 and da < 1e-6, (dp, da)
    with pytest.raises(ModelError, match='released'):
        Estimator(lirmm).estimate(Measurement(**kwargs, released=[True]))


@pytest.mark.parametrize('released, usable', [
    ([True] * 4, False),                 # no cable: x and y unobservable, infinite covariance
    ([True, True, True, False], False),  # one cable: converges, but x and y to ~0.4 m (1 sigma)
    ([True, True, False, False], True),  # two cables and the IMU still fix the pose
])
def test_too_few_taut_cables_make_the_estimate_unusable(lirmm, released, usable):
    """An estimate that cannot fix the position is not one to control on: the closed loop keeps
    the last good one and estimator_node publishes nothing (so the allocator holds safely)."""
    truth = lirmm.home + np.array([0.05, -0.03, -0.2, 0.0, 0.0, 0.02])
    z = consistent(lirmm, truth)
    est = Estimator(lirmm, initial_pose=lirmm.home).estimate(
        Measurement(z.lengths, z.tensions, z.thrusts, z.payload_kg, z.imu_rpy, depth=z.depth,
                    released=released))
    assert est.usable is usable
    if not usable:
        assert est.status is EstimateStatus.ILL_CONDITIONED
        assert np.sqrt(est.covariance[:3, :3].diagonal()).max() > 0.02


@pytest.mark.parametrize('offset', [np.zeros(6), np.array([0.4, -0.6, -0.5, 0.0, 0.0, 0.3])],
                         ids=['home', 'under_the_surface'])
def test_a_neutral_vehicle_resting_on_just_taut_cables_has_a_usable_estimate(lirmm, offset):
    """The mock's start and a safe hold: thrusters off, drums locked, the neutral vehicle at
    rest with every cable just taut (0 N, the load cells reading noise around it), at home
    and away from it (a driver restarted where the vehicle was). The slack
    cables' bounds pin x and y, the depth z, the IMU the attitude: every estimate is usable and
    within 2 cm. Counted without the bounds, a third of them were ill-conditioned (x,
    y 1-sigma up to 80 m), no estimate went out, and the allocator, with no state to tension
    the cables from, held the vehicle on them."""
    from hct_rov_control.model import default_config_path, read_parameters_file
    from hct_rov_control.state import StateEstimator, StateSettings
    from hct_rov_sim.closed_loop import feed_sensors
    from hct_rov_sim.hardware import SimulatedHardware

    params = read_parameters_file(default_config_path())
    pose = lirmm.home + offset
    hardware = SimulatedHardware(lirmm, params, pose, np.zeros(lirmm.m))
    hardware.safe_state()
    state = StateEstimator(lirmm, StateSettings.from_parameters(params), lirmm.home)
    errors, sigmas, slack = [], [], 0
    for k in range(300):
        update = feed_sensors(state, hardware.measure(), 0.01 * (k + 1))
        assert update.usable, (k, update.message)
        slack += len(update.estimate.excluded_cables)
        errors.append(np.linalg.norm(update.estimate.pose[:3] - hardware.plant.pose[:3]))
        sigmas.append(np.sqrt(update.estimate.covariance.diagonal()[:3]).max())
        hardware.step(1e-3, 10)
    assert slack > 300  # most samples leave several cables out as slack
    assert np.linalg.norm(hardware.plant.pose - pose) < 1e-6  # it stayed at rest
    # Measured: 7 and 13 mm at most, 1.9 and 2.7 mm RMS (home, under the surface).
    assert max(errors) < 0.02 and np.sqrt(np.mean(np.square(errors))) < 0.004, max(errors)
    # The bounds count with their slack, not as exact lengths: up to 2.6 and 6.7 mm 1-sigma,
    # well inside max_position_sigma.
    assert max(sigmas) < 0.01


@pytest.mark.parametrize('channel', ['lengths', 'tensions'])
@pytest.mark.parametrize('bad', [np.nan, np.inf, -1e4])
def test_a_lost_encoder_or_load_cell_is_left_out_and_named(lirmm, channel, bad):
    """One channel reading NaN, inf or out of range: the rest (and the IMU) still give the
    pose; the estimate says which channel it left out."""
    truth = lirmm.home + np.array([0.05, -0.03, -0.2, 0.0, 0.0, 0.02])
    z = consistent(lirmm, truth)
    values = np.array(getattr(z, channel), dtype=float)
    values[2] = bad
    kwargs = dict(lengths=z.lengths, tensions=z.tensions, thrusts=z.thrusts,
                  payload_kg=z.payload_kg, imu_rpy=z.imu_rpy, depth=z.depth)
    kwargs[channel] = values
    est = Estimator(lirmm, initial_pose=lirmm.home).estimate(Measurement(**kwargs))
    assert est.status is EstimateStatus.SENSOR_EXCLUDED
    kind = 'encoder' if channel == 'lengths' else 'load_cell'
    assert est.missing_channels == (f'{kind}:cable3',)
    np.testing.assert_allclose(est.pose[:3], truth[:3], atol=1e-6)
    np.testing.assert_allclose(est.pose[3:], truth[3:], atol=1e-6)


@pytest.mark.parametrize('field, value, message', [
    ('lengths', [3.0] * 3, 'lengths.*expected 4 numbers'),
    ('tensions', [100.0] * 5, 'tensions.*expected 4 numbers'),
    ('thrusts', [0.0] * 7, 'thrusts.*expected 8 numbers'),
    ('thrusts', [np.nan] + [0.0] * 7, 'thrusts.*must be finite'),
    ('released', [False] * 3, 'released.*expected 4 flags'),
    ('payload_kg', -1.0, 'expected a mass in water'),
    ('depth', np.inf, 'depth.*must be finite'),
])
def test_bad_measurements_name_the_field(lirmm, field, value, message):
    z = consistent(lirmm, lirmm.home)
    kwargs = dict(lengths=z.lengths, tensions=z.tensions, thrusts=z.thrusts, payload_kg=15.0)
    kwargs[field] = value
    with pytest.raises(ModelError, match=message):
        Estimator(lirmm).estimate(Measurement(**kwargs))


@pytest.mark.parametrize('trial', range(30))
def test_the_compiled_screening_is_its_rules(lirmm, trial):
    """Readings NaN, infinite, negative or beyond twice the rated tension; released cables;
    at rest and moving: the problem prepare() gives the solver is the module's rules, in
    numpy, to the bit."""
    m, settings = lirmm.m, EstimatorSettings()
    z = consistent(lirmm, random_pose(lirmm), kg=float(RNG.uniform(0, 250)))
    L, t = np.array(z.lengths, dtype=float), np.array(z.tensions, dtype=float)
    for k in RNG.choice(m, RNG.integers(0, 3), replace=False):
        L[k] = RNG.choice([np.nan, np.inf, -np.inf, -0.5, 0.0])
    for k in RNG.choice(m, RNG.integers(0, 3), replace=False):
        t[k] = RNG.choice([np.nan, np.inf, -1.0, 0.3, 1.0, 3e4])
    released = None if trial % 3 == 0 else RNG.random(m) < 0.3
    moving = trial % 2 == 1
    z = Measurement(L, t, z.thrusts, z.payload_kg, z.imu_rpy, depth=z.depth, released=released,
                    twist=RNG.normal(0, 0.1, 6) if moving else None,
                    accel=RNG.normal(0, 0.1, 6) if moving else np.zeros(6))
    est = Estimator(lirmm, initial_pose=random_pose(lirmm))
    q = est.prepare(z)

    freed = np.zeros(m, dtype=bool) if released is None else released
    length_ok = (L > 0.0) & (L < np.inf)
    tension_ok = (t >= -5.0 * settings.load_cell_sigma) & (t <= 2.0 * lirmm.cables.tension_max)
    t_meas = np.where(tension_ok & ~freed, t, 0.0)
    taut = np.where(tension_ok, t_meas >= settings.slack_tension, True) & ~freed
    hi = np.r_[lirmm.cables.tension_max, lirmm.thrusters.force_max]
    hi[:m][freed] = 0.0
    body = RigidBody(lirmm, Payload(z.payload_kg))
    force, lever_sum = body.static_load
    inertial = body.native.inertial_wrench(est.oMb.rotation, z.twist, z.accel) if moving \
        else np.zeros(6)
    names = lirmm.cables.names
    for got, want in ((q.native.L, np.where(length_ok, L, 1.0)), (q.native.t_meas, t_meas),
                      (q.native.taut, taut), (q.native.length_ok, length_ok & ~freed),
                      (q.native.tension_w, tension_ok | freed), (q.native.hi, hi),
                      (q.native.lo, np.r_[np.zeros(m), lirmm.thrusters.force_min]),
                      (q.native.f_cmd, z.thrusts), (q.x0, np.r_[t_meas, z.thrusts]),
                      (q.native.lever_sum, lever_sum), (q.native.inertial, inertial),
                      (q.native.R_imu, pin.rpy.rpyToMatrix(z.imu_rpy))):
        np.testing.assert_array_equal(got, np.asarray(want, dtype=float))
    assert q.native.vertical == -force and q.native.depth == z.depth
    assert q.native.stretch == 1.0 / settings.axial_stiffness
    assert q.excluded == tuple(n for n, k in zip(names, taut) if not k)
    assert q.missing == tuple([f'encoder:{n}' for n, ok in zip(names, length_ok) if not ok] +
                              [f'load_cell:{n}' for n, ok in zip(names, tension_ok) if not ok])


@pytest.mark.parametrize('trial', range(8))
def test_the_one_call_estimate_is_the_screening_then_the_solve(lirmm, trial):
    """estimate() screens and solves in one compiled call: what prepare() and the solver's
    solve() give, and the pose's angles as se3_to_pose takes them, to the bit, with readings
    lost, cables released and the vehicle moving."""
    m = lirmm.m
    z = consistent(lirmm, random_pose(lirmm), kg=float(RNG.uniform(0, 250)))
    L, t = np.array(z.lengths, dtype=float), np.array(z.tensions, dtype=float)
    if trial % 2:
        L[RNG.integers(m)] = np.nan
        t[RNG.integers(m)] = 3e4
    noisy = Measurement(L + RNG.normal(0, 1e-3, m), t + RNG.normal(0, 2.0, m), z.thrusts,
                        z.payload_kg, z.imu_rpy, depth=z.depth,
                        released=None if trial % 3 else RNG.random(m) < 0.3,
                        twist=RNG.normal(0, 0.1, 6) if trial % 4 == 1 else None)
    start = random_pose(lirmm)
    est, ref = Estimator(lirmm, initial_pose=start), Estimator(lirmm, initial_pose=start)
    got = est.estimate(noisy)
    q = ref.prepare(noisy)
    R, p, x, cost, rows, iterations, converged, covariance, cond = ref._native.solve(
        q.native, ref.oMb.rotation, ref.oMb.translation, q.x0)
    np.testing.assert_array_equal(got.pose, se3_to_pose(pin.SE3(R, p)))
    for a, b in ((got.covariance, covariance), (got.tensions, x[:m]), (got.thrusts, x[m:])):
        np.testing.assert_array_equal(a, b)
    assert (got.residual, got.iterations) == (np.sqrt(cost), iterations)
    np.testing.assert_array_equal(got.condition_number, cond)
    assert (got.excluded_cables, got.missing_channels) == (q.excluded, q.missing)
    if got.usable:  # the next one starts from it
        np.testing.assert_array_equal(est.oMb.homogeneous, pin.SE3(R, p).homogeneous)


def test_the_estimate_reads_the_imu_and_the_released_cables_in_any_form(lirmm):
    """The compiled estimate copies an IMU rotation of numpy's own layout straight from the
    array (native/arrays.hpp) and gives any other form to pybind11's caster: F order, C order,
    a nested list, big-endian, and released flags as bools, floats or a list, give the same
    estimate to the bit; None is no IMU."""
    m = lirmm.m
    z = consistent(lirmm, random_pose(lirmm), kg=40.0)
    R = np.asfortranarray(rotation(z.imu_rpy))
    released = np.zeros(m, dtype=bool)
    released[1] = True

    def pose(R_imu, flags):
        return Estimator(lirmm).estimate(replace(z, imu_rpy=None, imu_rotation=R_imu,
                                                 released=flags)).pose
    expected = pose(R, released)
    for R_imu, flags in ((np.ascontiguousarray(R), released), (R.tolist(), released),
                         (R.astype('>f8'), released.astype(float)), (R, released.tolist())):
        np.testing.assert_array_equal(pose(R_imu, flags), expected)
    assert not np.array_equal(pose(None, released), expected)


def test_estimate_cli_single_and_batch(lirmm):
    truth = lirmm.home.copy()
    z = consistent(lirmm, truth)
    proc = hct_rov('estimate', '--lengths', *map(str, z.lengths), '--tensions',
                   *map(str, z.tensions), '--thrusts', *map(str, z.thrusts), '--payload', '15',
                   '--imu-rpy', *map(str, truth[3:]), '--depth', str(truth[2]), '--json')
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert {'pose', 'covariance', 'status', 'iterations', 'residual'} <= set(out)
    np.testing.assert_allclose(out['pose'], truth, atol=1e-6)
    assert out['status'] == 'ok' and np.array(out['covariance']).shape == (6, 6)
    item = {'lengths': z.lengths.tolist(), 'tensions': z.tensions.tolist(),
            'thrusts': z.thrusts.tolist(), 'payload': 15.0, 'imu_rpy': truth[3:].tolist()}
    batch = '\n'.join(json.dumps(item) for _ in range(3))
    proc = hct_rov('estimate', '--batch', '-', input=batch)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == 3
    bad = hct_rov('estimate', '--batch', '-', input=json.dumps(dict(item, lengths=[1, 2])))
    assert bad.returncode == 2 and 'line 1: lengths: expected 4 finite numbers' in bad.stderr


def test_bench_estimation_json_schema_and_equal_accuracy():
    proc = hct_rov('bench', 'estimation', '--problems', '8', '--json')
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report['problems'] == 8
    ours, scipy = report['methods']['hct_rov'], report['methods']['scipy_least_squares']
    for entry in (ours, scipy):
        assert {'median_us', 'p99_us', 'max_position_error_m', 'max_angle_error_rad'} <= set(entry)
    assert ours['noise_free']['max_position_error_m'] < 1e-6
    assert ours['noise_free']['max_angle_error_rad'] < 1e-6
    assert ours['noisy']['max_position_error_m'] <= scipy['noisy']['max_position_error_m'] + 1e-6


def _fed(state, z, t, rng, imu=None, depth=None, invalid=''):
    """One noisy sample of the noise-free measurement z at t [s] into the StateEstimator
    `state` (as estimator_node passes its topics), the IMU's attitude `imu` and the `depth`
    instead of z's when given; the sensor `invalid` ("imu", "depth") as its driver says it
    has no reading (no orientation, NaN). The estimate of that instant."""
    state.receive('encoders', z.lengths + rng.normal(0, 1e-4, len(z.lengths)), t)
    state.receive('load_cells', z.tensions + rng.normal(0, 2.0, len(z.tensions)), t)
    state.receive('thrusts', z.thrusts, t - 1e-3)
    state.receive('payload', z.payload_kg, t - 1e-3)
    R = (rotation(z.imu_rpy) if imu is None else imu) @ pin.exp3(rng.normal(0, 1.75e-3, 3))
    state.receive('imu', None if invalid == 'imu' else R, t)
    h = (z.depth if depth is None else depth) + rng.normal(0, 2e-3)
    state.receive('depth', np.nan if invalid == 'depth' else h, t)
    return state.step(t)


GATE_CASES = [('imu', 0.03), ('imu', 0.3), ('imu', 1.2), ('imu', 2.5),
              ('depth', 0.04), ('depth', 0.4), ('depth', 3.0)]


@pytest.mark.parametrize('from_the_start', [False, True], ids=['in_flight', 'from_the_start'])
@pytest.mark.parametrize('sensor, offset', GATE_CASES,
                         ids=[f'{s}_{o:g}' for s, o in GATE_CASES])
def test_an_imu_or_depth_the_cables_disagree_with_is_left_out_said_and_taken_back(
        lirmm, sensor, offset, from_the_start):
    """A vehicle held on taut cables; the IMU's attitude turned by `offset` [rad] about a
    random axis (a valid quaternion at a wrong attitude), or the depth shifted by `offset`
    [m], for 1 s, in flight or from the very first sample (then the gate's reference is the
    cables' own estimate). The verdict is the gate's, `estimator.imu_gate` or
    `estimator.depth_gate`: beyond it the sensor is left out at once, said (the sensor watch
    names it and the disagreement), the state flown on is as good as with that sensor
    saying it has no reading (the same noise, its twin run), and the sensor is taken back
    once it agrees again; within it, it is kept."""
    from hct_rov_control.state import StateEstimator, StateSettings

    truth = lirmm.home + np.array([0.05, -0.03, -0.2, 0.02, -0.01, 0.05])
    z = consistent(lirmm, truth)
    settings = StateSettings.from_parameters({})
    axis = np.random.default_rng(3).normal(size=3)
    wrong = {'imu': pin.exp3(offset * axis / np.linalg.norm(axis)) @ rotation(truth[3:])} \
        if sensor == 'imu' else {'depth': truth[2] + offset}
    gate = settings.imu_gate if sensor == 'imu' else settings.depth_gate
    topic = 'imu' if sensor == 'imu' else 'pressure'
    runs = {}
    for run in ('wrong', 'invalid'):
        rng = np.random.default_rng(int(offset * 1000) + from_the_start)
        state = StateEstimator(lirmm, settings, lirmm.home)
        t, events, errors = 0.0, [], []
        for k in range(300):
            t += 0.01
            bad = 100 <= k < 200 or (from_the_start and k < 100)
            given = (wrong if run == 'wrong' else {'invalid': sensor}) if bad else {}
            update = _fed(state, z, t, rng, **given)
            events += [(k, e.kind, e.channel, e.reason) for e in update.events]
            if bad and k >= 20 and update.usable:
                errors.append(pose_error(truth, se3_to_pose(update.oMb)))
        runs[run] = events, np.max(errors, axis=0)
    events, worst = runs['wrong']
    out = [e for e in events if e[2] == topic and e[1] == 'excluded']
    back = [e for e in events if e[2] == topic and e[1] == 'restored']
    if offset <= gate:
        assert not out, out
        return
    first = 0 if from_the_start else 100
    assert out and out[0][0] == first, events
    assert 'from what the cables give' in out[0][3] and 'left out' in out[0][3], out
    assert back and back[-1][0] == 200, events
    # Without the IMU the cables fix the attitude to about 2 deg, the position to 3 mm.
    twin = runs['invalid'][1]
    assert worst[0] <= 1.2 * twin[0] + 1e-3 and worst[1] <= 1.2 * twin[1] + 2e-3, (worst, twin)

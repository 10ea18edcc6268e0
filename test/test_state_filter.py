"""The state filter's compiled step (native/state_filter.hpp) against its equations written
out here in numpy, and what it is for: the twist from the forces, the unmodelled acceleration
learned as the bias."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hct_rov_control.dynamics import Payload, RigidBody
from hct_rov_control.kinematics import (actuator_wrench_at, pose_to_se3,
                                        quaternion_from_rotation, rotation_from_quaternion)
from hct_rov_control.state_filter import FilterSettings, StateFilter


def reference_step(s: FilterSettings, f: dict, t: float, oMb_meas: pin.SE3, sigma, accel,
                   rate) -> None:
    """The error-state Kalman step of state_filter.py's docstring, one 3-state block
    [position, velocity, bias] per world axis, on the state dict f (R, p, twist, bias, P, t)."""
    dt = t - f['t']
    a = accel + f['bias']
    v = f['twist']
    step = v * dt + 0.5 * a * dt * dt
    R = pin.exp3(step[3:]) @ f['R']
    p = f['p'] + step[:3]
    f['twist'] = v + a * dt
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    qa, qb = s.accel_noise ** 2, s.bias_noise ** 2
    Q = np.array([[qa * dt ** 3 / 3, qa * dt ** 2 / 2, 0.0], [qa * dt ** 2 / 2, qa * dt, 0.0],
                  [0.0, 0.0, qb * dt]])
    f['P'] = F @ f['P'] @ F.T + Q

    def update(row, y, r, axes):
        P = f['P'][axes]
        K = P[:, :, row] / (P[:, row, row] + r[axes])[:, None]
        dx = np.zeros((6, 3))
        dx[axes] = K * y[axes][:, None]
        f['P'][axes] = P - K[:, :, None] * P[:, row, :][:, None, :]
        return dx

    y = np.concatenate([oMb_meas.translation - p, pin.log3(oMb_meas.rotation @ R.T)])
    dx = update(0, y, np.maximum(sigma, s.min_sigma) ** 2, slice(0, 6))
    if rate is not None:
        y_w = np.zeros(6)
        y_w[3:] = rate - (f['twist'][3:] + dx[3:, 1])
        dx += update(1, y_w, np.full(6, s.rate_sigma ** 2), slice(3, 6))
    f['R'], f['p'] = pin.exp3(dx[3:, 0]) @ R, p + dx[:3, 0]
    f['twist'] = f['twist'] + dx[:, 1]
    f['bias'] = f['bias'] + dx[:, 2]
    f['t'] = t


def test_the_compiled_step_follows_the_filter_equations():
    rng = np.random.default_rng(3)
    s = FilterSettings()
    filt = StateFilter(s)
    start = pin.SE3(pin.exp3(np.r_[0.1, -0.2, 0.3]), np.r_[1.0, 2.0, 0.5])
    filt.reset(start, np.r_[0.1, 0.0, -0.05, 0.0, 0.02, 0.0], 0.0, np.full(6, 1e-3))
    ref = {'R': filt.oMb.rotation.copy(), 'p': filt.oMb.translation.copy(),
           'twist': filt.twist.copy(), 'bias': filt.bias.copy(), 'P': filt.P.copy(), 't': 0.0}
    t = 0.0
    for k in range(300):
        t += rng.uniform(0.005, 0.02)
        meas = pin.SE3(pin.exp3(rng.normal(scale=0.01, size=3)) @ ref['R'],
                       ref['p'] + rng.normal(scale=2e-3, size=3))
        sigma, accel = rng.uniform(1e-4, 5e-3, 6), rng.normal(scale=0.2, size=6)
        rate = None if k % 3 == 0 else rng.normal(scale=0.05, size=3)
        oMb, twist = filt.step(t, meas, sigma, accel, rate)
        reference_step(s, ref, t, meas, sigma, accel, rate)
        np.testing.assert_allclose(oMb.rotation, ref['R'], rtol=0, atol=1e-12)
        np.testing.assert_allclose(oMb.translation, ref['p'], rtol=0, atol=1e-12)
        np.testing.assert_allclose(twist, ref['twist'], rtol=0, atol=1e-10)
        np.testing.assert_allclose(filt.bias, ref['bias'], rtol=0, atol=1e-9)
        np.testing.assert_allclose(filt.P, ref['P'], rtol=1e-9, atol=1e-15)
    # A NaN rate is no rate.
    before = {'R': filt.oMb.rotation.copy(), 'p': filt.oMb.translation.copy(),
              'twist': filt.twist.copy(), 'bias': filt.bias.copy(), 'P': filt.P.copy(), 't': t}
    filt.step(t + 0.01, meas, sigma, accel, np.full(3, np.nan))
    reference_step(s, before, t + 0.01, meas, sigma, accel, None)
    np.testing.assert_allclose(filt.twist, before['twist'], rtol=0, atol=1e-10)


def test_the_step_on_an_estimate_is_its_conversions_and_the_step_to_the_bit(lirmm):
    """step_on_estimate compiles what the estimator did around step(): the measured pose
    from the estimate's angles, a_u from the load cells and thrusts, sigma from the
    covariance, the step, the quaternion published and the rotation read back from it, which
    the filter goes on from. The same bits, step after step (a replay depends on them)."""
    model = lirmm
    rng = np.random.default_rng(11)
    body = RigidBody(model, Payload(mass_in_water=15.0)).native
    compiled, spelled = StateFilter(), StateFilter()
    start = pose_to_se3(model.home)
    for filt in (compiled, spelled):
        filt.reset(start, np.zeros(6), 0.0, np.full(6, 1e-3))
    twist = np.zeros(6)
    t = 0.0
    for k in range(200):
        t += 0.01
        pose = model.home + np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3)]
        covariance = np.diag(rng.uniform(1e-8, 1e-5, 6))
        covariance[k % 6, k % 6] *= -1.0 if k % 7 == 0 else 1.0  # a negative variance: 0
        tensions, thrusts = rng.uniform(50, 400, model.m), rng.normal(0, 20, model.p)
        rate = None if k % 3 == 0 else (np.full(3, np.nan) if k % 5 == 0 else
                                        rng.normal(0, 0.02, 3))
        assert compiled.continues(t)
        measured, published, quaternion = compiled.step_on_estimate(
            t, pose, covariance, body, model.geometry, tensions, thrusts, twist, rate)
        # The estimator's path before the step was compiled, written out:
        oMb_meas = pose_to_se3(pose)
        accel = body.acceleration(oMb_meas.rotation, twist, actuator_wrench_at(
            model, oMb_meas.translation, oMb_meas.rotation, tensions, thrusts))
        sigma = np.sqrt(np.maximum(covariance.diagonal()[:6], 0.0))
        oMf, _ = spelled.step(t, oMb_meas, sigma, accel, rate)
        want_q = quaternion_from_rotation(oMf.rotation)
        spelled.oMb = pin.SE3(rotation_from_quaternion(*want_q), oMf.translation.copy())
        assert quaternion == want_q
        for got, want in ((measured.homogeneous, oMb_meas.homogeneous),
                          (published.homogeneous, spelled.oMb.homogeneous),
                          (compiled.oMb.homogeneous, spelled.oMb.homogeneous),
                          (compiled.twist, spelled.twist), (compiled.bias, spelled.bias),
                          (compiled.P, spelled.P)):
            np.testing.assert_array_equal(got, want)
        twist = compiled.twist.copy()
    assert not compiled.continues(t) and not compiled.continues(t + 0.6)


def test_an_unmodelled_acceleration_is_learned_as_the_bias_and_the_twist_follows():
    """The model says the vehicle floats still; it accelerates at 0.05 m/s^2 along x. Fed the
    exact poses at 100 Hz, the filter's bias finds the 0.05 and its twist the true speed."""
    filt = StateFilter()
    a_true, dt = 0.05, 0.01
    for k in range(1001):
        t = k * dt
        truth = pin.SE3(np.eye(3), np.r_[0.5 * a_true * t * t, 0.0, 0.0])
        oMb, twist = filt.step(t, truth, np.full(6, 1e-3), np.zeros(6), np.zeros(3))
    assert abs(filt.bias[0] - a_true) < 2e-3
    assert abs(twist[0] - a_true * t) < 2e-3
    assert np.max(np.abs(filt.bias[1:])) < 1e-9
    assert abs(oMb.translation[0] - 0.5 * a_true * t * t) < 1e-3

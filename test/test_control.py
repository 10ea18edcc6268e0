"""Feedforward (eq. 1 on a pinocchio free-flyer) and the SE(3) PD of the control law."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.control import ControlLaw, Gains, pose_error
from hct_rov_control.dynamics import (Payload, RigidBody, added_mass_coriolis, hydrostatic_wrench,
                                      payload_wrench, required_wrench)
from hct_rov_control.kinematics import pose_to_se3, rotate_wrench, rotation
from hct_rov_control.model import model_from_parameters

ZERO = np.zeros(6)


def test_neutral_vehicle_at_rest_needs_no_wrench(lirmm):
    w = required_wrench(RigidBody(lirmm), pose_to_se3(lirmm.home), ZERO, ZERO)
    np.testing.assert_allclose(w, 0.0, atol=1e-9)


def test_payload_weight_is_supported_at_the_gripper(lirmm):
    pose = lirmm.home.copy()
    pose[3] = 0.2  # rolled: the gripper is off the vertical through the origin
    oMb = pose_to_se3(pose)
    w = required_wrench(RigidBody(lirmm, Payload(15.0)), oMb, ZERO, ZERO)
    force = np.r_[0.0, 0.0, 15.0 * 9.81]
    np.testing.assert_allclose(w[:3], force)
    np.testing.assert_allclose(w[3:], np.cross(oMb.rotation @ lirmm.vehicle.gripper, force))


def test_linear_and_angular_acceleration_go_through_the_full_inertia(lirmm):
    oMb = pose_to_se3(lirmm.home)
    body = RigidBody(lirmm)
    w = required_wrench(body, oMb, ZERO, np.r_[0.3, -0.2, 0.1, 0, 0, 0])
    np.testing.assert_allclose(w[:3], 76.35 * np.r_[0.3, -0.2, 0.1])
    np.testing.assert_allclose(w[3:], 0.0, atol=1e-9)
    alpha = np.r_[0.1, 0.2, -0.3]
    w = required_wrench(body, oMb, ZERO, np.r_[0, 0, 0, alpha])
    R = oMb.rotation
    np.testing.assert_allclose(w[3:], R @ lirmm.vehicle.inertia @ R.T @ alpha, atol=1e-9)


def test_the_compiled_wrench_is_pinocchios_rnea_plus_added_mass_damping_and_statics(lirmm):
    """required_wrench (hct_rov_control/native/dynamics.hpp) against eq. 1 composed here from
    pin.rnea, on a body with every term: added mass, both dampings, a payload's inertia."""
    params = {**lirmm.parameters, 'vehicle.added_mass': [40.0, 50.0, 60.0, 3.0, 3.0, 2.0],
              'vehicle.damping_linear': [20.0, 25.0, 30.0, 4.0, 4.0, 3.0],
              'vehicle.damping_quadratic': [120.0, 150.0, 180.0, 8.0, 8.0, 6.0]}
    model = model_from_parameters(params)
    rng = np.random.default_rng(7)
    for payload in (Payload(), Payload(250.0, 30.0)):
        body = RigidBody(model, payload)
        for _ in range(5):
            oMb = pin.SE3(pin.exp3(rng.normal(scale=0.4, size=3)), rng.normal(size=3))
            twist, accel, d = rng.normal(size=(3, 6))
            R = oMb.rotation
            nu = np.r_[R.T @ twist[:3], R.T @ twist[3:]]
            nu_dot = np.r_[R.T @ accel[:3] - np.cross(nu[3:], nu[:3]), R.T @ accel[3:]]
            tau = pin.rnea(body.pin_model, body.pin_data, pin.SE3ToXYZQUAT(oMb), nu, nu_dot) + \
                body.added_mass @ nu_dot + added_mass_coriolis(body.added_mass, nu) + \
                body.damping(nu)
            expected = rotate_wrench(R, tau) - hydrostatic_wrench(model, R) - \
                payload_wrench(model, R, payload) - d
            np.testing.assert_allclose(required_wrench(body, oMb, twist, accel, d), expected,
                                       rtol=0, atol=1e-9)
            # The forward dynamics the state filter predicts with invert it.
            a = body.native.acceleration(R, twist, expected + d)
            np.testing.assert_allclose(a, accel, rtol=0, atol=1e-9)
        # A payload weighed to another mass shares the model: only the static load changes.
        heavier = body.with_payload(Payload(payload.mass_in_water + 10.0, payload.inertial_mass))
        assert heavier.pin_model is body.pin_model
        np.testing.assert_allclose(
            required_wrench(heavier, oMb, ZERO, ZERO) - required_wrench(body, oMb, ZERO, ZERO),
            -payload_wrench(model, R, Payload(10.0)), atol=1e-9)


def test_spinning_body_needs_the_gyroscopic_moment(lirmm):
    oMb = pose_to_se3(lirmm.home)
    omega = np.r_[0.3, 0.0, 0.5]
    w = required_wrench(RigidBody(lirmm), oMb, np.r_[0, 0, 0, omega], ZERO)
    I_w = oMb.rotation @ lirmm.vehicle.inertia @ oMb.rotation.T
    np.testing.assert_allclose(w[3:], np.cross(omega, I_w @ omega), atol=1e-9)


def test_buoyancy_and_com_offsets_make_a_righting_moment(lirmm):
    params = dict(lirmm.parameters)
    params['vehicle.com'] = [0.0, 0.0, -0.05]
    params['vehicle.displaced_mass'] = 80.0
    model = model_from_parameters(params)
    w = required_wrench(RigidBody(model), pose_to_se3([1, 1, 0.5, 0.3, 0, 0]), ZERO, ZERO)
    # Net buoyancy 3.65 kg up: the actuators must push down.
    assert w[2] == pytest.approx(-(80.0 - 76.35) * 9.81)
    # Rolled +0.3 with the COM below the origin: gravity rights it (negative x moment), so the
    # actuators must hold it with a positive one.
    assert w[3] > 0


def test_pd_on_se3_pushes_toward_the_reference(lirmm):
    law = ControlLaw(lirmm, Gains(kp=np.full(6, 2.0), kd=np.full(6, 3.0)))
    oMb = pose_to_se3(lirmm.home)
    ref = pose_to_se3(lirmm.home + np.r_[0.1, 0, 0, 0, 0, 0])
    w, err = law.wrench(oMb, ZERO, ref, ZERO, ZERO)
    np.testing.assert_allclose(w[:3], 76.35 * 2.0 * np.r_[0.1, 0, 0], atol=1e-9)
    assert err.position_norm == pytest.approx(0.1)


def test_yaw_error_across_pi_takes_the_short_way():
    a = pin.SE3(rotation([0, 0, np.pi - 0.05]), np.zeros(3))
    b = pin.SE3(rotation([0, 0, -np.pi + 0.05]), np.zeros(3))
    e = pose_error(b, a)
    np.testing.assert_allclose(e[3:], [0, 0, 0.1], atol=1e-12)


def test_payload_change_at_run_time(lirmm):
    law = ControlLaw(lirmm)
    oMb = pose_to_se3(lirmm.home)
    w0, _ = law.wrench(oMb, ZERO, oMb, ZERO, ZERO)
    law.set_payload(Payload(250.0))
    w1, _ = law.wrench(oMb, ZERO, oMb, ZERO, ZERO)
    assert w1[2] - w0[2] == pytest.approx(250 * 9.81)


def _law_in_numpy(law, oMb, twist, oMref, ref_twist, ref_accel, disturbance):
    """The module docstring's equations, in numpy: the compiled law's specification."""
    g = law.gains
    e = np.r_[oMref.translation - oMb.translation,
              pin.log3(oMref.rotation @ oMb.rotation.T)]
    approach = g.kp / g.kd * e

    def capped(v, limit):
        norm = np.linalg.norm(v)
        return v if norm <= limit else v * (limit / norm)

    v_cmd = ref_twist + np.r_[capped(approach[:3], g.max_approach_speed),
                              capped(approach[3:], g.max_approach_rate)]
    a_cmd = ref_accel + g.kd * (v_cmd - twist)
    return required_wrench(law.body, oMb, twist, a_cmd, disturbance), e, ref_twist - twist


@pytest.mark.parametrize('trial', range(40))
def test_the_compiled_law_is_its_equations(lirmm, trial):
    """Random poses, twists, gains and payloads, near the reference (the caps idle) and far
    from it (both caps active): the compiled law gives the docstring's equations to 1e-9."""
    rng = np.random.default_rng(trial)
    gains = Gains(kp=rng.uniform(0.5, 50.0, 6), kd=rng.uniform(0.5, 20.0, 6),
                  max_approach_speed=rng.uniform(0.05, 0.5), max_approach_rate=rng.uniform(0.05, 1.0),
                  max_cable_speed=100.0)  # (the reference's cap: its own test)
    law = ControlLaw(lirmm, gains, Payload(float(rng.uniform(0.0, 250.0))))
    oMb = pin.SE3.Random()
    far = trial % 2 == 0
    step = np.r_[rng.normal(0, 0.5 if far else 1e-3, 3), rng.normal(0, 0.8 if far else 1e-3, 3)]
    oMref = pin.SE3(pin.exp3(step[3:]) @ oMb.rotation, oMb.translation + step[:3])
    twist, ref_twist, ref_accel, d = (rng.normal(0, 0.2, 6) for _ in range(4))
    disturbance = None if trial % 3 == 0 else 50.0 * d
    wrench, error = law.wrench(oMb, twist, oMref, ref_twist, ref_accel, disturbance)
    w, e, de = _law_in_numpy(law, oMb, twist, oMref, ref_twist, ref_accel, disturbance)
    np.testing.assert_allclose(error.pose, e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(error.twist, de, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wrench, w, rtol=1e-12, atol=1e-9)


def test_far_from_the_reference_the_law_asks_for_the_approach_speed(lirmm):
    """2 m off in x at rest: the commanded velocity is the 0.1 m/s cap, so the wrench is the
    mass times kd times the cap (the added mass in x counts), not kp times 2 m."""
    law = ControlLaw(lirmm, Gains(kp=np.full(6, 9.0), kd=np.full(6, 6.0)))
    oMb = pose_to_se3(lirmm.home)
    ref = pose_to_se3(lirmm.home + np.r_[2.0, 0, 0, 0, 0, 0])
    w, _ = law.wrench(oMb, ZERO, ref, ZERO, ZERO)
    mass_x = law.body.mass_matrix()[0, 0]
    accel = 6.0 * 0.1  # kd * max_approach_speed
    assert w[0] == pytest.approx(mass_x * accel, rel=1e-9)
    np.testing.assert_allclose(w[1:3], 0.0, atol=1e-9)


@pytest.mark.parametrize('trial', range(6))
def test_a_reference_twist_beyond_the_winches_pay_out_is_scaled_down_to_it(lirmm, trial):
    """Random poses and reference twists from 0.01 to 50 m/s: no cable's rate under the
    reference's twist exceeds what `max_cable_speed` leaves after the approach's speeds, and
    the law then gives what it gives on that twist (its acceleration scaled alike); a twist
    within the budget is left as it is."""
    from hct_rov_control.kinematics import length_jacobian_twist, wrench_matrices

    rng = np.random.default_rng(trial)
    gains = Gains(kp=np.full(6, 9.0), kd=np.full(6, 6.0), max_cable_speed=0.5)
    law = ControlLaw(lirmm, gains)
    reach = np.max(np.linalg.norm(lirmm.cables.attachments, axis=1))
    budget = 0.5 - gains.max_approach_speed - gains.max_approach_rate * reach
    for _ in range(50):
        pose = lirmm.home + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.2, 0.2, 3)]
        oMb = pose_to_se3(pose)
        direction = rng.normal(size=6)
        ref_twist = direction / np.linalg.norm(direction) * 10 ** rng.uniform(-2, np.log10(50))
        ref_accel = rng.normal(0, 1.0, 6)
        scale = law.cable_speed_scale(ref_twist)
        _, W_c, _ = wrench_matrices(lirmm, pose)
        rates = length_jacobian_twist(W_c) @ (scale * ref_twist)
        assert np.max(np.abs(rates)) <= budget + 1e-12
        bound = np.linalg.norm(ref_twist[:3]) + reach * np.linalg.norm(ref_twist[3:])
        assert scale == (1.0 if bound <= budget else pytest.approx(budget / bound, rel=1e-12))
        wrench, _ = law.wrench(oMb, ZERO, oMb, ref_twist, ref_accel)
        uncapped = ControlLaw(lirmm, Gains(kp=gains.kp, kd=gains.kd, max_cable_speed=100.0))
        expected, _ = uncapped.wrench(oMb, ZERO, oMb, scale * ref_twist, scale * ref_accel)
        np.testing.assert_allclose(wrench, expected, rtol=1e-12, atol=1e-9)

"""Rigid-body and hydrostatic terms of eq. 1, on a pinocchio free-flyer.

    M nu_dot + C(nu) nu + D(nu) nu + g(gamma) = tau_a + tau_ext

Sign convention, kept here and nowhere else: `required_wrench` returns tau_a, the wrench the
actuators must apply, in world axes with the moment about the body origin [N, N m]:

    tau_a = M a + C(v) v + D(v) v + g(gamma) - w_ext,

where g(gamma) is minus the weight-and-buoyancy wrench and w_ext holds the payload's weight in
water at the gripper and any disturbance. Twists and accelerations passed in are world axes:
[linear velocity of the body origin; angular velocity] and their classical time derivatives.
"""

from __future__ import annotations

import copy

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hct_rov_control import _native
from hct_rov_control.kinematics import cross3
from hct_rov_control.model import HctRovModel
from hct_rov_control.records import fast_init

FloatArray = np.ndarray
_Z = np.array([0.0, 0.0, 1.0])
_ZERO6 = np.zeros(6)




def max_lift_kg(model) -> float:
    """The most mass in water any pose could carry [kg]: every cable at its rating and every
    thruster at its largest thrust, all pulling straight up (no pose reaches it). A payload
    beyond it is no object this vehicle could be holding: a reading to refuse, not a case
    for the capacity model (5000 kg on the `payload` topic took the simulated cables to
    34.8 kN)."""
    thrust = np.maximum(np.abs(model.thrusters.force_min), np.abs(model.thrusters.force_max))
    return float(np.sum(model.cables.tension_max) + np.sum(thrust)) / model.gravity

@fast_init
@dataclass(frozen=True)
class Payload:
    """An object held at the gripper.

    Attributes:
        mass_in_water: weight in water divided by g [kg] (the paper's 15 kg and 250 kg).
        inertial_mass: mass that resists acceleration [kg] (dry mass plus entrained water);
            the paper neglects it, so the default is 0.
    """

    mass_in_water: float = 0.0
    inertial_mass: float = 0.0


NO_PAYLOAD = Payload()


def free_flyer(model: HctRovModel, payload: Payload = NO_PAYLOAD) -> pin.Model:
    """A pinocchio free-flyer whose body frame is `base_link`, with the vehicle's inertia
    (Table 1) at its COM and the payload's inertial mass as a point at the gripper."""
    fm = pin.Model()
    fm.name = 'hct_rov'
    joint = fm.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), 'base_link')
    v = model.vehicle
    inertia = pin.Inertia(v.mass, v.com.copy(), v.inertia.copy())
    if payload.inertial_mass > 0.0:
        inertia = inertia + pin.Inertia(payload.inertial_mass, v.gripper.copy(), np.zeros((3, 3)))
    fm.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
    fm.gravity = pin.Motion.Zero()  # weight and buoyancy are applied at their own points
    return fm


def configuration(oMb: pin.SE3) -> FloatArray:
    """Free-flyer q (7,) [x, y, z, qx, qy, qz, qw] of a body placement."""
    return pin.SE3ToXYZQUAT(oMb)


class RigidBody:
    """Inertial, Coriolis and damping terms of the vehicle (and payload) in body coordinates.

    `native`: the compiled body (hct_rov_control/native/dynamics.hpp) that `required_wrench`
    evaluates and the simulated plant integrates."""

    def __init__(self, model: HctRovModel, payload: Payload = NO_PAYLOAD) -> None:
        self.model = model
        self.payload = payload
        self.pin_model = free_flyer(model, payload)
        self.pin_data = self.pin_model.createData()
        v = model.vehicle
        self.added_mass = v.added_mass
        self._has_added_mass = bool(np.any(v.added_mass))
        self._damping_linear = v.damping_linear
        self._damping_quadratic = v.damping_quadratic
        self._has_damping = bool(np.any(v.damping_linear) or np.any(v.damping_quadratic))
        self._mass_matrix: FloatArray | None = None
        self._q0 = pin.neutral(self.pin_model)
        self._zero = np.zeros(6)
        inertia = self.pin_model.inertias[1]
        #: weight, buoyancy and the payload along world z [N], and their lever sum [N m]
        self.static_load = static_load(model, payload)
        self.native = _native.Body(self.mass_matrix(), inertia.mass, inertia.lever,
                                   inertia.inertia, self.added_mass, self._damping_linear,
                                   self._damping_quadratic, *self.static_load)

    def with_payload(self, payload: Payload) -> 'RigidBody':
        """This body holding `payload`: the same pinocchio model (shared, not rebuilt) when
        its inertial mass is this one's, since the mass in water only weighs at the gripper
        (a weighed payload changes by grams every step)."""
        if payload == self.payload:
            return self
        if payload.inertial_mass != self.payload.inertial_mass:
            return RigidBody(self.model, payload)
        body = copy.copy(self)
        body.payload = payload
        body.static_load = static_load(self.model, payload)
        body.native = self.native.with_static(*body.static_load)
        return body

    def mass_matrix(self, q: FloatArray | None = None) -> FloatArray:
        """M (6, 6) in body coordinates, rigid body plus added mass.

        For a single free body it does not depend on the configuration q; it is computed once.
        """
        if self._mass_matrix is None:
            M = pin.crba(self.pin_model, self.pin_data, pin.neutral(self.pin_model))
            self._mass_matrix = np.triu(M) + np.triu(M, 1).T + self.added_mass
            self._mass_matrix.setflags(write=False)
        return self._mass_matrix

    def coriolis(self, nu: FloatArray) -> FloatArray:
        """C_RB(nu) nu (6,) of the rigid body, body coordinates (configuration-free too)."""
        return pin.rnea(self.pin_model, self.pin_data, self._q0, nu, self._zero)

    def hydrodynamics(self, nu_r: FloatArray) -> FloatArray:
        """C_A(nu_r) nu_r + D(nu_r) nu_r (6,), or zeros without added mass and damping."""
        out = self._zero
        if self._has_added_mass:
            out = out + added_mass_coriolis(self.added_mass, nu_r)
        if self._has_damping:
            out = out + self.damping(nu_r)
        return out

    def damping(self, nu: FloatArray) -> FloatArray:
        """D(nu) nu (6,): linear plus quadratic, body axes, opposing the motion."""
        return (self._damping_linear + self._damping_quadratic * np.abs(nu)) * nu


def added_mass_coriolis(M_A: FloatArray, nu: FloatArray) -> FloatArray:
    """C_A(nu) nu for added mass M_A (Fossen 2011, eq. 6.43): [w x p1; v x p1 + w x p2]."""
    p = M_A @ nu
    v, w = nu[:3], nu[3:]
    return np.concatenate([cross3(w, p[:3]), cross3(v, p[:3]) + cross3(w, p[3:])])


def hydrostatic_wrench(model: HctRovModel, R: FloatArray) -> FloatArray:
    """Weight at the COM plus buoyancy at the COB, world axes, about the body origin (6,)."""
    v = model.vehicle
    weight = -v.mass * model.gravity * _Z
    buoyancy = v.displaced_mass * model.gravity * _Z
    return np.concatenate([weight + buoyancy,
                           cross3(R @ v.com, weight) + cross3(R @ v.cob, buoyancy)])


def payload_wrench(model: HctRovModel, R: FloatArray, payload: Payload) -> FloatArray:
    """The payload's weight in water acting at the gripper, world axes, about the body origin."""
    force = -payload.mass_in_water * model.gravity * _Z
    return np.concatenate([force, cross3(R @ model.vehicle.gripper, force)])


def static_load(model: HctRovModel, payload: Payload) -> tuple[float, FloatArray]:
    """Weight, buoyancy and the payload's weight in water all act along world z at body-fixed
    points (COM, COB, gripper): their wrench is [F z; (R v) x z], hydrostatic_wrench +
    payload_wrench, from the force F [N] and the lever sum v = sum f_i r_i [N m] returned."""
    v, g = model.vehicle, model.gravity
    force = (v.displaced_mass - v.mass - payload.mass_in_water) * g
    lever_sum = (-v.mass * g * v.com + v.displaced_mass * g * v.cob
                 - payload.mass_in_water * g * v.gripper)
    return force, lever_sum


def static_load_holding(model: HctRovModel) -> _native.StaticLoad:
    """`static_load` compiled for a body that only weighs its payload (the estimator's):
    `.holding(body, kg)` is `body` under kg [kg] in water at the gripper. The empty vehicle's
    lever sum is computed here as above, and the payload's part in the same order (the same
    bits: test_estimation.py's screening test holds them to `RigidBody.static_load`)."""
    v, g = model.vehicle, model.gravity
    return _native.StaticLoad(v.displaced_mass - v.mass, g,
                              -v.mass * g * v.com + v.displaced_mass * g * v.cob, v.gripper)


def required_wrench(body: RigidBody, oMb: pin.SE3, twist: FloatArray, accel: FloatArray,
                    disturbance: FloatArray | None = None) -> FloatArray:
    """tau_a (6,): the actuator wrench that gives the vehicle `accel` at `oMb` moving at `twist`.

    Args:
        body: rigid body with the current payload.
        oMb: body placement.
        twist: world-axes twist [v; omega] [m/s, rad/s].
        accel: world-axes classical acceleration [m/s^2, rad/s^2].
        disturbance: known external wrench (world axes, about the body origin), if any.
    """
    return body.native.required_wrench(oMb.rotation, twist, accel,
                                       _ZERO6 if disturbance is None else disturbance)

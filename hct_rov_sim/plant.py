"""The vehicle's rigid-body dynamics (paper eq. 1) integrated on SE(3) with pinocchio.

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(gamma) = tau_a + tau_ext

M is the free-flyer's rigid-body inertia (Table 1, plus the payload's inertial mass at the
gripper) plus the 6x6 added mass; nu is the body-frame twist, nu_r = nu - (water current in
body axes). tau_ext holds the payload's weight in water, a configurable disturbance (constant
plus sinusoidal waves) and stiff contacts with the pool floor and walls. Buoyancy falls as the
hull (a box of `sim.hull_size` at `sim.hull_center`) breaches the water surface (`environment.surface_height`).
The plant's hydrodynamic damping is its own (`sim.damping_*`, plausible values, assumed): the
controller's model may neglect it, as the paper does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.dynamics import NO_PAYLOAD, Payload, RigidBody, configuration
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import pose_to_se3, rotate_wrench, se3_to_pose
from hct_rov_control.model import HctRovModel, ranged_number

FloatArray = np.ndarray
_NO_WRENCH = np.zeros(6)
_NO_WRENCH.setflags(write=False)


@dataclass(frozen=True)
class Environment:
    """What the water and the pool do to the vehicle.

    Attributes:
        current: water velocity in the world frame [m/s] (3,).
        disturbance: constant external wrench, world axes about the body origin [N, N m] (6,).
        wave_amplitude: amplitude of a sinusoidal wrench, world axes [N, N m] (6,).
        wave_period: its period [s].
        floor_z: height of the stiff floor contact for the body origin [m].
        floor_stiffness: [N/m]; floor_damping: [N s/m] (the walls' too).
        walls: [x_min, x_max, y_min, y_max] the body origin stays within [m] (pool walls).
        hull_size: the box hull's [length, width, height] [m].
        hull_center: its centre in base_link [m] (3,).
        surface_z: the water surface's height [m]; above it the hull displaces no water.
    """

    current: FloatArray = field(default_factory=lambda: np.zeros(3))
    disturbance: FloatArray = field(default_factory=lambda: np.zeros(6))
    wave_amplitude: FloatArray = field(default_factory=lambda: np.zeros(6))
    wave_period: float = 4.0
    floor_z: float = -0.5
    floor_stiffness: float = 2e5
    floor_damping: float = 5e3
    walls: FloatArray = field(default_factory=lambda: np.array([-np.inf, np.inf, -np.inf, np.inf]))
    hull_size: FloatArray = field(default_factory=lambda: np.array([0.9, 0.9, 0.6]))
    hull_center: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, -0.31]))
    surface_z: float = np.inf

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'Environment':
        d = Environment()

        def vec(name: str, default: FloatArray) -> FloatArray:
            value = params.get(name, default)
            arr = np.asarray(value, dtype=float) if isinstance(value, (list, tuple, np.ndarray)) \
                else None
            if arr is None or arr.shape != default.shape or not np.all(np.isfinite(arr)):
                raise ModelError(name, value, f'expected {default.size} finite numbers')
            return arr

        def num(name: str, default: float, positive: bool = False) -> float:
            value = ranged_number(params, name, default)
            if positive and value <= 0:
                raise ModelError(name, value, 'expected a finite number > 0')
            return value

        return Environment(
            current=vec('sim.current', d.current),
            disturbance=vec('sim.disturbance', d.disturbance),
            wave_amplitude=vec('sim.wave_amplitude', d.wave_amplitude),
            wave_period=num('sim.wave_period', d.wave_period, positive=True),
            floor_z=num('sim.floor_z', d.floor_z),
            floor_stiffness=num('sim.floor_stiffness', d.floor_stiffness, positive=True),
            floor_damping=num('sim.floor_damping', d.floor_damping),
            walls=_walls(vec('sim.walls', d.walls) if 'sim.walls' in params else d.walls),
            hull_size=vec('sim.hull_size', d.hull_size),
            hull_center=vec('sim.hull_center', d.hull_center),
            surface_z=num('environment.surface_height', d.surface_z)
            if 'environment.surface_height' in params else d.surface_z)

    def external_wrench(self, t: float) -> FloatArray:
        """Disturbance plus waves at time t [s] (world axes, about the body origin)."""
        if not self.wave_amplitude.any():
            return self.disturbance
        return self.disturbance + self.wave_amplitude * math.sin(2 * math.pi * t / self.wave_period)


class Plant:
    """State and integration of the vehicle.

    Attributes:
        oMb: body placement (pinocchio SE3).
        nu: body-frame twist [v; omega] [m/s, rad/s].
        t: simulated time [s].
    """

    def __init__(self, model: HctRovModel, environment: Environment | None = None,
                 pose: FloatArray | None = None) -> None:
        self.model = model
        self.env = environment or Environment()
        self.set_payload(NO_PAYLOAD)
        self.oMb = pose_to_se3(model.home if pose is None else pose)
        self.nu: np.ndarray = np.zeros(6)
        self.t = 0.0
        self.nu_dot = np.zeros(6)

    body: RigidBody

    @property
    def payload(self) -> Payload:
        return self.body.payload

    def set_payload(self, payload: Payload) -> None:
        """Attach (or detach, with `Payload()`) an object at the gripper."""
        self.body = RigidBody(self.model, payload)
        self._M_inv = np.linalg.inv(self.body.mass_matrix())
        # Weight, buoyancy and the payload all act along world z at body-fixed points, so their
        # wrench is [F z ; (R v) x z] with F and v fixed per payload (dynamics.static_load).
        self._vertical_force, self._lever_sum = self.body.static_load

    @property
    def pose(self) -> FloatArray:
        return se3_to_pose(self.oMb)

    @property
    def twist_world(self) -> FloatArray:
        """[v; omega] of the body origin in world axes."""
        R = self.oMb.rotation
        return rotate_wrench(R, self.nu)  # the same re-expression as for a wrench

    def energy(self) -> float:
        """Kinetic (rigid body plus added mass) plus potential (weight minus buoyancy) [J]."""
        q = configuration(self.oMb)
        M = self.body.mass_matrix(q)
        v = self.model.vehicle
        com = self.oMb.act(v.com)
        cob = self.oMb.act(v.cob)
        g = self.model.gravity
        potential = g * (v.mass * com[2] - v.displaced_mass * cob[2] +
                         self.payload.mass_in_water * self.oMb.act(v.gripper)[2])
        return 0.5 * float(self.nu @ M @ self.nu) + potential

    def floor_wrench(self) -> FloatArray:
        """Unilateral stiff contacts keeping the body origin above `floor_z` and inside the
        walls."""
        env = self.env
        p = self.oMb.translation
        # Penetration of each contact: floor (+z), walls (+x, -x, +y, -y).
        depths = (env.floor_z - p[2], env.walls[0] - p[0], p[0] - env.walls[1],
                  env.walls[2] - p[1], p[1] - env.walls[3])
        if max(depths) <= 0.0:
            return _NO_WRENCH
        v = self.twist_world
        out = np.zeros(6)
        for depth, axis, sign in zip(depths, (2, 0, 0, 1, 1), (1.0, 1.0, -1.0, 1.0, -1.0)):
            if depth > 0.0:
                push = env.floor_stiffness * depth - env.floor_damping * sign * v[axis]
                out[axis] += sign * max(0.0, push)
        return out

    def submerged_fraction(self) -> float:
        """Share [0, 1] of the box hull under the surface (upright hull; the tilt the vehicle
        may take, 0.35 rad, changes it little)."""
        h = float(self.env.hull_size[2])
        bottom = float(self.oMb.act(self.env.hull_center)[2]) - 0.5 * h
        return min(1.0, max(0.0, (self.env.surface_z - bottom) / h))

    def step(self, dt: float, actuator_wrench: FloatArray) -> None:
        """Advance by dt [s] under the actuators' wrench (world axes, about the body origin).

        Semi-implicit Euler on the Lie group: nu_{k+1} = nu_k + dt nu_dot(q_k, nu_k), then
        q_{k+1} = integrate(q_k, dt nu_{k+1}) with `pin.integrate`.
        """
        R = self.oMb.rotation
        r = R @ self._lever_sum
        static = np.array([0.0, 0.0, self._vertical_force, r[1], -r[0], 0.0])  # (R v) x z
        dry = 1.0 - self.submerged_fraction()
        if dry > 0.0:  # the breached share of the hull displaces nothing
            lost = dry * self.model.vehicle.displaced_mass * self.model.gravity
            rc = R @ self.model.vehicle.cob
            static -= np.array([0.0, 0.0, lost, rc[1] * lost, -rc[0] * lost, 0.0])
        external = static + self.env.external_wrench(self.t) + self.floor_wrench() + \
            actuator_wrench
        tau = rotate_wrench(R.T, external)
        body = self.body
        # Hydrodynamic terms act on the velocity relative to the water.
        nu_r = self.nu.copy()
        nu_r[:3] -= R.T @ self.env.current
        self.nu_dot = self._M_inv @ (tau - body.coriolis(self.nu) - body.hydrodynamics(nu_r))
        self.nu = self.nu + dt * self.nu_dot
        q_next = pin.integrate(body.pin_model, configuration(self.oMb), self.nu * dt)
        self.oMb = pin.XYZQUATToSE3(q_next)
        self.t += dt


def _walls(walls: FloatArray) -> FloatArray:
    if not (walls[0] < walls[1] and walls[2] < walls[3]):
        raise ModelError('sim.walls', walls.tolist(), 'expected [x_min, x_max, y_min, y_max] '
                         'with x_min < x_max and y_min < y_max [m]')
    return walls

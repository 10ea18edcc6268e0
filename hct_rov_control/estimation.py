"""Forward kinetostatics: the vehicle pose from winch encoders and load cells (paper eq. 10,
done as a weighted nonlinear least squares with analytic Jacobians).

Unknowns: the pose oMb (updated on SE(3): p += dp, R = exp(dtheta) R, world axes), the cable
tensions t and the thruster forces f. Residuals, each divided by its sensor's noise:

- cable lengths:  l_i(pose) - L_i (1 + t_i / EA)   (encoders give the paid-out, unstretched L_i);
                  for a cable whose load cell reads slack, only the excess l_i > L_i counts
- equilibrium:    W(pose) [t; f] - tau_a(pose)      (tau_a from `dynamics.required_wrench`)
- priors:         t - t_load_cells,  f - f_commanded
- optional:       log3(R_imu' R) (IMU), z - z_depth (depth sensor)

With 4 cables the lengths fix only 4 of the 6 pose coordinates; the equilibrium (which ties the
tensions' directions to the geometry) and the IMU close the gap. Levenberg-Marquardt, warm
started from the previous estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from hct_rov_control.dynamics import NO_PAYLOAD, Payload, RigidBody, required_wrench
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import fill_wrench_matrix_at, pose_to_se3, se3_to_pose
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray


def _solve_spd(A: FloatArray, b: FloatArray) -> FloatArray:
    """A^-1 b for a symmetric positive definite A: LAPACK's Cholesky solve (dposv), a fifth
    of np.linalg.solve's call cost on this 18x18 system; LU when A is not definite."""
    _, x, info = dposv(A, b)
    return x if info == 0 else np.linalg.solve(A, b)


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class EstimateStatus(str, Enum):
    OK = 'ok'
    ILL_CONDITIONED = 'ill_conditioned'
    SLACK_CABLE_EXCLUDED = 'slack_cable_excluded'
    SENSOR_EXCLUDED = 'sensor_excluded'
    DIVERGED = 'diverged'


@dataclass(frozen=True)
class EstimatorSettings:
    """Noise (one standard deviation) of each residual, and solver settings."""

    encoder_sigma: float = 1.2e-4        #: [m] noise and quantisation of the encoders
    load_cell_sigma: float = 2.0         #: [N]
    thrust_sigma: float = 1.0            #: [N] commanded vs produced thrust
    force_sigma: float = 20.0            #: [N] unmodelled force (dynamics, lag) in the equilibrium
    moment_sigma: float = 5.0            #: [N m] unmodelled moment
    imu_sigma: float = 1.75e-3           #: [rad]
    depth_sigma: float = 2e-3            #: [m]
    axial_stiffness: float = 1.2e6       #: cable EA [N]; inf ignores the stretch
    slack_tension: float = 0.5           #: below this load-cell reading a cable is slack [N]
    max_iterations: int = 20
    tolerance: float = 1e-9              #: on the step's norm, relative to the unknowns'
    ill_conditioned: float = 1e8         #: condition number of the weighted pose Jacobian
    #: a position 1-sigma above this [m] is ill_conditioned too: too few taut cables fix the
    #: pose (one cable left: ~0.4 m), however well the solver converged
    max_position_sigma: float = 0.02

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'EstimatorSettings':
        d = EstimatorSettings()
        values = {}
        for name in ('encoder_sigma', 'load_cell_sigma', 'thrust_sigma', 'force_sigma',
                     'moment_sigma', 'imu_sigma', 'depth_sigma', 'axial_stiffness',
                     'slack_tension', 'tolerance', 'ill_conditioned', 'max_position_sigma'):
            key = f'estimator.{name}'
            value = params.get(key, getattr(d, name))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    math.isnan(value) or value <= 0:
                raise ModelError(key, value, 'expected a number > 0')
            values[name] = float(value)
        iterations = params.get('estimator.max_iterations', d.max_iterations)
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ModelError('estimator.max_iterations', iterations, 'expected an integer >= 1')
        return EstimatorSettings(**values, max_iterations=iterations)


@dataclass(frozen=True)
class Measurement:
    """What the estimator gets at one instant.

    Attributes:
        lengths: paid-out cable lengths from the encoders [m] (m,).
        tensions: load cells [N] (m,).
        thrusts: commanded thruster forces [N] (p,).
        payload_kg: mass in water at the gripper [kg].
        imu_rpy: orientation from the IMU [rad] (3,), or None.
        imu_rotation: the same as a rotation matrix, or None (takes precedence).
        depth: height of the body origin [m], or None.
        twist, accel: world-axes velocity and acceleration for the inertial term (default 0).
        released: cables commanded slack (winch MODE_SLACK: left out of the allocation, or rov
            mode) (m,) bool, or None. Such a drum free-spools or the cable is gone: its length
            and tension say nothing about the pose, so both are left out and its tension is 0,
            whatever the load cell's noise reads.
    """

    lengths: FloatArray
    tensions: FloatArray
    thrusts: FloatArray
    payload_kg: float = 0.0
    imu_rpy: FloatArray | None = None
    imu_rotation: FloatArray | None = None
    depth: float | None = None
    twist: FloatArray | None = None
    accel: FloatArray | None = None
    released: Sequence[bool] | None = None


@dataclass(frozen=True)
class Estimate:
    """The solution: pose (6,) [m, rad], its 6x6 covariance (world-axes position and rotation
    vector), tensions and thrusts, residual norm (weighted), iterations, condition number of
    the pose block, status and the cables whose length was excluded (slack)."""

    pose: FloatArray
    covariance: FloatArray
    tensions: FloatArray
    thrusts: FloatArray
    residual: float
    iterations: int
    condition_number: float
    status: EstimateStatus
    excluded_cables: tuple[str, ...]
    #: sensor channels left out for reading NaN, inf or out of range, e.g. "encoder:cable2"
    missing_channels: tuple[str, ...] = ()

    @property
    def usable(self) -> bool:
        """Fit to control on: neither diverged nor ill-conditioned."""
        return self.status not in (EstimateStatus.DIVERGED, EstimateStatus.ILL_CONDITIONED)

    def as_dict(self) -> dict[str, Any]:
        return {'pose': self.pose.tolist(), 'covariance': self.covariance.tolist(),
                'status': self.status.value, 'iterations': self.iterations,
                'residual': self.residual, 'condition_number': self.condition_number,
                'tensions': self.tensions.tolist(), 'thrusts': self.thrusts.tolist(),
                'excluded_cables': list(self.excluded_cables),
                'missing_channels': list(self.missing_channels)}


@dataclass(frozen=True)
class _Problem:
    """One measurement, prepared for repeated residual evaluations."""

    L: FloatArray
    t_meas: FloatArray
    f_cmd: FloatArray
    taut: np.ndarray
    released: np.ndarray        #: commanded slack: no length residual, tension held at 0
    excluded: tuple[str, ...]
    length_ok: np.ndarray       #: the encoder reads a usable length of a cable not released
    tension_w: FloatArray       #: 1 where the load cell reads a usable tension, else 0
    missing: tuple[str, ...]
    R_imu: FloatArray | None
    depth: float | None
    stretch: float
    lever_sum: FloatArray
    vertical: float
    inertial: FloatArray
    prior_rows: FloatArray


class Estimator:
    """Levenberg-Marquardt on the kinetostatic residuals, warm-started from the last pose."""

    def __init__(self, model: HctRovModel, settings: EstimatorSettings | None = None,
                 initial_pose: Sequence[float] | None = None) -> None:
        self.model = model
        self.s = s = settings or EstimatorSettings()
        m, p = model.m, model.p
        # What depends on the settings alone, once: the equilibrium weights, the depth row, the
        # prior rows (a measurement only switches its tension priors on or off) and the bounds.
        self._w_eq = np.r_[np.full(3, 1.0 / s.force_sigma), np.full(3, 1.0 / s.moment_sigma)]
        self._depth_row = np.zeros((1, 6 + m + p))
        self._depth_row[0, 2] = 1.0 / s.depth_sigma
        self._prior = np.zeros((m + p, 6 + m + p))
        self._prior[m:, 6 + m:] = np.eye(p) / s.thrust_sigma
        self._lo = np.r_[np.zeros(m), model.thrusters.force_min]
        self.oMb = pose_to_se3(model.home if initial_pose is None else initial_pose)
        self._bodies: dict[float, RigidBody] = {}
        self._W = np.empty((6, model.m + model.p))

    def reset(self, pose: Sequence[float]) -> None:
        self.oMb = pose_to_se3(pose)

    def _body(self, kg: float) -> RigidBody:
        body = self._bodies.get(kg)
        if body is None:
            self._bodies = {kg: RigidBody(self.model, Payload(mass_in_water=kg)
                                          if kg else NO_PAYLOAD)}
            body = self._bodies[kg]
        return body

    def _validate(self, z: Measurement) -> None:
        m, p = self.model.m, self.model.p
        for name, value, size in (('lengths', z.lengths, m), ('tensions', z.tensions, m),
                                  ('thrusts', z.thrusts, p)):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (size,):
                raise ModelError(name, list(np.ravel(value)), f'expected {size} numbers')
            # A bad encoder or load cell is one channel lost (prepare() leaves it out); the
            # thrust priors come from our own commands, so a bad one is a caller's bug.
            if name == 'thrusts' and not np.all(np.isfinite(arr)):
                raise ModelError(name, arr.tolist(), 'must be finite')
        if z.released is not None and np.shape(z.released) != (m,):
            raise ModelError('released', list(np.ravel(z.released)), f'expected {m} flags')
        if not (math.isfinite(z.payload_kg) and z.payload_kg >= 0):
            raise ModelError('payload', z.payload_kg, 'expected a mass in water >= 0 [kg]')
        if z.imu_rpy is not None and (np.shape(z.imu_rpy) != (3,) or
                                      not np.all(np.isfinite(z.imu_rpy))):
            raise ModelError('imu_rpy', z.imu_rpy, 'expected 3 finite angles [rad]')
        if z.depth is not None and not math.isfinite(z.depth):
            raise ModelError('depth', z.depth, 'must be finite')

    def prepare(self, z: Measurement) -> '_Problem':
        """Validate a measurement and precompute what every residual evaluation needs."""
        self._validate(z)
        model, s = self.model, self.s
        L_raw, t_raw = np.asarray(z.lengths, dtype=float), np.asarray(z.tensions, dtype=float)
        with np.errstate(invalid='ignore'):
            length_ok = np.isfinite(L_raw) & (L_raw > 0.0)
            tension_ok = np.isfinite(t_raw) & (t_raw >= -5.0 * s.load_cell_sigma) & \
                (t_raw <= 2.0 * model.cables.tension_max)
        missing = tuple([f'encoder:{n}' for n, ok in zip(model.cables.names, length_ok) if not ok]
                        + [f'load_cell:{n}' for n, ok in zip(model.cables.names, tension_ok)
                           if not ok])
        released = np.zeros(model.m, dtype=bool) if z.released is None else \
            np.asarray(z.released, dtype=bool)
        # A released cable reads load-cell noise around 0 N, often above `slack_tension`:
        # taken as taut, its paid-out drum would drag the estimate by decimetres.
        t_meas = np.where(tension_ok & ~released, t_raw, 0.0)
        # Without its load cell a cable counts as taut when its length is read: the
        # equilibrium and the bounds then decide its tension.
        taut = np.where(tension_ok, t_meas >= s.slack_tension, True) & ~released
        R_imu = z.imu_rotation if z.imu_rotation is not None else (
            pin.rpy.rpyToMatrix(np.asarray(z.imu_rpy, dtype=float)) if z.imu_rpy is not None
            else None)
        v = model.vehicle
        g = model.gravity
        m, p = model.m, model.p
        twist = np.zeros(6) if z.twist is None else np.asarray(z.twist, dtype=float)
        accel = np.zeros(6) if z.accel is None else np.asarray(z.accel, dtype=float)
        lever_sum = (-v.mass * g * v.com + v.displaced_mass * g * v.cob - z.payload_kg * g * v.gripper)
        vertical = (v.mass - v.displaced_mass + z.payload_kg) * g
        # The inertial part of tau (M a + C v + D v) at the starting guess; it hardly changes
        # over the few millimetres an estimate moves, and is zero at rest.
        inertial = np.zeros(6)
        if twist.any() or accel.any():
            static = np.array([0.0, 0.0, vertical, *(_Z_SKEW @ (self.oMb.rotation @ lever_sum))])
            # The rigid body (a pinocchio model per payload) only for this term.
            inertial = required_wrench(self._body(float(z.payload_kg)), self.oMb, twist,
                                       accel) - static
        prior = self._prior.copy()
        tension_w = (tension_ok | released).astype(float)
        cables = np.arange(m)
        prior[cables, 6 + cables] = tension_w / s.load_cell_sigma
        return _Problem(
            L=np.where(length_ok, L_raw, 1.0), t_meas=t_meas,
            f_cmd=np.asarray(z.thrusts, dtype=float), taut=taut, released=released,
            excluded=tuple(n for n, k in zip(model.cables.names, taut) if not k),
            length_ok=length_ok & ~released, tension_w=tension_w, missing=missing,
            R_imu=R_imu, depth=z.depth,
            stretch=0.0 if math.isinf(s.axial_stiffness) else 1.0 / s.axial_stiffness,
            # Static forces act along z at body points: their moment is z x (R v).
            lever_sum=lever_sum, vertical=vertical, inertial=inertial, prior_rows=prior)

    def residuals(self, q: '_Problem', oMb: pin.SE3, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Weighted residuals r and their Jacobian J with respect to [dp; dtheta; dt; df]."""
        s, model = self.s, self.model
        m, p = model.m, model.p
        W = self._W
        R = oMb.rotation
        l = fill_wrench_matrix_at(model, oMb.translation, R, W)
        t, f = x[:m], x[m:]
        # tau = the static wrench (exact in R) + the inertial part from the first guess.
        rz = R @ q.lever_sum
        tau = q.inertial + np.array([0.0, 0.0, q.vertical, -rz[1], rz[0], 0.0])
        # A taut cable's length is a measurement; a slack one's only bounds the distance from
        # above (the cable is at least as long as the gap), so only an excess counts.
        gap = l - q.L * (1.0 + t * q.stretch)
        active = q.length_ok & (q.taut | (gap > 0.0))
        blocks = [np.where(active, gap, 0.0) / s.encoder_sigma,
                  (W @ x - tau) * self._w_eq,
                  (t - q.t_meas) * q.tension_w / s.load_cell_sigma,
                  (f - q.f_cmd) / s.thrust_sigma]
        rows = [self._length_rows(W, q.L, q.stretch, active),
                self._equilibrium_rows(W, oMb, x, l, q.lever_sum) * self._w_eq[:, None]]
        rows.append(q.prior_rows)
        if q.R_imu is not None:
            E = q.R_imu.T @ R
            blocks.append(pin.log3(E) / s.imu_sigma)
            J = np.zeros((3, 6 + m + p))
            J[:, 3:6] = pin.Jlog3(E) @ R.T / s.imu_sigma
            rows.append(J)
        if q.depth is not None:
            blocks.append(np.array([(oMb.translation[2] - q.depth) / s.depth_sigma]))
            rows.append(self._depth_row)
        return np.concatenate(blocks), np.vstack(rows)

    def estimate(self, z: Measurement) -> Estimate:
        """Solve for the pose from one measurement, starting from the previous estimate."""
        q = self.prepare(z)
        s, model = self.s, self.model
        m = model.m
        lo = self._lo
        hi = np.r_[np.where(q.released, 0.0, model.cables.tension_max), model.thrusters.force_max]
        oMb = self.oMb.copy()
        x = np.clip(np.r_[q.t_meas, q.f_cmd], lo, hi)
        r, J = self.residuals(q, oMb, x)
        cost = float(r @ r)
        mu = 1e-3
        iterations = 0
        converged = False
        for iterations in range(1, s.max_iterations + 1):
            H = J.T @ J
            step = _solve_spd(H + mu * np.diag(np.diag(H) + 1e-12), -(J.T @ r))
            small = np.linalg.norm(step) < s.tolerance * (1.0 + np.linalg.norm(x))
            if small and mu <= 1e-3:
                # A nearly Gauss-Newton step this short: here is the solution, to tolerance;
                # evaluating the residuals once more to take the step would only confirm it.
                converged = True
                break
            cand_oMb = pin.SE3(pin.exp3(step[3:6]) @ oMb.rotation, oMb.translation + step[:3])
            cand_x = np.clip(x + step[6:], lo, hi)
            r_new, J_new = self.residuals(q, cand_oMb, cand_x)
            new_cost = float(r_new @ r_new)
            if new_cost <= cost:
                small_gain = cost - new_cost <= 1e-10 * cost
                oMb, x, r, J, cost = cand_oMb, cand_x, r_new, J_new, new_cost
                mu = max(mu / 3.0, 1e-9)
                if small or small_gain or cost < 1e-24:
                    converged = True
                    break
            else:
                mu *= 4.0
                if mu > 1e8:
                    break
        try:
            covariance = np.linalg.inv(J.T @ J)[:6, :6]
        except np.linalg.LinAlgError:
            covariance = np.full((6, 6), np.inf)
        sv = np.linalg.svd(J[:, :6], compute_uv=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
        pose = se3_to_pose(oMb)
        # Unconverged with a residual far beyond its noise (chi-square ~ one per residual) is a
        # failure; unconverged near the noise floor is a flat valley (slack cables), not one.
        if not np.all(np.isfinite(pose)) or (not converged and cost > 25.0 * len(r)):
            status = EstimateStatus.DIVERGED
        elif cond > s.ill_conditioned or \
                not np.all(np.diag(covariance)[:3] <= s.max_position_sigma ** 2):
            status = EstimateStatus.ILL_CONDITIONED
        elif q.missing:
            status = EstimateStatus.SENSOR_EXCLUDED
        elif q.excluded:
            status = EstimateStatus.SLACK_CABLE_EXCLUDED
        else:
            status = EstimateStatus.OK
        estimate = Estimate(pose=pose, covariance=covariance, tensions=x[:m].copy(),
                        thrusts=x[m:].copy(), residual=math.sqrt(cost), iterations=iterations,
                        condition_number=cond, status=status, excluded_cables=q.excluded,
                        missing_channels=q.missing)
        if estimate.usable:  # else the last good pose stays the warm start
            self.oMb = oMb
        return estimate

    # -- Jacobian blocks ----------------------------------------------------------------------

    def _length_rows(self, W: FloatArray, L: FloatArray, stretch: float,
                     active: np.ndarray) -> FloatArray:
        m, p = self.model.m, self.model.p
        J = np.zeros((m, 6 + m + p))
        J[:, :6] = -W[:, :m].T          # dl/d[dp; dtheta] (virtual work)
        J[:, 6:6 + m] = -np.diag(L * stretch)
        J[~active] = 0.0
        return J / self.s.encoder_sigma

    def _equilibrium_rows(self, W: FloatArray, oMb: pin.SE3, x: FloatArray, lengths: FloatArray,
                          lever_sum: FloatArray) -> FloatArray:
        """d(W x - tau)/d[dp; dtheta; t; f] (6, 6 + m + p), static part of tau exact.

        Cable i pulls t_i u_i at r_i = R b_i: du/dp = -P_i, du/dtheta = P_i [r_i]x with
        P_i = (I - u_i u_i') / l_i; its moment r_i x t_i u_i also turns with r_i
        ([t_i u_i]x [r_i]x). A thruster's world column only rotates: d(R w)/dtheta = -[R w]x.
        """
        m = self.model.m
        R = oMb.rotation
        J = np.empty((6, W.shape[1] + 6))
        J[:, 6:] = W
        t = x[:m]
        c = t / lengths
        r = R @ self.model.cables.attachments.T                  # (3, m) r_i = R b_i
        # The sums over cables of t_i P_i, t_i P_i [r]x, t_i [r]x P_i and the moment terms,
        # in closed form ([r]x^2 = r r' - |r|^2 I, u'[r]x = -(r x u)'), so no per-cable loop:
        # every sum of c_i g g' over g in {u, r x u, r} is a block of one 9x9 product.
        G = np.concatenate([W[:, :m], r])                       # (9, m) [u; r x u; r]
        P = (G * c) @ G.T
        Q = (r * t) @ W[:3, :m].T                               # sum t_i r_i u_i'
        thrust = W[:, m:] @ x[m:]                               # the thrusters' wrench
        rc = G[6:] @ c
        # A thruster's world column only rotates: d(R w)/dtheta = -[R w]x.
        S = (np.concatenate([rc - thrust[:3], rc, thrust[3:]]).reshape(3, 3) @ _SKEW_MAP_T
             ).reshape(3, 3, 3)
        J[:3, 0:3] = P[0:3, 0:3] - c.sum() * _EYE3
        J[:3, 3:6] = P[0:3, 3:6] + S[0]
        J[3:, 0:3] = P[3:6, 0:3] - S[1]
        B = P[6:9, 6:9] + P[3:6, 3:6] + Q - S[2]
        # The static moment of tau is z x (R v), v = lever_sum; d/dtheta of -tau is
        # [z]x [R v]x = (R v) z' - (z . R v) I.
        a = R @ lever_sum
        B -= (np.trace(P[6:9, 6:9]) + np.trace(Q) + a[2]) * _EYE3
        B[:, 2] += a
        J[3:, 3:6] = B
        return J


_Z_SKEW = _skew(np.array([0.0, 0.0, 1.0]))
_EYE3 = np.eye(3)
#: skew(v).ravel() = _SKEW_MAP_T.T @ v, so that rows of vectors become skews in one product.
_SKEW_MAP_T = np.array([_skew(e).ravel() for e in np.eye(3)])

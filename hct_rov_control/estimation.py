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

The residuals, their analytic Jacobian and the Levenberg-Marquardt loop are compiled
(native/kinetostatics.hpp): an estimate evaluates them 4-5 times. This module prepares the
measurement, and judges and packs the solution.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.arrays import Vector
from hct_rov_control import _native
from hct_rov_control.dynamics import RigidBody, static_load_holding
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import all_finite, placement, pose_to_se3
from hct_rov_control.model import HctRovModel, positive_parameter, ranged_number
from hct_rov_control.records import fast_init

FloatArray = np.ndarray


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
    #: [m] the length error the rig's geometry adds to the encoders' (the survey of the
    #: anchors and attachments, the drums' zero offsets): a length residual's sigma is
    #: hypot(encoder_sigma, geometry_sigma). Weighted by the encoders' noise alone, a survey's
    #: millimetres were resolved by tilting and shifting the pose against the equilibrium,
    #: which fed back through the allocation (thrusters fighting at 60 N, cables at their
    #: rating), and rigs surveyed to +-1 cm let go of their 250 kg object (the rigs flown both
    #: ways: docs/results/uncalibrated.md). From 0.5 mm the equilibrium outweighs the three
    #: cables left when a winch slips under 15 kg, and the slip's transient is lost
    #: (docs/estimation.md).
    geometry_sigma: float = 3e-4
    load_cell_sigma: float = 2.0         #: [N]
    thrust_sigma: float = 1.0            #: [N] commanded vs produced thrust
    force_sigma: float = 20.0            #: [N] unmodelled force (dynamics, lag) in the equilibrium
    moment_sigma: float = 5.0            #: [N m] unmodelled moment
    imu_sigma: float = 1.75e-3           #: [rad]
    depth_sigma: float = 2e-3            #: [m]
    axial_stiffness: float = 1.2e6       #: cable EA [N]; inf (built in code) ignores the stretch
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
        values = {name: positive_parameter(params, f'estimator.{name}', getattr(d, name),
                                           allow_zero=name in _MAY_BE_ZERO)
                  for name in ESTIMATOR_FIGURES}
        iterations = int(ranged_number(params, 'estimator.max_iterations', d.max_iterations,
                                       integer=True))
        return EstimatorSettings(**values, max_iterations=iterations)


#: The settings `estimator.<name>` that are numbers > 0 (`_MAY_BE_ZERO`: >= 0; and
#: `max_iterations`, an integer):
#: what estimator_node declares and `EstimatorSettings.from_parameters` reads.
ESTIMATOR_FIGURES = ('encoder_sigma', 'geometry_sigma', 'load_cell_sigma', 'thrust_sigma',
                     'force_sigma', 'moment_sigma', 'imu_sigma', 'depth_sigma',
                     'axial_stiffness', 'slack_tension', 'tolerance', 'ill_conditioned',
                     'max_position_sigma')
#: Of those, the ones that may be 0 (a rig known exactly).
_MAY_BE_ZERO = ('geometry_sigma',)


@fast_init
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


@fast_init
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

    native: _native.KinetostaticProblem  #: what the compiled residuals read
    #: the start of [t; f]: the usable load cells (0 where released) and the thrust commands
    x0: FloatArray
    excluded: tuple[str, ...]
    missing: tuple[str, ...]


def _named(mask: int, names, prefix: str = '') -> tuple[str, ...]:
    """The names of the cables a compiled bit mask flags (bit k: cable k), prefixed."""
    return () if not mask else tuple(prefix + n for k, n in enumerate(names) if mask >> k & 1)


class Estimator:
    """Levenberg-Marquardt on the kinetostatic residuals, warm-started from the last pose."""

    def __init__(self, model: HctRovModel, settings: EstimatorSettings | None = None,
                 initial_pose: Vector | None = None) -> None:
        self.model = model
        self.s = s = settings or EstimatorSettings()
        m = model.m
        self._native = _native.KinetostaticSolver(
            model.geometry,
            _native.Noise(encoder=math.hypot(s.encoder_sigma, s.geometry_sigma),
                          load_cell=s.load_cell_sigma,
                          thrust=s.thrust_sigma, force=s.force_sigma, moment=s.moment_sigma,
                          imu=s.imu_sigma, depth=s.depth_sigma),
            max_iterations=s.max_iterations, tolerance=s.tolerance)
        self._screening = _native.Screening(
            load_cell_floor=-5.0 * s.load_cell_sigma,
            tension_ceiling=2.0 * model.cables.tension_max,  # a load cell beyond reads wrong
            slack_tension=s.slack_tension,
            stretch=0.0 if math.isinf(s.axial_stiffness) else 1.0 / s.axial_stiffness,
            lo=np.r_[np.zeros(m), model.thrusters.force_min],
            hi=np.r_[model.cables.tension_max, model.thrusters.force_max])
        self.oMb = pose_to_se3(model.home if initial_pose is None else initial_pose)
        # The estimator's payloads only weigh (a mass in water, no inertial mass): one rigid
        # body, and a compiled one per static load.
        self._rigid_body = RigidBody(model)
        self._static = static_load_holding(model)
        self._bodies: dict[float, _native.Body] = {}

    def reset(self, pose: Vector) -> None:
        self.oMb = pose_to_se3(pose)

    def native_body(self, kg: float) -> _native.Body:
        """The compiled rigid body holding `kg` in water at the gripper [kg]. The last one is
        kept: a weighed payload changes by grams every step, a planned one seldom."""
        body = self._bodies.get(kg)
        if body is None:
            body = self._static.holding(self._rigid_body.native, kg)
            self._bodies = {kg: body}
        return body

    def _validate(self, z: Measurement) -> None:
        """What the compiled screening refused, named (sizes, a non-finite thrust)."""
        m, p = self.model.m, self.model.p
        for name, value, size in (('lengths', z.lengths, m), ('tensions', z.tensions, m),
                                  ('thrusts', z.thrusts, p)):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (size,):
                raise ModelError(name, list(np.ravel(value)), f'expected {size} numbers')
            # A bad encoder or load cell is one channel lost (prepare() leaves it out); the
            # thrust priors come from our own commands, so a bad one is a caller's bug.
            if name == 'thrusts' and not all_finite(arr):
                raise ModelError(name, arr.tolist(), 'must be finite')
        if z.released is not None and np.shape(z.released) != (m,):
            raise ModelError('released', list(np.ravel(z.released)), f'expected {m} flags')

    def _screening_inputs(self, z: Measurement) -> tuple[FloatArray | None, _native.Body]:
        """The checks the compiled screening does not make, the IMU's rotation (or None) and
        the body under the measurement's payload.

        Raises:
            ModelError: a payload, IMU angles or a depth that is no number (names the field).
        """
        if not (math.isfinite(z.payload_kg) and z.payload_kg >= 0):
            raise ModelError('payload', z.payload_kg, 'expected a mass in water >= 0 [kg]')
        if z.imu_rpy is not None and (np.shape(z.imu_rpy) != (3,) or
                                      not np.isfinite(z.imu_rpy).all()):
            raise ModelError('imu_rpy', z.imu_rpy, 'expected 3 finite angles [rad]')
        if z.depth is not None and not math.isfinite(z.depth):
            raise ModelError('depth', z.depth, 'must be finite')
        R_imu = z.imu_rotation if z.imu_rotation is not None else (
            pin.rpy.rpyToMatrix(np.asarray(z.imu_rpy, dtype=float)) if z.imu_rpy is not None
            else None)
        # Static forces act along z at body points: the screening takes their sum and lever
        # sum from the body.
        return R_imu, self.native_body(float(z.payload_kg))

    def prepare(self, z: Measurement) -> '_Problem':
        """Validate a measurement and precompute what every residual evaluation needs.

        The screening of the readings (which are unreadable, which cables are slack or
        released, the bounds and the starting guess) is compiled:
        `native/kinetostatics.hpp`, `screen_measurement`, says the rules."""
        R_imu, body = self._screening_inputs(z)
        try:
            native, x0, bad_encoders, bad_cells, excluded = _native.screen_measurement(
                self._screening, z.lengths, z.tensions, z.released, z.thrusts, R_imu, z.depth,
                body, self.oMb.rotation, z.twist, z.accel)
        except (TypeError, ValueError):
            self._validate(z)  # names the field and the value
            raise
        return _Problem(native=native, x0=x0, excluded=self._excluded(excluded),
                        missing=self._missing(bad_encoders, bad_cells))

    def _excluded(self, mask: int) -> tuple[str, ...]:
        return _named(mask, self.model.cables.names)

    def _missing(self, bad_encoders: int, bad_cells: int) -> tuple[str, ...]:
        names = self.model.cables.names
        return _named(bad_encoders, names, 'encoder:') + _named(bad_cells, names, 'load_cell:')

    def residuals(self, q: '_Problem', oMb: pin.SE3, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Weighted residuals r and their Jacobian J with respect to [dp; dtheta; dt; df].

        A taut cable's length is a measurement; a slack one's only bounds the distance from
        above (the cable is at least as long as the gap), so only an excess counts. tau is the
        static wrench (exact in R) plus the inertial part at the first guess.
        """
        return self._native.residuals(q.native, oMb.rotation, oMb.translation, x)

    def estimate(self, z: Measurement) -> Estimate:
        """Solve for the pose from one measurement, starting from the previous estimate."""
        # The screening and the solve in one compiled call (prepare() and solve() spelled out).
        R_imu, body = self._screening_inputs(z)
        try:
            (R, p, pose, x, cost, rows, iterations, converged, covariance, cond, bad_encoders,
             bad_cells, excluded) = self._native.estimate(
                self._screening, z.lengths, z.tensions, z.released, z.thrusts, R_imu, z.depth,
                body, self.oMb.rotation, self.oMb.translation, z.twist, z.accel)
        except (TypeError, ValueError):
            self._validate(z)  # names the field and the value
            raise
        s, m = self.s, self.model.m
        oMb = placement(R, p)
        sigma2 = s.max_position_sigma ** 2
        # Unconverged with a residual far beyond its noise (chi-square ~ one per residual) is a
        # failure; unconverged near the noise floor is a flat valley (slack cables), not one.
        if not all_finite(pose) or (not converged and cost > 25.0 * rows):
            status = EstimateStatus.DIVERGED
        elif cond > s.ill_conditioned or not (
                # (three scalar tests, NaN failing each: a tenth of an array's .all())
                covariance[0, 0] <= sigma2 and covariance[1, 1] <= sigma2 and
                covariance[2, 2] <= sigma2):
            status = EstimateStatus.ILL_CONDITIONED
        elif bad_encoders or bad_cells:
            status = EstimateStatus.SENSOR_EXCLUDED
        elif excluded:
            status = EstimateStatus.SLACK_CABLE_EXCLUDED
        else:
            status = EstimateStatus.OK
        estimate = Estimate(pose=pose, covariance=covariance, tensions=x[:m], thrusts=x[m:],
                            residual=math.sqrt(cost), iterations=iterations,
                            condition_number=cond, status=status,
                            # (named only when some are: most estimates have none)
                            excluded_cables=self._excluded(excluded) if excluded else (),
                            missing_channels=self._missing(bad_encoders, bad_cells)
                            if bad_encoders or bad_cells else ())
        if estimate.usable:  # else the last good pose stays the warm start
            self.oMb = oMb
        return estimate

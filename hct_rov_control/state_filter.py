"""The filtered state: pose, twist and unmodelled acceleration from the kinetostatic pose, the
IMU's rate and the dynamics driven by the measured actuator forces.

An error-state Kalman filter on SE(3) x R^6 x R^6, one 3-state block [position, velocity,
acceleration bias] per world axis (x, y, z, rx, ry, rz), the axes uncoupled:

- predict over dt with a = a_u + beta, where a_u = M_w^-1 (W(pose) [t; f] - b(x)) is what the
  load cells t, the thrust commands f and the model (b: weight, buoyancy, payload, Coriolis)
  give, and beta the unmodelled rest (a random walk); the pose moves by `pin.exp3` on SO(3);
- update with the forward-kinetostatics pose (its covariance's diagonal as the noise) and,
  with the IMU, the angular rate.

Because the dynamics carry the motion between samples, the filter smooths the twist without
the lag of a low-pass: the velocity comes from the forces, the pose only corrects it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hct_rov_control import _native
from hct_rov_control.kinematics import all_finite, placement

FloatArray = np.ndarray


@dataclass(frozen=True)
class FilterSettings:
    """accel_noise: white acceleration the model misses [m/s^2/sqrt(Hz)] (rotations: [rad/s^2/
    sqrt(Hz)]); bias_noise: how fast the unmodelled acceleration may change [m/s^3/sqrt(Hz)];
    min_sigma: the smallest pose noise believed [m, rad]; rate_sigma: the IMU rate's [rad/s]."""

    accel_noise: float = 0.01
    bias_noise: float = 0.2
    min_sigma: float = 2e-4
    rate_sigma: float = 2e-3


class StateFilter:
    """The filter's state: `oMb`, `twist` (world axes) and `bias` (6,) [m/s^2, rad/s^2]."""

    def __init__(self, settings: FilterSettings | None = None) -> None:
        self.s = settings or FilterSettings()
        # The step is compiled (native/state_filter.hpp); the state stays in these arrays.
        self._noise = _native.FilterNoise(self.s.accel_noise, self.s.bias_noise,
                                          self.s.min_sigma, self.s.rate_sigma)
        self.oMb: pin.SE3 | None = None
        self.twist: np.ndarray = np.zeros(6)
        self.bias = np.zeros(6)
        self.t: float | None = None
        self.P = np.zeros((6, 3, 3))

    def reset(self, oMb: pin.SE3, twist: FloatArray, t: float, sigma: FloatArray) -> None:
        """Start at oMb moving at twist, with pose noise sigma (6,) [m, rad]."""
        self.oMb, self.twist, self.t = oMb.copy(), np.asarray(twist, dtype=float).copy(), t
        self.bias = np.zeros(6)
        self.P = np.zeros((6, 3, 3))
        self.P[:, 0, 0] = np.maximum(sigma, self.s.min_sigma) ** 2
        self.P[:, 1, 1] = 0.05 ** 2
        self.P[:, 2, 2] = 1.0

    def resume(self, oMb: pin.SE3, twist: FloatArray, t: float, bias: FloatArray,
               covariance: FloatArray) -> None:
        """Continue from a recorded state (`hct-rov replay`): oMb moving at twist at t [s],
        with the unmodelled acceleration bias (6,) and the covariance (6, 3, 3), or flat."""
        self.oMb, self.twist, self.t = oMb.copy(), np.asarray(twist, dtype=float).copy(), t
        self.bias = np.array(bias, dtype=float).reshape(6)
        self.P = np.array(covariance, dtype=float).reshape(6, 3, 3)

    def continues(self, t: float) -> bool:
        """Whether a step to t [s] predicts from the state; else `step` starts afresh there (no
        state yet, time not moving on, or more than 0.5 s since the last step)."""
        return self.oMb is not None and self.t is not None and t > self.t and t - self.t <= 0.5

    def step(self, t: float, oMb_meas: pin.SE3, sigma: FloatArray, accel: FloatArray,
             rate: FloatArray | None = None) -> tuple[pin.SE3, FloatArray]:
        """Predict to t [s] under `accel` (a_u, world axes, (6,)), then correct with the
        measured pose (noise sigma (6,) [m, rad]) and the world-axes angular rate (3,) if any.
        Returns the filtered pose and twist."""
        if not self.continues(t):
            self.reset(oMb_meas, self.twist if self.oMb is not None else np.zeros(6), t, sigma)
            return self.oMb, self.twist
        rate = _usable(rate)
        assert self.oMb is not None and self.t is not None  # (continues: both set)
        R, p = _native.filter_step(self._noise, t - self.t, self.oMb.rotation,
                                   self.oMb.translation, self.twist, self.bias,
                                   self.P.reshape(18, 3), oMb_meas.rotation,
                                   oMb_meas.translation, sigma, accel, rate)
        self.oMb = placement(R, p)
        self.t = t
        return self.oMb, self.twist

    def step_on_estimate(self, t: float, pose: FloatArray, covariance: FloatArray,
                         body: _native.Body, geometry: _native.Geometry, tensions: FloatArray,
                         thrusts: FloatArray, model_twist: FloatArray,
                         rate: FloatArray | None = None
                         ) -> tuple[pin.SE3, pin.SE3, tuple[float, float, float, float]]:
        """`step` on a kinetostatic estimate, with what the estimator does around it in the
        same compiled call (native/state_filter.hpp, `filter_step_on_estimate`): the measured
        pose from the estimate's pose (6,) [m, rad], its noise from the estimate's covariance
        (6, 6), a_u from the measured tensions (m,) and thrusts (p,) [N] on `body` moving at
        model_twist, and the filtered pose as published, a quaternion (x, y, z, w) and the
        rotation a reader of it gets, which the filter goes on from (a replay seeded from a
        published estimate goes on from the same bits). Only when `continues(t)`.

        Returns (the measured oMb, the filtered oMb as published, its quaternion)."""
        rate = _usable(rate)
        assert self.oMb is not None and self.t is not None  # (only when continues)
        R_meas, p, quaternion, R = _native.filter_step_on_estimate(
            self._noise, body, geometry, t - self.t, self.oMb.rotation, self.oMb.translation,
            self.twist, self.bias, self.P.reshape(18, 3), pose, covariance, tensions, thrusts,
            model_twist, rate)
        self.oMb = placement(R, p)
        self.t = t
        return placement(R_meas, pose[:3]), self.oMb.copy(), quaternion


def _usable(rate: FloatArray | None) -> FloatArray | None:
    """The IMU's rate if it has one, every value finite; else None (a NaN rate is no rate)."""
    return None if rate is None or not all_finite(np.asarray(rate, dtype=float)) else rate

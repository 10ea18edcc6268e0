"""The wrench the model does not explain, estimated from how the vehicle answers its commands.

A momentum (Chen-type) disturbance observer in world axes, about the body origin:

    M_w a = tau_a - b(x) + d,      b(x) = required_wrench(body, oMb, twist, 0)
    d_hat <- d_hat + alpha (M_w (v_k - v_{k-1}) / dt - (tau_a - b)_{k-1} - d_hat)

tau_a is the wrench the allocation commanded over the last step, b the model's wrench for
zero acceleration (weight, buoyancy, the planned payload, Coriolis, damping) and M_w the mass
matrix in world axes. d_hat is the low-pass (bandwidth `control.disturbance_bandwidth`
[rad/s]) of what is left: a payload heavier or lighter than planned, a vehicle out of trim,
a COM off the origin, a tether's drag or a current, weak thrusters. The control law feeds
-d_hat forward, so it acts as integral action on the dynamics' residual, with none of an
integrator's windup: the observer does not learn while the allocation is saturated or
answered best-effort, or while the winches do not execute the tensions (a weigh hold, a safe
hold), and d_hat stays inside what the actuators can give at all.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hct_rov_control import _native
from hct_rov_control.dynamics import RigidBody
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray

#: A step longer than this [s] (a gap in the estimates) teaches the observer nothing.
MAX_STEP = 0.1


class DisturbanceObserver:
    """d_hat (6,) [N, N m], world axes about the body origin.

    It learns once per new state sample, from the velocity change since the previous one and
    the commands that acted in between (a controller may step several times on one estimate,
    or once across two: it must never read "no new estimate" as "the vehicle did not move").
    The arithmetic is compiled (native/disturbance.hpp).

    Args:
        model: the vehicle.
        bandwidth: [rad/s]; 0 turns the observer off (d_hat stays 0).
    """

    def __init__(self, model: HctRovModel, bandwidth: float = 2.0) -> None:
        self.model = model
        self.limit = capacity(model)
        # At most 64 commands between two samples: a stalled estimator must not grow them.
        self._core = _native.DisturbanceObserverCore(bandwidth, self.limit, MAX_STEP, 64)

    @property
    def bandwidth(self) -> float:
        return self._core.bandwidth

    @bandwidth.setter
    def bandwidth(self, value: float) -> None:
        self._core.bandwidth = value

    @property
    def estimate(self) -> FloatArray:
        """d_hat (6,) [N, N m], a copy."""
        return self._core.estimate

    @estimate.setter
    def estimate(self, value: FloatArray) -> None:
        """Start from a known d_hat (6,) [N, N m] (clipped to what the actuators can give)."""
        self._core.estimate = np.asarray(value, dtype=float)

    def reset(self) -> None:
        """Forget the last sample (after a gap or a hold): the next one only starts over."""
        self._core.reset()

    def update(self, t: float, twist: FloatArray, learn: bool) -> FloatArray:
        """d_hat with the state sample of t [s] (world-axes twist), new since the last call.

        `learn`: the commands since the last sample were executed as allocated (no
        saturation, no best-effort answer, no hold); otherwise d_hat is kept as it was."""
        return self._core.update(t, twist, learn)

    def start(self, t: float, body: RigidBody, oMb: pin.SE3, twist: FloatArray) -> None:
        """The state sample of t [s] the next update differences against."""
        self._core.start(t, body.native, oMb.rotation, twist)

    def record(self, t: float, body: RigidBody, oMb: pin.SE3, twist: FloatArray,
               commanded: FloatArray) -> None:
        """The wrench commanded at t [s] (world axes), which acts until the next command."""
        self._core.record(t, body.native, oMb.rotation, twist, commanded)


def capacity(model: HctRovModel) -> FloatArray:
    """An upper bound of |wrench| per world axis the actuators can give (6,) [N, N m]: every
    cable at tension_max and every thruster at its largest force, all aligned."""
    c, th = model.cables, model.thrusters
    force = float(np.sum(c.tension_max)) + float(np.sum(np.maximum(-th.force_min, th.force_max)))
    arms = [float(np.linalg.norm(r)) for r in np.vstack([c.attachments, th.positions])]
    torque = force * (max(arms) if arms else 0.0)
    return np.array([force] * 3 + [torque] * 3)

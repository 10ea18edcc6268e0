"""The control law: model feedforward plus a velocity-limited PD on the SE(3) pose error,
plus the disturbance observer's estimate.

    e     = [p_ref - p ; log3(R_ref R')]
    v_cmd = v_ref + sat(Kp / Kd e)                  (Kp e + Kd (v_ref - v) when unsaturated)
    a_cmd = a_ref + Kd (v_cmd - v)
    tau_a = required_wrench(a_cmd, disturbance=d_hat)   (hct_rov_control.dynamics)

All vectors are world axes. The gains act on accelerations, so they are natural frequencies
squared and damping rates [1/s^2, 1/s] independent of the vehicle's mass. sat() caps the
approach speed the position error asks for at `max_approach_speed` and the rotation's at
`max_approach_rate`: a vehicle far from its reference (an allocator restarted mid-move, a
released hold) comes back at the planner's speeds, its pull growing only with the speed error,
instead of a kick that outruns the winches and slackens the cables. Unlike a cap on the error
itself, the limit leaves the steady pull to the observer, which holds any wrench the actuators
can give: the P term no longer has to fight a mismatched payload.

The reference's own speed is bounded too, by what the winches pay out: a cable's rate is at
most |v| + |w| r (r: the farthest attachment from the body origin), so a reference twist
whose bound plus the approach's passes `max_cable_speed` is scaled down to it, its
acceleration with it. A reference from a stranger or a faulty planner (a fuzzed 50 m/s) no
longer drives the vehicle faster than the drums turn, which loaded a 1 kN cable to 3.9 kN.

The law is compiled (`native/control_law.hpp`, on the compiled rigid body of
`hct_rov_control.dynamics`): in numpy it was a tenth of a control step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control import _native
from hct_rov_control.dynamics import NO_PAYLOAD, Payload, RigidBody
from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.records import fast_init

FloatArray = np.ndarray


#: The gains' physical range [1/s^2], [1/s].
MAX_KP, MAX_KD = 2500.0, 100.0


@dataclass(frozen=True)
class Gains:
    """PD gains per world axis [x, y, z, rx, ry, rz]: kp [1/s^2], kd [1/s] (> 0); the speeds
    the pose error asks for are capped at max_approach_speed [m/s] and max_approach_rate
    [rad/s] (the planner's default limits), and the reference's twist at what leaves every
    cable under max_cable_speed [m/s]."""

    kp: FloatArray
    kd: FloatArray
    max_approach_speed: float = 0.1
    max_approach_rate: float = 0.2
    #: the winches' pay-out speed the reference's twist is held within [m/s]
    max_cable_speed: float = 0.5

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'Gains':
        """`control.kp` and `control.kd` (scalars or 6 values); default: critically damped at
        3 rad/s (kp 9, kd 6)."""
        def six(name: str, default: float, top: float) -> FloatArray:
            value = params.get(name, default)
            what = f'expected a scalar or 6 finite gains in [0, {top:g}]'
            try:
                arr = np.atleast_1d(np.asarray(value, dtype=float))
            except (TypeError, ValueError):
                raise ModelError(name, value, what) from None
            if arr.size == 1:
                arr = np.full(6, arr[0])
            if arr.size != 6 or not np.all(np.isfinite(arr)) or np.any(arr < 0) or \
                    np.any(arr > top):
                raise ModelError(name, value, what)
            return arr
        # The physical range: a 100 Hz loop with 10-30 ms of latency cannot close a pose loop
        # much beyond 50 rad/s (kp = 2500) or damp it beyond kd = 100.
        kd = six('control.kd', 6.0, MAX_KD)
        if np.any(kd <= 0):
            raise ModelError('control.kd', params.get('control.kd'), 'expected gains > 0: the '
                             'velocity loop is what the pose error drives')
        return Gains(kp=six('control.kp', 9.0, MAX_KP), kd=kd,
                     max_approach_speed=positive_parameter(
                         params, 'control.max_approach_speed', Gains.max_approach_speed),
                     max_approach_rate=positive_parameter(
                         params, 'control.max_approach_rate', Gains.max_approach_rate),
                     max_cable_speed=positive_parameter(
                         params, 'control.max_cable_speed', Gains.max_cable_speed))


@fast_init
@dataclass(frozen=True)
class TrackingError:
    """Reference minus estimate: position [m] and rotation vector [rad] (world axes), and the
    twist error [m/s, rad/s]."""

    pose: FloatArray
    twist: FloatArray

    @property
    def position_norm(self) -> float:
        return float(np.linalg.norm(self.pose[:3]))

    @property
    def angle(self) -> float:
        return float(np.linalg.norm(self.pose[3:]))


def pose_error(oMref: pin.SE3, oMb: pin.SE3) -> FloatArray:
    """[p_ref - p ; log3(R_ref R')] (6,): world-axes translation and rotation vector."""
    return _native.pose_error(oMref.rotation, oMref.translation, oMb.rotation, oMb.translation)


_ZERO6 = np.zeros(6)
_ZERO6.setflags(write=False)


class ControlLaw:
    """Wrench command from a reference and a state estimate."""

    def __init__(self, model: HctRovModel, gains: Gains | None = None,
                 payload: Payload = NO_PAYLOAD) -> None:
        self.model = model
        #: the farthest cable attachment from the body origin [m]
        self._reach = float(np.max(np.linalg.norm(model.cables.attachments, axis=1)))
        self.gains = gains or Gains.from_parameters({})
        self.body = RigidBody(model, payload)

    @property
    def gains(self) -> Gains:
        return self._gains

    @gains.setter
    def gains(self, gains: Gains) -> None:
        self._gains = gains
        self._native_gains = _native.LawGains(gains.kp, gains.kd, gains.max_approach_speed,
                                              gains.max_approach_rate)
        #: the cable rate the reference's twist may take: the approach can add its own
        self._reference_budget = max(gains.max_cable_speed - gains.max_approach_speed
                                     - gains.max_approach_rate * self._reach, 0.0)

    def cable_speed_scale(self, ref_twist: FloatArray) -> float:
        """The factor in (0, 1] that holds the reference's twist (world axes) [m/s, rad/s]
        within the winches' pay-out (1: within already; 0: no budget left)."""
        v, w = ref_twist[:3], ref_twist[3:]
        bound = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + self._reach * math.sqrt(
            w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        return 1.0 if bound <= self._reference_budget else self._reference_budget / bound

    @property
    def payload(self) -> Payload:
        return self.body.payload

    def set_payload(self, payload: Payload) -> None:
        self.body = self.body.with_payload(payload)

    def wrench(self, oMb: pin.SE3, twist: FloatArray, oMref: pin.SE3, ref_twist: FloatArray,
               ref_accel: FloatArray, disturbance: FloatArray | None = None
               ) -> tuple[FloatArray, TrackingError]:
        """tau_a (6,) [N, N m] and the tracking error at this instant; `disturbance`: the
        unmodelled wrench to cancel (world axes, about the body origin) [N, N m]. A reference
        twist beyond the winches' pay-out is scaled down (`cable_speed_scale`), its
        acceleration with it."""
        scale = self.cable_speed_scale(ref_twist)
        if scale < 1.0:
            ref_twist, ref_accel = ref_twist * scale, ref_accel * scale
        wrench, e, de = _native.law_wrench(
            self.body.native, self._native_gains, oMb.rotation, oMb.translation, twist,
            oMref.rotation, oMref.translation, ref_twist, ref_accel,
            _ZERO6 if disturbance is None else disturbance)
        return wrench, TrackingError(e, de)

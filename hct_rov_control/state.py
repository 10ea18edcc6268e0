"""The vehicle state the controller works from, from the sensors (no rclpy, no clock).

`StateEstimator` is the estimator half of the sensors-to-commands pipeline: estimator_node, the
in-process loop and `hct-rov replay` feed it the same inputs and take the same outputs. It owns

- the forward kinetostatics (`estimation.Estimator`) on each sensor sample;
- channel exclusion: a stale IMU, depth or thruster command is left out and the estimate is
  reported degraded; a NaN or out-of-range encoder or load cell is left out by the estimator;
- the released cables: a cable the winches were commanded to slacken says nothing of the pose;
- usability: a diverged or ill-conditioned estimate is not for control, and the warm start,
  the twist filter and the last good pose are left as they were;
- the state: a Kalman filter (`state_filter.StateFilter`) fusing the kinetostatic pose and
  its covariance, the IMU's angular rate and the dynamics driven by the load cells and the
  thrust commands; its pose and twist are what the controller flies on. `twist_cutoff` 0
  falls back to the kinetostatic pose with its difference low-passed (the former twist).

Every input comes with two times [s]: `stamp`, the instant it describes (header stamp), and
`received`, when it arrived (the caller's clock; staleness is judged on it, so that a sender
whose clock restarted is not taken for a dead one). What an estimate of the instant S uses is
chosen by stamp: the sensors of S, and the commands and the payload stamped before S, which
acted on the vehicle up to S. That is what makes a lockstep run and its replay the same
computation whatever order the messages arrived in.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from hct_rov_control.arrays import Vector
from hct_rov_control.estimation import (Estimate, EstimateStatus, Estimator, EstimatorSettings,
                                        Measurement)
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.kinematics import (finite_or, placement, pose_to_se3,
                                        quaternion_from_rotation, rotation,
                                        rotation_from_quaternion)
from hct_rov_control.state_filter import FilterSettings, StateFilter
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.records import fast_init
from hct_rov_control.sensor_watch import SensorEvent, SensorWatch, load_cell_reason

FloatArray = np.ndarray

#: The inputs a StateEstimator takes, by name (`receive`).
CHANNELS = ('encoders', 'load_cells', 'imu', 'depth', 'thrusts', 'released', 'payload',
            'weighed_payload', 'declared_payload')
#: Chosen stamped strictly before the estimated instant: they act on the vehicle until it.
_BEFORE = ('thrusts', 'released', 'payload', 'weighed_payload')  # declared: latest, unstamped
#: States that change on events: never stale.
_EVENTS = ('payload', 'weighed_payload', 'declared_payload')
#: The winch sample every estimate needs: (topic, channel).
_WINCH_TOPICS = (('winches/encoders', 'encoders'), ('winches/load_cells', 'load_cells'))
#: Entries kept per channel: enough to pick "the latest before S" when the next ones are in.
_HISTORY = 4


@dataclass(frozen=True)
class StateSettings:
    """The estimator's figures (`estimator.*`) plus `input_timeout` [s] (inputs older than
    this are not used) and `twist_cutoff` [Hz] (the twist's low-pass)."""

    estimator: EstimatorSettings
    input_timeout: float = 0.3
    twist_cutoff: float = 3.0
    use_filter: bool = True  #: the Kalman filter (docs/simulation.md)
    filter: FilterSettings = FilterSettings()

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'StateSettings':
        d = StateSettings(EstimatorSettings())
        f = FilterSettings()
        use = params.get('state_filter.enabled', d.use_filter)
        if not isinstance(use, bool):
            raise ModelError('state_filter.enabled', use, 'expected true or false')
        return StateSettings(
            estimator=EstimatorSettings.from_parameters(params),
            input_timeout=positive_parameter(params, 'input_timeout', d.input_timeout),
            twist_cutoff=positive_parameter(params, 'twist_cutoff', d.twist_cutoff),
            use_filter=use,
            filter=FilterSettings(*(positive_parameter(params, f'state_filter.{name}',
                                                       getattr(f, name))
                                    for name in ('accel_noise', 'bias_noise', 'min_sigma',
                                                 'rate_sigma'))))


@fast_init
@dataclass(frozen=True)
class StateUpdate:
    """The result of one `StateEstimator.step`.

    Attributes:
        t: the instant estimated [s].
        estimate: the forward-kinetostatics solution, or None when none could be made.
        usable: fit to control on (then oMb and twist are the new state).
        oMb: the vehicle pose (the last usable one when this one is not), or None before any.
        quaternion: its orientation (x, y, z, w) as published; oMb.rotation is exactly what a
            subscriber reads back from it (`kinematics.rotation_from_quaternion`).
        twist: world-axes velocity [m/s, rad/s] (6,).
        degraded: the optional inputs left out ("no IMU", ...).
        message: what /diagnostics says; level: "ok", "warn" or "error".
        events: the sensor channels that went out of the estimate or came back at this step
            (hct_rov_control.sensor_watch).
    """

    t: float
    estimate: Estimate | None
    usable: bool
    oMb: pin.SE3 | None
    quaternion: tuple[float, float, float, float] | None
    twist: FloatArray
    degraded: tuple[str, ...]
    message: str
    level: str
    events: tuple[SensorEvent, ...] = ()


@dataclass(frozen=True)
class FilterCheckpoint:
    """What the state filter carries beyond the published pose and twist, so that a replay
    can go on from a recorded estimate exactly (`hct_rov_msgs/FilterState`): the unmodelled
    acceleration `bias` (6,) [m/s^2, rad/s^2], the `covariance` (54,) (6 world axes x the 3 x 3
    block [position, velocity, bias], row-major), and the kinetostatic pose the next estimate
    warm-starts from, `measured_pose` (6,) [m, rad] (`kinematics.pose_to_se3`'s form)."""

    bias: FloatArray
    covariance: FloatArray
    measured_pose: FloatArray


class _Input(NamedTuple):  # (a frozen dataclass costs twice as much: several a step)
    stamp: float
    received: float
    value: Any


class StateEstimator:
    """Forward kinetostatics, channel exclusion, released cables, usability and the twist."""

    def __init__(self, model: HctRovModel, settings: StateSettings | None = None,
                 initial_pose: Vector | None = None) -> None:
        self.model = model
        self.settings = settings or StateSettings(EstimatorSettings())
        self.estimator = Estimator(model, self.settings.estimator, initial_pose)
        self._inputs: dict[str, deque[_Input]] = {c: deque(maxlen=_HISTORY) for c in CHANNELS}
        self.oMb: pin.SE3 | None = None   #: the last usable pose
        self.quaternion: tuple[float, float, float, float] | None = None  #: its orientation
        self.twist: np.ndarray = np.zeros(6)
        self._t: float | None = None      #: its instant [s]
        self.filter = StateFilter(self.settings.filter) if self.settings.use_filter else None
        self._measured_pose: FloatArray | None = None  #: the filter's warm start (checkpoint)
        self.watch = SensorWatch()
        self._first_sample: float | None = None  #: the first winch sample's instant [s]

    def seed(self, position: FloatArray, quaternion: Vector, twist: FloatArray,
             t: float, checkpoint: FilterCheckpoint | None = None) -> None:
        """Start from a published state: position [m] (3,) and orientation (x, y, z, w) at the
        instant t [s] (the warm start), moving at twist [m/s, rad/s] (6,), with the state
        filter's `checkpoint` of that estimate (without it the filter starts afresh).
        `hct-rov replay` starts from a bag's first estimate (with the filter: its first
        checkpoint)."""
        x, y, z, w = (float(v) for v in quaternion)
        oMb = self._set_pose(np.asarray(position, dtype=float), (x, y, z, w))
        self._t = t
        self.twist = np.asarray(twist, dtype=float).copy()
        if self.filter is None:
            return
        if checkpoint is None:
            self.filter.reset(oMb, self.twist, t, np.full(6, self.filter.s.min_sigma))
            return
        self.filter.resume(oMb, self.twist, t, checkpoint.bias, checkpoint.covariance)
        self._measured_pose = np.array(checkpoint.measured_pose, dtype=float)
        self.estimator.oMb = pose_to_se3(self._measured_pose)

    def checkpoint(self) -> FilterCheckpoint | None:
        """The state filter's state at the last usable estimate, or None without a filter
        (the published pose and twist are then the whole state)."""
        if self.filter is None or self._measured_pose is None:
            return None
        return FilterCheckpoint(self.filter.bias.copy(), self.filter.P.ravel().copy(),
                                self._measured_pose.copy())

    def _set_pose(self, position: FloatArray, quaternion: tuple[float, float, float, float]
                  ) -> pin.SE3:
        R = rotation_from_quaternion(*quaternion)
        if R is None:
            raise ModelError('quaternion', list(quaternion), 'not a rotation (not finite, or '
                             'of norm under 1e-6)')
        oMb = placement(R, position)
        self.estimator.oMb = oMb.copy()
        self.oMb, self.quaternion = oMb, quaternion
        return oMb

    def receive(self, channel: str, value: Any, stamp: float, received: float | None = None
                ) -> None:
        """One input: `encoders` (paid-out lengths [m], (m,)), `load_cells` (tensions [N],
        (m,)), `imu` (oRb (3, 3), or (oRb, body angular rate [rad/s] (3,)), or None for an
        invalid orientation), `depth` (height of the
        body origin [m]), `thrusts` (the thrust commands [N], (p,)), `released` (the cables
        commanded slack, (m,) bool), `payload` (the plan's mass in water at the gripper
        [kg], as the reference carries it), `weighed_payload` (the controller's estimate of
        it, `payload_estimate`: used before the plan's of the same stamp or older),
        `declared_payload` (the same from the `payload` topic: used only while no plan's
        payload has come)."""
        if channel not in self._inputs:
            raise ModelError('channel', channel, 'expected one of ' + ', '.join(CHANNELS))
        self._inputs[channel].append(_Input(stamp, stamp if received is None else received,
                                            value))

    def fresh(self, channel: str, now: float) -> bool:
        """Whether `channel` has an input that an estimate at `now` [s] would use."""
        return self._pick(channel, now, math.inf) is not None

    def _pick(self, channel: str, now: float, t: float) -> _Input | None:
        """The input of `channel` to estimate the instant t with at time now: the latest
        (stamped before t for commands and the payload), if not older than the timeout (the
        payload, a state that changes on events, never goes stale)."""
        inputs = self._inputs[channel]
        if channel in _BEFORE:
            item = next((item for item in reversed(inputs) if item.stamp < t), None)
        else:  # (most channels, several a step: the latest, without an iterator)
            item = inputs[-1] if inputs else None
        if item is not None and channel not in _EVENTS and \
                now - item.received > self.settings.input_timeout:
            return None
        return item

    def step(self, now: float, t: float | None = None) -> StateUpdate:
        """Estimate the instant t [s] (default now) from the inputs in at time now [s]; the
        update says which sensor channels went out of the estimate or came back."""
        t = now if t is None else t
        # The winch sample, picked once for the estimate and for what it left out.
        winch = (self._pick('encoders', now, t), self._pick('load_cells', now, t))
        update = self._step(now, t, *winch)
        judged, evaluated = self._channels_out(update, *winch)
        events = self.watch.update(t, judged, evaluated)
        return replace(update, events=tuple(events)) if events else update

    def _channels_out(self, update: StateUpdate, enc: _Input | None, cells: _Input | None
                      ) -> tuple[dict[str, str], set[str] | None]:
        """The channels the estimate `update` of the winch sample (enc, cells) left out, with
        why; and which it could judge."""
        if enc is None or cells is None:
            topics = {topic: item for (topic, _), item in zip(_WINCH_TOPICS, (enc, cells))}
            # One not heard yet is not out of the estimate: the estimate waits for it.
            stale = f'missing or older than {self.settings.input_timeout:g} s'
            return {topic: stale for topic, channel in _WINCH_TOPICS
                    if topics[topic] is None and self._inputs[channel]}, set(topics)
        judged: dict[str, str] = {}
        for channel in () if update.estimate is None else update.estimate.missing_channels:
            kind, _, cable = channel.partition(':')
            k = self.model.cables.names.index(cable)
            if kind == 'load_cell':
                judged[channel] = load_cell_reason(cable, cells.value[k])
            else:
                judged[channel] = f'reads {enc.value[k]:.4g} m (NaN or out of range)'
        if update.degraded:  # (worded only then: a healthy estimate is most of them)
            stale = f'no valid sample within {self.settings.input_timeout:g} s'
            for text, channel in (('no IMU', 'imu'), ('IMU orientation invalid', 'imu'),
                                  ('no depth', 'pressure')):
                if 'invalid' in text and text in update.degraded:
                    judged[channel] = 'orientation invalid'
                elif text in update.degraded:
                    judged[channel] = 'no sample yet' if channel in self._unheard() else stale
        return judged, None

    def _unheard(self) -> list[str]:
        """The IMU and pressure topics that have sent nothing yet."""
        return [topic for channel, topic in (('imu', 'imu'), ('depth', 'pressure'))
                if not self._inputs[channel]]

    def _step(self, now: float, t: float, enc: _Input | None, cells: _Input | None
              ) -> StateUpdate:
        if enc is None or cells is None:
            picked = {'encoders': enc, 'load_cells': cells}
            missing = [topic for topic, channel in _WINCH_TOPICS if picked[channel] is None]
            if not any(self._inputs[channel] for _, channel in _WINCH_TOPICS):
                # A driver that has not started yet (the nodes start in any order), or is
                # not running: a warning that says so, not a sensor failure.
                return self._no_estimate(t, f'starting: waiting for the first '
                                            f'{" and ".join(missing)} samples', 'warn')
            return self._no_estimate(t, f'no estimate: {" and ".join(missing)} missing or older '
                                        f'than {self.settings.input_timeout:g} s')
        if self._first_sample is None:
            self._first_sample = t
        # The IMU's and the pressure's first samples can come just after the winches' (other
        # topics, in no order): the first winch sample waits for them, one sample and no more
        # (a topic whose first samples were lost to discovery must not hold the estimate
        # back: a lockstep clock waits for it).
        unheard = self._unheard() if t == self._first_sample else []
        if unheard:
            return self._no_estimate(t, f'starting: waiting for the first '
                                        f'{" and ".join(unheard)} sample', 'ok')
        degraded = []
        thrusts = self._pick('thrusts', now, t)
        if thrusts is None:
            degraded.append('no thruster command (assumed 0 N)')
        released = self._pick('released', now, t)  # none known: the load cells decide
        imu = self._pick('imu', now, t)
        R_imu, rate = _imu_parts(None if imu is None else imu.value)
        if imu is None:
            degraded.append('no IMU')
        elif R_imu is None:
            degraded.append('IMU orientation invalid')
        depth = self._pick('depth', now, t)
        if depth is None or not math.isfinite(depth.value):
            degraded.append('no depth')
        payload = self._payload(now, t)
        try:
            est = self.estimator.estimate(Measurement(
                lengths=enc.value, tensions=cells.value,
                thrusts=np.zeros(self.model.p) if thrusts is None else thrusts.value,
                payload_kg=0.0 if payload is None else float(payload.value),
                imu_rotation=R_imu,
                depth=None if depth is None or not math.isfinite(depth.value) else depth.value,
                released=None if released is None else released.value))
        except HctRovError as exc:
            return self._no_estimate(t, f'no estimate: {exc}')
        if not est.usable:
            # Nothing beats a wrong pose to control on: the controller holds safely once the
            # last good estimate is stale.
            return StateUpdate(
                t, est, False, self.oMb, self.quaternion, self.twist, tuple(degraded),
                f'estimate {est.status.value} (residual {est.residual:.3g}, condition number '
                f'{est.condition_number:.3g}, excluded cables: '
                f'{", ".join(est.excluded_cables) or "none"}); not published', 'error')
        last, last_t = self.oMb, self._t
        if self.filter is None:
            # The state is the pose as published: a replay that starts from a recorded
            # estimate then starts from the very bits the node went on from.
            oMb = self._set_pose(est.pose[:3], quaternion_from_rotation(rotation(est.pose[3:])))
            self._filter_twist(t, oMb, last, last_t)
        else:
            # The filter goes on from the pose as published, so that a replay seeded from a
            # recorded estimate and its checkpoint goes on from the very same bits.
            if self.filter.continues(t):
                # The conversions are compiled with the step (a fifth of the estimator's step
                # in Python).
                rate_world = None if rate is None or R_imu is None else R_imu.dot(rate)
                payload_kg = 0.0 if payload is None else float(payload.value)
                measured, self.oMb, self.quaternion = self.filter.step_on_estimate(
                    t, est.pose, est.covariance, self.estimator.native_body(payload_kg),
                    self.model.geometry, finite_or(cells.value, est.tensions),
                    np.zeros(self.model.p) if thrusts is None else thrusts.value, self.twist,
                    rate_world)
            else:  # the filter starts afresh at the estimate (no acceleration needed)
                measured = pose_to_se3(est.pose)
                sigma = np.sqrt(np.maximum(est.covariance.diagonal()[:6], 0.0))
                oMf, _ = self.filter.step(t, measured, sigma, np.zeros(6))
                self.filter.oMb = self._set_pose(oMf.translation,
                                                 quaternion_from_rotation(oMf.rotation)).copy()
            self.estimator.oMb = measured  # the kinetostatics warm-start from their own
            self._measured_pose = np.array(est.pose, dtype=float)
            self.twist, self._t = self.filter.twist.copy(), t
        message = est.status.value + (f', degraded: {", ".join(degraded)}' if degraded else '')
        level = 'ok' if est.status is EstimateStatus.OK and not degraded else 'warn'
        return StateUpdate(t, est, True, self.oMb, self.quaternion, self.twist, tuple(degraded),
                           message, level)

    def _payload(self, now: float, t: float) -> _Input | None:
        """The mass at the gripper: the controller's (weighed) one, unless the plan's is newer
        (a controller that stopped saying it); else the plan's, else the declared one."""
        plan = self._pick('payload', now, t) or self._pick('declared_payload', now, t)
        weighed = self._pick('weighed_payload', now, t)
        return weighed if weighed is not None and (plan is None or weighed.stamp >= plan.stamp) \
            else plan

    def _no_estimate(self, t: float, message: str, level: str = 'error') -> StateUpdate:
        return StateUpdate(t, None, False, self.oMb, self.quaternion, self.twist, (), message,
                           level)

    def _filter_twist(self, t: float, oMb: pin.SE3, last: pin.SE3 | None,
                      last_t: float | None) -> None:
        """The twist: the pose differenced on SE(3) over the time since the last estimate,
        through a first-order low-pass at twist_cutoff."""
        if last is not None and last_t is not None and t > last_t:
            dt = t - last_t
            raw = np.concatenate([(oMb.translation - last.translation) / dt,
                                  pin.log3(oMb.rotation @ last.rotation.T) / dt])
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.settings.twist_cutoff * dt)
            self.twist = self.twist + alpha * (raw - self.twist)
        self._t = t


def _imu_parts(value: Any) -> tuple[FloatArray | None, FloatArray | None]:
    """(oRb, body rate) from an `imu` input: a rotation, a (rotation, rate) pair, or None."""
    if value is None:
        return None, None
    if isinstance(value, tuple):
        R, rate = value
        return R, (None if rate is None else np.asarray(rate, dtype=float))
    return value, None

"""The vehicle state the controller works from, from the sensors (no rclpy, no clock).

`StateEstimator` is the estimator half of the sensors-to-commands pipeline: estimator_node, the
in-process loop and `hct-rov replay` feed it the same inputs and take the same outputs. It owns

- the forward kinetostatics (`estimation.Estimator`) on each sensor sample;
- channel exclusion: a stale IMU, depth or thruster command is left out and the estimate is
  reported degraded; a NaN or out-of-range encoder or load cell is left out by the estimator;
- the released cables: a cable the winches were commanded to slacken says nothing of the pose;
- the innovation gate: an IMU attitude or a depth that the state cannot have reached since
  its last instant (further from the state's prediction than `imu_gate` or `depth_gate`,
  widened by what an acceleration of GATE_ACCEL could have done meanwhile) is left out of
  that estimate and said, the rest fixing the pose; with no state to predict from (the first
  estimate, or after an outage), the prediction is the cables' own estimate without them.
  Left out, the sensor is judged against a state the cables fix, and comes back once it
  agrees (a valid quaternion at a wrong attitude, a pressure off by metres, a stranger's
  samples among the driver's);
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
#: What the gate allows the vehicle's motion to change by [m/s^2, rad/s^2]: 0.5 a dt^2 widens
#: it over the time since the state's instant (a 250 kg object let go of throws the vehicle up
#: at about 15 m/s^2; 10 ms later it is 1 mm off the prediction, 0.3 s later 0.7 m).
GATE_ACCEL = 20.0
#: A state older than this [s] predicts nothing: the gate's reference is then the cables' own.
GATE_HORIZON = 0.5
#: The gated channels: (what `degraded` says, the topic the sensor watch names).
_GATED = {'imu': ('IMU disagrees with the cables', 'imu'),
          'depth': ('depth disagrees with the cables', 'pressure')}


@dataclass(frozen=True)
class StateSettings:
    """The estimator's figures (`estimator.*`) plus `input_timeout` [s] (inputs older than
    this are not used) and `twist_cutoff` [Hz] (the twist's low-pass)."""

    estimator: EstimatorSettings
    input_timeout: float = 0.3
    twist_cutoff: float = 3.0
    use_filter: bool = True  #: the Kalman filter (docs/simulation.md)
    filter: FilterSettings = FilterSettings()
    imu_gate: float = 0.1    #: an IMU attitude this far from the prediction is left out [rad]
    depth_gate: float = 0.1  #: a depth this far from the prediction is left out [m]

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
            imu_gate=positive_parameter(params, 'estimator.imu_gate', d.imu_gate),
            depth_gate=positive_parameter(params, 'estimator.depth_gate', d.depth_gate),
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
        self._gated: dict[str, str] = {}  #: the channels the last estimate's gate left out, why
        self._held_out: set[str] = set()  #: those the last gate that could judge left out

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
        # What the sensors read, as the calibration says it stands for.
        if channel == 'encoders':
            value = self.model.cables.lengths_read(value)
        elif channel == 'load_cells':
            value = self.model.cables.tensions_read(value)
        elif channel == 'imu' and value is not None:
            R, rate = _imu_parts(value)
            R = None if R is None else self.model.attitude_read(R)
            value = R if rate is None else (R, rate)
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
            for channel, reason in self._gated.items():
                judged[_GATED[channel][1]] = reason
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
        z = None if depth is None or not math.isfinite(depth.value) else float(depth.value)
        payload = self._payload(now, t)
        measurement = Measurement(
            lengths=enc.value, tensions=cells.value,
            thrusts=np.zeros(self.model.p) if thrusts is None else thrusts.value,
            payload_kg=0.0 if payload is None else float(payload.value),
            imu_rotation=R_imu, depth=z,
            released=None if released is None else released.value)
        try:
            self._gated = {}
            if R_imu is not None or z is not None:
                measurement = self._gate(t, measurement)
                if self._gated:
                    degraded += [_GATED[channel][0] for channel in self._gated]
                    if 'imu' in self._gated:
                        rate = None  # (a wrong attitude's rate is no better)
                    R_imu = measurement.imu_rotation
            est = self.estimator.estimate(measurement)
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

    def _gate(self, t: float, z: Measurement) -> Measurement:
        """The measurement without the IMU attitude or the depth that the cables disagree
        with (`self._gated` says which, and why).

        Each is judged as three standard deviations: a disagreement e is too much when
        e' (S + (g/3)^2 I)^-1 e > 9, g the gate and S the reference's own covariance. The
        first reference is the last usable state moved on by its twist (S = 0, g widened by
        0.5 GATE_ACCEL dt^2): nearly every sample agrees with it, and costs nothing more. One
        that does not is judged again against the cables' own estimate of this sample without
        the IMU and the depth (one more solve; S its covariance, which leaves the yaw they fix
        poorly a wider gate than the roll and pitch), and is left out only if it disagrees with
        that too: a state gone wrong (the vehicle thrown up by a load let go of, its cables
        slack) must not turn a good sensor out. With no usable state within GATE_HORIZON the
        cables' estimate is the only reference. When it is unusable, a sensor is kept (it is
        the estimate's best chance), unless the last gate that could judge left it out (a
        wrong IMU at low tension, the estimate lost without it, must not come back for the
        state having gone stale).

        Raises:
            HctRovError: the measurement is malformed (as `Estimator.estimate`).
        """
        if self.oMb is not None and self._t is not None and 0.0 <= t - self._t <= GATE_HORIZON:
            dt = t - self._t
            suspects = self._judge(z, predicted_attitude(self.oMb.rotation, self.twist[3:], dt),
                                   float(self.oMb.translation[2] + self.twist[2] * dt),
                                   gate_widening(dt), None)
            if not suspects:
                self._held_out = set()
                return z
        else:
            suspects = None
        alone = self.estimator.estimate(replace(z, imu_rotation=None, imu_rpy=None, depth=None))
        if not alone.usable:
            return self._still_out(z)
        out = self._judge(z, rotation(alone.pose[3:]), float(alone.pose[2]), 0.0,
                          alone.covariance)
        if suspects is not None:
            out = {channel: why for channel, why in out.items() if channel in suspects}
        self._gated, self._held_out = out, set(out)
        return self._without(z, out)

    def _judge(self, z: Measurement, R_ref: FloatArray, z_ref: float, widen: float,
               S: FloatArray | None) -> dict[str, str]:
        """The channels of z beyond their gate from the reference attitude R_ref and height
        z_ref [m] (covariance S (6, 6), or none), each with why."""
        s, out = self.settings, {}
        if z.imu_rotation is not None:
            e = pin.log3(z.imu_rotation.dot(R_ref.T))
            g = s.imu_gate + widen
            if _beyond(e, g, None if S is None else S[3:, 3:]):
                out['imu'] = attitude_disagreement(e, g)
        if z.depth is not None:
            off = z.depth - z_ref
            g = s.depth_gate + widen
            if _beyond(np.array([off]), g, None if S is None else S[2:3, 2:3]):
                out['depth'] = (f'depth {z.depth:.3f} m, {off:+.3f} m from what the cables '
                                f'give (gate {g:.3f} m): left out')
        return out

    def _still_out(self, z: Measurement) -> Measurement:
        """z without the channels the last judging gate left out, said so."""
        self._gated = {channel: 'left out since it disagreed with the cables: no estimate to '
                                'take it back against yet' for channel in self._held_out}
        return self._without(z, self._gated)

    @staticmethod
    def _without(z: Measurement, channels: Mapping[str, str]) -> Measurement:
        changes: dict[str, Any] = {
            field: None for channel, field in (('imu', 'imu_rotation'), ('depth', 'depth'))
            if channel in channels and getattr(z, field) is not None}
        return replace(z, **changes) if changes else z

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


def predicted_attitude(R: FloatArray, rate: FloatArray, dt: float) -> FloatArray:
    """The attitude oRb (3, 3) turning at the world-axes `rate` [rad/s] reaches dt [s] later
    (or earlier)."""
    return pin.exp3(rate * dt).dot(R)


def gate_widening(dt: float) -> float:
    """What the vehicle's motion can have changed by over dt [s] at GATE_ACCEL [m, rad]."""
    return 0.5 * GATE_ACCEL * dt * dt


def attitude_disagreement(e: FloatArray, gate: float) -> str:
    """Why an IMU attitude e [rad] (rotation vector, world axes) from the prediction is left
    out, against the `gate` [rad]."""
    return (f'attitude {math.degrees(float(np.linalg.norm(e))):.1f} deg from what the cables '
            f'give (gate {math.degrees(gate):.1f} deg): left out')


def imu_disagrees(R_imu: FloatArray, R_state: FloatArray, rate: FloatArray, dt: float,
                  gate: float) -> str:
    """Why the IMU attitude R_imu of an instant dt [s] after the state's (R_state, turning at
    the world-axes `rate` [rad/s]) is one the state cannot have reached, or '': the
    StateEstimator's gate in flight, for a node that has the state (allocator_node, from
    `odom`: the IMU is out for it when it is out of the estimate). A state more than
    GATE_HORIZON away judges nothing."""
    if not abs(dt) <= GATE_HORIZON:
        return ''
    e = pin.log3(R_imu.dot(predicted_attitude(R_state, rate, dt).T))
    g = gate + gate_widening(dt)
    return attitude_disagreement(e, g) if float(np.linalg.norm(e)) > g else ''


def _beyond(e: FloatArray, gate: float, S: FloatArray | None) -> bool:
    """Whether the disagreement e (n,) is more than three standard deviations, each the
    gate's third, plus the prediction's covariance S (n, n) when it has one."""
    if S is None:
        return float(np.linalg.norm(e)) > gate
    C = S + (gate / 3.0) ** 2 * np.eye(len(e))
    return float(e.dot(np.linalg.solve(C, e))) > 9.0


def _imu_parts(value: Any) -> tuple[FloatArray | None, FloatArray | None]:
    """(oRb, body rate) from an `imu` input: a rotation, a (rotation, rate) pair, or None."""
    if value is None:
        return None, None
    if isinstance(value, tuple):
        R, rate = value
        return R, (None if rate is None else np.asarray(rate, dtype=float))
    return value, None

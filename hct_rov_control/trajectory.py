"""Quintic trajectories on SE(3) (paper eq. 14-16), limits, missions and goal checks.

A segment moves the position along a straight line and the orientation along the shortest
rotation, both with the quintic time scaling s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,
tau = t / T, so it starts and ends at rest. A segment that pre-empts a moving reference starts
with that reference's velocity and acceleration instead (the general quintic with those
boundary values), so the reference never jumps.

Poses are [X, Y, Z, roll, pitch, yaw] [m, rad]; twists and accelerations are world axes,
linear then angular [m/s, rad/s, m/s^2, rad/s^2].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from hct_rov_control.arrays import Vector
from hct_rov_control import _native, yaml_numbers
from hct_rov_control.exceptions import GoalRejected, ModelError
from hct_rov_control.kinematics import pose_to_se3, se3_to_pose
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.records import fast_init

FloatArray = np.ndarray

#: Peak |s'(tau)| and |s''(tau)| of the rest-to-rest quintic scaling.
PEAK_VELOCITY = 15.0 / 8.0
PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)


@dataclass(frozen=True)
class Limits:
    """Planning limits: velocity and acceleration bounds, workspace box, tilt bound."""

    max_linear_velocity: float = 0.1        #: [m/s]
    max_angular_velocity: float = 0.2       #: [rad/s]
    max_linear_acceleration: float = 0.05   #: [m/s^2]
    max_angular_acceleration: float = 0.1   #: [rad/s^2]
    min_duration: float = 1.0               #: [s]
    workspace_min: FloatArray = field(default_factory=lambda: np.array([0.3, 0.3, 0.0]))
    workspace_max: FloatArray = field(default_factory=lambda: np.array([2.9, 4.12, 1.5]))
    max_roll_pitch: float = 0.35            #: [rad]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'Limits':
        """`trajectory.*` and `workspace.*` parameters; defaults above."""
        d = Limits()

        def point(name: str, default: FloatArray) -> FloatArray:
            value = params.get(name, default)
            arr = np.asarray(value, dtype=float) if isinstance(value, (list, tuple, np.ndarray)) \
                else None
            if arr is None or arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ModelError(name, value, 'expected 3 finite numbers [x, y, z] [m]')
            return arr

        lo = point('workspace.min', d.workspace_min)
        hi = point('workspace.max', d.workspace_max)
        if np.any(lo >= hi):
            raise ModelError('workspace.min', lo.tolist(), f'must be below workspace.max {hi.tolist()}')
        return Limits(
            max_linear_velocity=positive_parameter(params, 'trajectory.max_linear_velocity', d.max_linear_velocity),
            max_angular_velocity=positive_parameter(params, 'trajectory.max_angular_velocity', d.max_angular_velocity),
            max_linear_acceleration=positive_parameter(params, 'trajectory.max_linear_acceleration',
                                             d.max_linear_acceleration),
            max_angular_acceleration=positive_parameter(params, 'trajectory.max_angular_acceleration',
                                              d.max_angular_acceleration),
            min_duration=positive_parameter(params, 'trajectory.min_duration', d.min_duration),
            workspace_min=lo, workspace_max=hi,
            max_roll_pitch=positive_parameter(params, 'workspace.max_roll_pitch', d.max_roll_pitch))


def quintic(tau: float) -> tuple[float, float, float]:
    """s, ds/dtau, d2s/dtau2 of the rest-to-rest scaling at tau in [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return (t**3 * (10 - 15 * t + 6 * t * t), 30 * t * t * (1 - t) ** 2,
            60 * t * (1 - t) * (1 - 2 * t))


def shortest_duration(start: Vector, end: Vector, limits: Limits) -> float:
    """The shortest rest-to-rest duration within the limits [s], in closed form.

    Peak speed is distance * 15/8 / T and peak acceleration distance * 10/sqrt(3) / T^2, for
    the translation and for the rotation angle alike.
    """
    oM0, oM1 = pose_to_se3(start), pose_to_se3(end)
    distance = float(np.linalg.norm(oM1.translation - oM0.translation))
    angle = float(np.linalg.norm(pin.log3(oM0.rotation.T @ oM1.rotation)))
    return max(limits.min_duration,
               PEAK_VELOCITY * distance / limits.max_linear_velocity,
               PEAK_VELOCITY * angle / limits.max_angular_velocity,
               math.sqrt(PEAK_ACCELERATION * distance / limits.max_linear_acceleration),
               math.sqrt(PEAK_ACCELERATION * angle / limits.max_angular_acceleration))


@fast_init
@dataclass(frozen=True)
class Setpoint:
    """A reference sample. pose (6,), twist (6,), accel (6,) as in the module docstring."""

    t: float
    pose: FloatArray
    twist: FloatArray
    accel: FloatArray
    segment: int
    progress: float
    holding: bool

    @property
    def oMb(self) -> pin.SE3:
        return pose_to_se3(self.pose)


def _quintic_coefficients(q0: FloatArray, v0: FloatArray, a0: FloatArray, q1: FloatArray,
                          T: float) -> FloatArray:
    """(6, k) coefficients in tau of q(0)=q0, q'(0)=v0, q''(0)=a0, q(1)=q1, q'(1)=q''(1)=0."""
    c1, c2 = v0 * T, 0.5 * a0 * T * T
    h = q1 - q0
    return np.array([q0, c1, c2, 10 * h - 6 * c1 - 3 * c2, -15 * h + 8 * c1 + 3 * c2,
                     6 * h - 3 * c1 - c2])


class Segment:
    """One quintic move from `start` to `end` in `duration` [s], starting at time `t0` [s].

    With `start_twist`/`start_accel` (world axes) it leaves a moving reference smoothly;
    otherwise it is the rest-to-rest segment of the paper.
    """

    def __init__(self, start: Vector, end: Vector, duration: float,
                 t0: float = 0.0, start_twist: Vector | None = None,
                 start_accel: Vector | None = None, index: int = 0) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f'duration must be finite and > 0, got {duration}')
        self.start = np.asarray(start, dtype=float)
        self.end = np.asarray(end, dtype=float)
        self.T = float(duration)
        self.t0 = float(t0)
        self.index = index
        self.oM0 = pose_to_se3(self.start)
        self.oM1 = pose_to_se3(self.end)
        R0 = self.oM0.rotation
        v0 = np.zeros(6) if start_twist is None else np.asarray(start_twist, dtype=float)
        a0 = np.zeros(6) if start_accel is None else np.asarray(start_accel, dtype=float)
        # The rotation is r(t) in R0's axes: R(t) = R0 exp(r); at r = 0, r' is the body rate.
        rot_end = pin.log3(R0.T @ self.oM1.rotation)
        q0 = np.zeros(6)
        q0[:3] = self.oM0.translation
        q1 = np.r_[self.oM1.translation, rot_end]
        #: (6, 6): row k multiplies tau^k, a column per axis of q = [X, Y, Z, r] [m, rad],
        #: with the orientation R0 exp3(r)
        self.coefficients = _quintic_coefficients(q0, np.r_[v0[:3], R0.T @ v0[3:]],
                                                  np.r_[a0[:3], R0.T @ a0[3:]], q1, self.T)
        # Leaving a rotation at rest, r(t) stays on one axis u: Jr(r) u = u, so the world
        # rate is R r' and the angular acceleration R r'' exactly (no Jr derivative needed).
        self.one_axis = not np.any(v0[3:]) and not np.any(a0[3:])
        self._compile()

    def _compile(self) -> None:
        # The sample, compiled (native/trajectory.hpp): a reference every control tick, in the
        # loop and in trajectory_node, was about 30 us of numpy calls.
        self._native = _native.QuinticSegment(self.coefficients, self.T, self.oM0.rotation,
                                              self.one_axis)

    def __getstate__(self) -> dict[str, Any]:  # pickles: the compiled sample is rebuilt
        return {k: v for k, v in self.__dict__.items() if k != '_native'}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._compile()

    @property
    def t_end(self) -> float:
        return self.t0 + self.T

    def sample(self, t: float) -> Setpoint:
        """The reference at absolute time `t` [s] (held at the ends outside the segment)."""
        tau = min(max((t - self.t0) / self.T, 0.0), 1.0)
        s = self._native.sample(tau)
        return Setpoint(t=t, pose=s[:6], twist=s[6:12], accel=s[12:], segment=self.index,
                        progress=tau, holding=tau >= 1.0)


def within_limits(segment: Segment, limits: Limits, samples: int = 201) -> bool:
    """True when sampled speeds and accelerations stay within the limits (1e-6 relative)."""
    tol = 1.0 + 1e-6
    for t in np.linspace(segment.t0, segment.t_end, samples):
        sp = segment.sample(float(t))
        if (np.linalg.norm(sp.twist[:3]) > limits.max_linear_velocity * tol or
                np.linalg.norm(sp.twist[3:]) > limits.max_angular_velocity * tol or
                np.linalg.norm(sp.accel[:3]) > limits.max_linear_acceleration * tol or
                np.linalg.norm(sp.accel[3:]) > limits.max_angular_acceleration * tol):
            return False
    return True


def segment_from(current: Setpoint, goal: Vector, limits: Limits,
                 duration: float | None = None, index: int = 0) -> Segment:
    """A segment that leaves the reference `current` (possibly moving) for `goal`.

    Without `duration`, the shortest rest-to-rest duration, stretched by 25 % steps until the
    sampled motion respects the limits (a moving start can need more time).
    """
    moving = bool(np.any(current.twist) or np.any(current.accel))
    if duration is not None:
        return Segment(current.pose, goal, duration, current.t, current.twist, current.accel, index)
    T = shortest_duration(current.pose, goal, limits)
    seg = Segment(current.pose, goal, T, current.t, current.twist, current.accel, index)
    for _ in range(30):
        if not moving or within_limits(seg, limits):
            break
        T *= 1.25
        seg = Segment(current.pose, goal, T, current.t, current.twist, current.accel, index)
    return seg


# --------------------------------------------------------------------------------------------
# Goal checks


def check_goal(pose: Vector, frame_id: str, model: HctRovModel, limits: Limits) -> FloatArray:
    """Validate a goal pose; return it as an array.

    Raises:
        GoalRejected: naming the field: non-finite values, the wrong frame, outside the
            workspace box, roll or pitch beyond `max_roll_pitch`.
    """
    goal = np.asarray(pose, dtype=float)
    names = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
    if goal.shape != (6,):
        raise GoalRejected('pose', list(pose), 'expected [x, y, z, roll, pitch, yaw]')
    for k, name in enumerate(names):
        if not math.isfinite(goal[k]):
            raise GoalRejected(name, float(goal[k]), 'must be finite')
    if frame_id != model.frame_id:
        raise GoalRejected('frame_id', frame_id, f'goals must be in "{model.frame_id}"')
    for k, name in enumerate(names[:3]):
        lo, hi = limits.workspace_min[k], limits.workspace_max[k]
        if not lo <= goal[k] <= hi:
            raise GoalRejected(name, float(goal[k]),
                               f'outside the workspace box [{lo:g}, {hi:g}] m')
    for k, name in ((3, 'roll'), (4, 'pitch')):
        if abs(goal[k]) > limits.max_roll_pitch:
            raise GoalRejected(name, float(goal[k]),
                               f'beyond the tilt limit +-{limits.max_roll_pitch:g} rad')
    return goal


def goal_from_quaternion_pose(position: Vector, quaternion_xyzw: Vector) -> FloatArray:
    """[x, y, z, roll, pitch, yaw] from a position and an (x, y, z, w) quaternion."""
    values = [*position, *quaternion_xyzw]
    if not all(math.isfinite(v) for v in values):
        raise GoalRejected('pose', values, 'must be finite')
    x, y, z, w = quaternion_xyzw
    quat = pin.Quaternion(w, x, y, z)
    norm = quat.norm()
    if not math.isfinite(norm) or norm < 1e-9:
        # A norm that overflows would normalise to NaN, or to the identity: refuse it.
        raise GoalRejected('orientation', list(quaternion_xyzw),
                           f'quaternion norm must be finite and > 0 (is {norm:g})')
    quat.normalize()
    return se3_to_pose(pin.SE3(quat.matrix(), np.asarray(position, dtype=float)))


def goal_from_2d_click(position: Vector, quaternion_xyzw: Vector, current: Vector,
                       depth: float | None = None) -> FloatArray:
    """A 6-DOF goal [x, y, z, roll, pitch, yaw] from a 2-D click (RViz's "2D Goal Pose": a
    position on the fixed frame's z = 0 and a rotation about z): x, y and yaw from the click;
    z from `depth` [m] (a height in the world frame), or the `current` pose's (6,) when None;
    roll and pitch the current pose's (z = 0 is the pool's floor, not a depth asked for).

    Raises:
        GoalRejected: the click is not finite, or its quaternion has no norm.
    """
    click = goal_from_quaternion_pose(position, quaternion_xyzw)
    goal = np.array(current, dtype=float)
    goal[0], goal[1], goal[5] = click[0], click[1], click[5]
    if depth is not None:
        goal[2] = depth
    return goal


# --------------------------------------------------------------------------------------------
# Missions


@dataclass(frozen=True)
class Event:
    """Something that happens at time `t` [s] of a mission, e.g. attach_payload."""

    t: float
    kind: str
    mass_in_water: float | None = 0.0  #: [kg]; None: an attach of unknown mass


@dataclass
class Plan:
    """Segments laid end to end, with dwells between them and events at given times."""

    segments: list[Segment]
    events: list[Event]
    #: Time over which an attach or detach transfers the payload's weight [s]: the object leaves
    #: the floor (or is set down) progressively, not in one control tick.
    payload_ramp: float = 1.0

    def payload_at(self, t: float) -> float:
        """Mass in water the plan has at the gripper at time t [s], ramping at each event (an
        attach of unknown mass counts 0 kg: the plan carries no payload, the suite finds it)."""
        return self._ramped(t, lambda e: e.mass_in_water or 0.0)

    def payload_fraction_at(self, t: float) -> float:
        """The share [0, 1] of the attached object's weight at the gripper at time t [s]: what
        the world does, whatever mass the plan believes."""
        return self._ramped(t, lambda e: 1.0)

    def payload_rates_at(self, t: float) -> tuple[float, float]:
        """d/dt of payload_at [kg/s] and of payload_fraction_at [1/s] just after t [s]: the
        slopes of the ramps (piecewise linear in t, so a forward difference is exact but within
        1e-4 s of a ramp's end)."""
        h = 1e-4
        return ((self.payload_at(t + h) - self.payload_at(t)) / h,
                (self.payload_fraction_at(t + h) - self.payload_fraction_at(t)) / h)

    @property
    def payload_known(self) -> bool:
        """Every attach event has a mass."""
        return all(e.mass_in_water is not None for e in self.events)

    def _ramped(self, t: float, attached: Callable[['Event'], float]) -> float:
        value = 0.0
        for event in self.events:
            if t <= event.t:
                break
            target = attached(event) if event.kind == 'attach_payload' else 0.0
            fraction = min(1.0, (t - event.t) / self.payload_ramp) if self.payload_ramp > 0 else 1.0
            value = value + (target - value) * fraction
        return value

    def shifted(self, t0: float) -> 'Plan':
        """The same plan starting at time t0 [s] instead of 0 (a node's clock)."""
        for seg in self.segments:
            seg.t0 += t0
        return Plan(self.segments, [Event(e.t + t0, e.kind, e.mass_in_water) for e in self.events],
                    self.payload_ramp)

    @property
    def duration(self) -> float:
        return self.segments[-1].t_end if self.segments else 0.0

    def sample(self, t: float) -> Setpoint:
        for seg in self.segments:
            if t < seg.t_end:
                if t < seg.t0:  # dwelling before this segment: hold its start
                    out = seg.sample(seg.t0)
                    return Setpoint(t, out.pose, np.zeros(6), np.zeros(6), seg.index, 0.0, True)
                return seg.sample(t)
        last = self.segments[-1].sample(self.segments[-1].t_end)
        return Setpoint(t, last.pose, np.zeros(6), np.zeros(6), last.segment, 1.0, True)


EVENT_KINDS = ('attach_payload', 'detach_payload')
#: The keys a mission file may have, and each kind of step (by its first key).
MISSION_KEYS = ('name', 'payload_kg', 'payload_ramp_s', 'steps')
STEP_KEYS = {'goto': ('goto', 'duration', 'until'), 'dwell': ('dwell',), 'event': ('event',)}


def _refuse_unknown_keys(where: str, given: Mapping[str, Any], known: Sequence[str]) -> None:
    """A key no mission has (a misspelt `until` would fly the shortest duration without a
    word) is refused by name, with the nearest known one.

    Raises:
        ModelError: naming the first unknown key.
    """
    import difflib

    for key in given:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
            hint = f'; did you mean {close[0]}?' if close else f'; known: {", ".join(known)}'
            raise ModelError(f'{where}.{key}', given[key], f'unknown key{hint}')
#: A mission's (or `--payload`'s) word for a payload whose mass nobody knows in advance.
UNKNOWN = 'unknown'


def is_unknown(value: Any) -> bool:
    """A payload declared "unknown" (any case)."""
    return isinstance(value, str) and value.strip().lower() == UNKNOWN


def _read_mission(path: Path) -> Mapping[str, Any]:
    """A mission file's mapping, its keys checked.

    Raises:
        ModelError: unreadable, no "steps" list, or a key no mission has.
    """
    try:
        doc = yaml_numbers.load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ModelError('mission', str(path), f'cannot read mission file: {exc}') from exc
    if not isinstance(doc, Mapping) or not isinstance(doc.get('steps'), list):
        raise ModelError('mission.steps', None, f'{path}: expected a mapping with a "steps" list')
    _refuse_unknown_keys('mission', doc, MISSION_KEYS)
    return doc


def _payload_of(mass: Any) -> float | None:
    """A mission's payload [kg] in water, None for "unknown".

    Raises:
        ModelError: neither a mass >= 0 nor "unknown".
    """
    if is_unknown(mass):
        return None
    if isinstance(mass, bool) or not isinstance(mass, (int, float)) or \
            not math.isfinite(mass) or mass < 0:
        raise ModelError('mission.payload_kg', mass,
                         'expected a mass in water >= 0 [kg] or "unknown"')
    return float(mass)


def mission_payload(path: str | Path) -> float | str:
    """The mass in water [kg] a mission file's object has (`payload_kg`, 0 when absent), or
    "unknown".

    Raises:
        ModelError: the file is not a mission, or its payload_kg is neither.
    """
    mass = _payload_of(_read_mission(Path(path)).get('payload_kg', 0.0))
    return UNKNOWN if mass is None else mass


def load_mission(path: str | Path, model: HctRovModel, limits: Limits,
                 payload_kg: float | str | None = None) -> Plan:
    """Read a mission file (see config/missions/paper.yaml) into a plan starting at home.

    Steps, in order: ``{goto: POSE|home, duration: S}`` or ``{goto: ..., until: T}`` (arrive at
    absolute time T) or ``{goto: ...}`` (the shortest duration); ``{dwell: S}``;
    ``{event: attach_payload}`` or ``{event: detach_payload}``. `payload_kg` overrides the file's
    ``payload_kg``; either may be "unknown" (the plan then carries no payload: its attach
    events have mass None). ``payload_ramp_s`` (default 1 s) is how long an attach or detach
    takes.

    Raises:
        ModelError: naming the step and field that is wrong.
        GoalRejected: a waypoint outside the workspace or tilt limits.
    """
    doc = _read_mission(Path(path))
    mass = _payload_of(doc.get('payload_kg', 0.0) if payload_kg is None else payload_kg)
    ramp = doc.get('payload_ramp_s', 1.0)
    if isinstance(ramp, bool) or not isinstance(ramp, (int, float)) or not math.isfinite(ramp) \
            or ramp < 0:
        raise ModelError('mission.payload_ramp_s', ramp, 'expected a time >= 0 [s]')
    pose = model.home.copy()
    t = 0.0
    segments: list[Segment] = []
    events: list[Event] = []
    for k, step in enumerate(doc['steps']):
        where = f'mission.steps[{k}]'
        if not isinstance(step, Mapping):
            raise ModelError(where, step, 'expected a mapping')
        kind = next((k for k in STEP_KEYS if k in step), None)
        if kind is not None:
            _refuse_unknown_keys(where, step, STEP_KEYS[kind])
        if 'duration' in step and 'until' in step:
            raise ModelError(f'{where}.until', step['until'], 'a goto takes duration or until, '
                             'not both')
        if 'goto' in step:
            target = model.home.copy() if step['goto'] == 'home' else step['goto']
            if not isinstance(target, (list, tuple, np.ndarray)) or len(target) != 6:
                raise ModelError(f'{where}.goto', step['goto'],
                                 'expected "home" or [x, y, z, roll, pitch, yaw]')
            goal = check_goal(target, model.frame_id, model, limits)
            if 'until' in step:
                duration = float(step['until']) - t
                if not math.isfinite(duration) or duration <= 0:
                    raise ModelError(f'{where}.until', step['until'], f'must be after t = {t:g} s')
            else:
                duration = float(step.get('duration', shortest_duration(pose, goal, limits)))
                if not math.isfinite(duration) or duration <= 0:
                    raise ModelError(f'{where}.duration', step.get('duration'), 'must be > 0 [s]')
            segments.append(Segment(pose, goal, duration, t, index=len(segments)))
            pose, t = goal, t + duration
        elif 'dwell' in step:
            dwell = step['dwell']
            if isinstance(dwell, bool) or not isinstance(dwell, (int, float)) or dwell < 0:
                raise ModelError(f'{where}.dwell', dwell, 'expected a time >= 0 [s]')
            t += float(dwell)  # Plan.sample holds the previous pose until the next segment
        elif 'event' in step:
            if step['event'] not in EVENT_KINDS:
                raise ModelError(f'{where}.event', step['event'], f'expected one of {EVENT_KINDS}')
            events.append(Event(t, step['event'], (None if mass is None else float(mass))
                                if step['event'] == 'attach_payload' else 0.0))
        else:
            raise ModelError(where, dict(step), 'expected a goto, dwell or event step')
    if not segments:
        raise ModelError('mission.steps', doc['steps'], 'the mission has no goto step')
    return Plan(segments, events, float(ramp))


@dataclass(frozen=True)
class Settling:
    """When a goal counts as reached: the estimated position within `tolerance` [m] of it,
    moving slower than `max_speed` [m/s], both held for `hold` [s]."""

    tolerance: float = 0.05
    max_speed: float = 0.02
    hold: float = 0.5

    def unsettled(self, track: Sequence[tuple[float, Vector]], goal: Vector) -> str | None:
        """Why the estimates `track` [(stamp [s], position [m] (3,)), oldest first] do not say
        the vehicle has arrived at the position `goal` [m]; None once they do.

        The speed is the displacement over the held window divided by its length: the
        estimate's own noise, differentiated sample by sample, would read a vehicle at rest
        as moving."""
        if not track:
            return 'no estimated pose to confirm it'
        goal = np.asarray(goal, dtype=float)
        t_end, p_end = track[-1]
        error = float(np.linalg.norm(np.asarray(p_end) - goal))
        if error > self.tolerance:
            return f'the estimate is {error:.3f} m from it, over mission.tolerance {self.tolerance:g} m'
        start = t_end - self.hold
        if track[0][0] > start:
            return f'the estimate has been within mission.tolerance for under {self.hold:g} s'
        window = [(t, np.asarray(p)) for t, p in track if t >= start]
        # The sample at or before the window's start anchors it (the window then spans `hold`).
        anchor = next((t, np.asarray(p)) for t, p in reversed(track) if t <= start)
        worst = max(float(np.linalg.norm(p - goal)) for _, p in window)
        if worst > self.tolerance:
            return (f'the estimate left mission.tolerance ({worst:.3f} m) within the last '
                    f'{self.hold:g} s')
        span = t_end - anchor[0]
        speed = float(np.linalg.norm(np.asarray(p_end) - anchor[1])) / span if span > 0 else 0.0
        if speed > self.max_speed:
            return (f'the vehicle is still moving: {speed:.3f} m/s over the last {span:.2f} s, '
                    f'over mission.settle_speed {self.max_speed:g} m/s')
        return None

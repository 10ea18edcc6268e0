"""The pre-flight check: can the healthy actuators fly a plan with its payload?

The plan is sampled every `dt`; at each sample the actuators must give the wrench of the
plan's own motion (its accelerations and speeds, through the rigid body) and the payload it
carries then, with every corner of the disturbance box. The check is the capacity model's
(capacity.py): the sample passes when the planned payload lies in the interval the actuators
hold there. `hct-rov check-mission` and trajectory_node run it on every goal and mission.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hct_rov_control.arrays import Vector
from hct_rov_control.allocation import Allocator
from hct_rov_control.capacity import Capacity, CaseCapacity, FaultCase, fault_cases, static_wrenches
from hct_rov_control.dynamics import Payload, RigidBody, required_wrench
from hct_rov_control.model import HctRovModel
from hct_rov_control.trajectory import Plan

FloatArray = np.ndarray
#: Samples per second of plan (a 40 s quintic changes its wrench slowly: 5 Hz finds its peak
#: acceleration within 0.2 s).
DEFAULT_RATE = 5.0


@dataclass(frozen=True)
class Shortfall:
    """Where a case cannot fly the plan.

    Attributes:
        t: plan time [s]; pose: [m, rad] (6,); case: the lost actuators.
        payload_kg: the plan's payload then [kg]; max_payload_kg: what the case holds there
            [kg] (None: nothing, not even the empty vehicle).
        missing_wrench: what the allocation QP leaves unmade of the wanted wrench [N, N m] (6,)
            (without the disturbance box).
    """

    t: float
    pose: FloatArray
    case: FaultCase
    payload_kg: float
    max_payload_kg: float | None
    missing_wrench: FloatArray

    def describe(self) -> str:
        held = 'nothing' if self.max_payload_kg is None else f'{self.max_payload_kg:.1f} kg'
        pose = ', '.join(f'{v:.3f}' for v in self.pose)
        missing = ', '.join(f'{v:.1f}' for v in self.missing_wrench)
        # The QP's wrench error leaves the disturbance box out: a plan short only of its
        # margin misses nothing without it, and says so.
        within = ' (the shortfall is the disturbance margin\'s)' \
            if np.max(np.abs(self.missing_wrench)) < 0.05 else ''
        return (f'beyond capacity at t = {self.t:.1f} s, pose [{pose}], case {self.case.name}: '
                f'{self.payload_kg:g} kg planned, {held} held; missing wrench [{missing}] N, '
                f'N m{within}')

    def within(self, force: float, moment: float) -> bool:
        """Whether the missing wrench is at most `force` [N] on each force axis and `moment`
        [N m] on each moment axis."""
        w = np.abs(self.missing_wrench)
        return float(np.max(w[:3])) <= force and float(np.max(w[3:])) <= moment

    def to_json(self) -> dict:
        return {'t': self.t, 'pose': self.pose.tolist(), 'fault': self.case.fault,
                'lost': list(self.case.lost), 'payload_kg': self.payload_kg,
                'max_payload_kg': self.max_payload_kg,
                'missing_wrench': self.missing_wrench.tolist()}


@dataclass(frozen=True)
class PreflightReport:
    """The check of one plan.

    Attributes:
        feasible: the healthy actuators (the first case) fly the whole plan.
        fault_tolerant: every single-loss case flies it too (None: not checked).
        shortfall: the first sample the healthy actuators cannot fly.
        fault_shortfalls: the first such sample of each single-loss case that fails.
        min_spare_kg: the least spare payload of the healthy case along the plan [kg], at
            `min_spare_t` [s].
        payload_known: False when the plan's payload is unknown (checked at `assumed_kg`).
    """

    feasible: bool
    fault_tolerant: bool | None
    shortfall: Shortfall | None
    fault_shortfalls: list[Shortfall]
    min_spare_kg: float | None
    min_spare_t: float
    samples: int
    payload_known: bool
    assumed_kg: float
    margin: FloatArray
    disabled: tuple[str, ...] = field(default=())

    def reason(self, require_fault_tolerance: bool = False) -> str:
        """One line: why the plan is refused, or "" when it is accepted."""
        if self.shortfall is not None:
            return self.shortfall.describe()
        if require_fault_tolerance and self.fault_shortfalls:
            first = self.fault_shortfalls[0]
            return (f'not fault-tolerant: {len(self.fault_shortfalls)} single losses leave the '
                    f'payload beyond capacity, first {first.describe()}')
        return ''

    def to_json(self) -> dict:
        return {'feasible': self.feasible, 'fault_tolerant': self.fault_tolerant,
                'shortfall': self.shortfall.to_json() if self.shortfall else None,
                'fault_shortfalls': [s.to_json() for s in self.fault_shortfalls],
                'min_spare_kg': self.min_spare_kg, 'min_spare_t': self.min_spare_t,
                'samples': self.samples, 'payload_known': self.payload_known,
                'assumed_kg': self.assumed_kg, 'margin': self.margin.tolist(),
                'disabled': list(self.disabled)}


def check_plan(model: HctRovModel, plan: Plan, disabled: Sequence[str] = (),
               margin: Vector | None = None, fault_tolerance: bool = False,
               payload_kg: float | None = None, carried_kg: float = 0.0,
               extra_wrench: FloatArray | None = None, rate: float = DEFAULT_RATE,
               window: tuple[float, float] | None = None,
               tolerance: tuple[float, float] | None = None) -> PreflightReport:
    """Sample `plan` at `rate` [Hz] and check it against the capacity of the actuators that are
    not `disabled` (and, with `fault_tolerance`, of each single loss among them).

    Args:
        payload_kg: the mass in water [kg] to check instead of the plan's, at the times the
            plan carries one (its attach events); an unknown plan payload is checked at this,
            or at 0 kg.
        carried_kg: what the gripper already holds when the plan starts [kg] (a goal's).
        extra_wrench: a constant wrench the actuators must also give (world axes about the
            body origin [N, N m]; a known disturbance's opposite).
        window: only the plan's times in [start, end] [s] (default: all of it).
        tolerance: (force [N], moment [N m]): a sample the actuators miss by no more than
            this on every axis still flies (what the controller's abandon rule forgives,
            `health.abort_force_tolerance` and `abort_moment_tolerance`); None: any miss.
    """
    cases = fault_cases(model, 'single' if fault_tolerance else 'none', disabled)
    capacity = Capacity(model, cases, margin)
    allocator = Allocator(model)
    allocator.set_disabled(cases[0].lost)
    body = RigidBody(model)
    known = plan.payload_known
    assumed = 0.0 if payload_kg is None else float(payload_kg)
    start, end = window or (plan.segments[0].t0, plan.duration)
    # On the plan's own grid (multiples of 1 / rate), whatever the window: two checks of
    # adjoining windows, or of one from an earlier start, sample the same instants.
    grid = np.arange(math.ceil(start * rate - 1e-9), math.floor(end * rate + 1e-9) + 1) / rate
    times = np.unique(np.r_[start, grid, end, [e.t + plan.payload_ramp for e in plan.events]])
    times = times[(times >= start) & (times <= end)]
    extra = np.zeros(6) if extra_wrench is None else np.asarray(extra_wrench, dtype=float)
    shortfall: Shortfall | None = None
    firsts: dict[int, Shortfall] = {}
    spare, spare_t = np.inf, 0.0
    for t in times:
        t = float(t)
        sp = plan.sample(t)
        if payload_kg is not None or not known:
            kg = carried_kg + assumed * plan.payload_fraction_at(t)
        else:
            kg = carried_kg + plan.payload_at(t)
        carried = body.with_payload(Payload(mass_in_water=kg))
        wanted = required_wrench(carried, sp.oMb, sp.twist, sp.accel) + extra
        w0, d = static_wrenches(model, sp.oMb.rotation)
        results = capacity.at_pose(sp.pose, kg, wanted - (w0 + kg * d))
        nominal = results[0]
        if nominal.max_payload_kg is not None and nominal.max_payload_kg - kg < spare:
            spare, spare_t = nominal.max_payload_kg - kg, t
        for k, result in enumerate(results):
            if k in firsts or result.holds(kg):
                continue
            missed = _shortfall(t, sp.pose, result, kg, wanted, allocator, capacity)
            if tolerance is not None and missed.within(*tolerance):
                continue
            if k == 0 and nominal.max_payload_kg is None:
                spare, spare_t = -np.inf, t
            firsts[k] = missed
        if 0 in firsts and shortfall is None:
            shortfall = firsts[0]
            if not fault_tolerance:
                break
    singles = [firsts[k] for k in sorted(firsts) if k > 0]
    return PreflightReport(
        feasible=shortfall is None,
        fault_tolerant=(shortfall is None and not singles) if fault_tolerance else None,
        shortfall=shortfall, fault_shortfalls=singles,
        min_spare_kg=None if not np.isfinite(spare) else float(spare), min_spare_t=spare_t,
        samples=len(times), payload_known=known or payload_kg is not None, assumed_kg=assumed,
        margin=capacity.margin, disabled=tuple(cases[0].lost))


def _shortfall(t: float, pose: FloatArray, result: CaseCapacity, kg: float, wanted: FloatArray,
               allocator: Allocator, capacity: Capacity) -> Shortfall:
    allocator.set_disabled(result.case.lost)
    missing = allocator.solve(pose, wanted).wrench_error
    allocator.set_disabled(capacity.cases[0].lost)
    return Shortfall(t, np.asarray(pose, dtype=float).copy(), result.case, kg,
                     result.max_payload_kg, np.asarray(missing, dtype=float))

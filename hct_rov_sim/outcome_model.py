"""What the capacity model predicts a flight ends as (no rclpy).

A world (`sim.truth.*`) can carry a payload the plan does not know, be out of trim, have weak
thrusters or a steady push on it. The prediction checks the mission's plan against the
capacity of the world's own actuators, holding the world's payload:

- the world's vehicle: its mass, displaced mass, COM and COB (`Truth.world_model`);
- the thrusters' bounds scaled by their efficiency (a T200 at 80 % gives 80 % of -70..60 N);
- the world's constant disturbance, and the steady drag of the current on a vehicle at rest
  (the plant's damping), as a wrench the actuators must also give;
- the truth's payload where it has one, else the plan's (an unknown one: the truth's).

"success" where the plan is within that capacity everywhere, else "abandoned" (the suite's
safe end beyond capacity). The robustness matrix and the paper's scenarios take their
expected outcomes from here.

`predict_final_state` says which of the summary's final states (closed_loop.FINAL_STATES) a
flight with faults ends in, by the supervisor's rule (hct_rov_control.supervisor) on the
model's capacity with the disturbance box `capacity.margin`:

- after an actuator fault, the first instant from the grasp on at which the object is beyond
  what is left: before the attach ramp ends the grasp is refused ("grasp_refused"), after it
  the object is let go of ("released"); with `safety.overload_response: hold`, "abandoned";
- an object that falls off while held: "dropped";
- a world the model's capacity holds but the world's own does not: "abandoned";
- else "degraded" when a fault was injected (the suite flies through it), "nominal" when
  none was.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.health import HealthSettings
from hct_rov_control.kinematics import rotation
from hct_rov_control.model import HctRovModel, model_from_parameters
from hct_rov_control.preflight import PreflightReport, check_plan
from hct_rov_control.trajectory import Limits, is_unknown, load_mission
from hct_rov_sim.truth import Truth

SUCCESS, ABANDONED = 'success', 'abandoned'


@dataclass(frozen=True)
class Prediction:
    """The predicted end of a flight and the check behind it."""

    outcome: str              #: "success" or "abandoned"
    payload_kg: float         #: the world's payload [kg]
    report: PreflightReport

    @property
    def reason(self) -> str:
        return self.report.reason()


def world_capacity_model(model: HctRovModel, truth: Truth) -> HctRovModel:
    """The world's vehicle with its thrusters' real bounds."""
    world = truth.world_model(model)
    if truth.thruster_efficiency is None:
        return world
    efficiency = truth.per_item('thruster_efficiency', model.p, 1.0)
    params = dict(world.parameters)
    params['thrusters.force_min'] = (world.thrusters.force_min * efficiency).tolist()
    params['thrusters.force_max'] = (world.thrusters.force_max * efficiency).tolist()
    return model_from_parameters(params)


def steady_wrench(world: HctRovModel, truth: Truth) -> np.ndarray:
    """The constant wrench the actuators must give against the world [N, N m] (6,): minus the
    disturbance, and minus the current's drag (the world's vehicle damping, `sim.damping_*`) on
    the vehicle at rest at the home yaw."""
    extra = np.zeros(6)
    if truth.disturbance is not None:
        extra -= truth.disturbance
    if truth.current is not None and np.any(truth.current):
        R = rotation(world.home[3:6])
        v = R.T @ np.asarray(truth.current, dtype=float)   # water past the hull, body axes
        vehicle = world.vehicle
        extra[:3] -= R @ ((vehicle.damping_linear[:3] + vehicle.damping_quadratic[:3] * np.abs(v)) * v)
    return extra


#: The fault kinds (hct_rov_sim.faults) that take an actuator out of the set: a stopped
#: thruster, a broken cable, a winch that slips (its cable released). The sensor faults leave
#: the capacity as it is; a drop leaves the vehicle lighter.
ACTUATOR_FAULTS = {'thruster': 'thrusters', 'cable': 'cables', 'slack': 'cables'}


def predict(params: Mapping[str, Any], mission: Path, mode: str, plan_payload: float | str,
            faults: Sequence[Any] = (), forgiving: bool = True) -> Prediction:
    """The predicted outcome of flying `mission` in `mode` ("hct" or "rov") with the plan's
    payload `plan_payload` [kg] (or "unknown") in the world `params` describe (the model's
    parameters with `sim.truth.*`), with `faults` (hct_rov_sim.faults.Fault: kind, 1-based
    index, time [s]) injected: the plan is checked before each actuator fault with what is
    left then, and after it without that actuator. `forgiving`: a miss the controller's
    abandon rule forgives (`health.abort_force_tolerance`, `abort_moment_tolerance`) is
    flown through; else any miss is a shortfall."""
    model = model_from_parameters(params)
    truth = Truth.from_parameters(params, model)
    world = world_capacity_model(model, truth)
    plan = load_mission(mission, model, Limits.from_parameters(params),
                        'unknown' if is_unknown(plan_payload) else plan_payload)
    if truth.payload_kg is not None:
        kg = float(truth.payload_kg)
    else:
        kg = 0.0 if is_unknown(plan_payload) else float(plan_payload)
    base: tuple[str, ...] = model.cables.names if mode == 'rov' else ()
    extra = steady_wrench(world, truth)
    dropped = min((f.t for f in faults if f.kind == 'drop'), default=math.inf)
    losses = [(f.t, getattr(model, ACTUATOR_FAULTS[f.kind]).names[f.index - 1])
              for f in faults if f.kind in ACTUATOR_FAULTS]
    edges = sorted({0.0, plan.duration, *(t for t, _ in losses),
                    *([dropped] if dropped < plan.duration else [])})
    edges = [t for t in edges if 0.0 <= t <= plan.duration]
    health = HealthSettings.from_parameters(params)
    # A miss the controller's abandon rule forgives is flown through (measured: a world
    # predicted abandoned on 0.1 N m flew the mission nominally).
    tolerance = (health.abort_force_tolerance, health.abort_moment_tolerance) \
        if forgiving else None
    report: PreflightReport | None = None
    for start, end in zip(edges[:-1], edges[1:]):
        lost = tuple(dict.fromkeys(base + tuple(n for t, n in losses if t <= start)))
        report = check_plan(world, plan, lost, payload_kg=0.0 if start >= dropped else kg,
                            extra_wrench=extra, window=(start, end), tolerance=tolerance)
        if not report.feasible:
            break
    assert report is not None  # (edges has the plan's start and end: one window at least)
    return Prediction(SUCCESS if report.feasible else ABANDONED, kg, report)


#: The sensor faults: the capacity is the healthy one; the suite flies through them.
SENSOR_FAULTS = ('encoder', 'load_cell', 'imu', 'pressure')


@dataclass(frozen=True)
class StatePrediction:
    """The predicted final state of a flight with faults, and why.

    `also` holds the final states of a marginal world: one the capacity model puts on the
    other side of a limit at the object's mass than at the mass the suite weighed it at (a
    weigh takes every change of vertical force the model does not explain for the object's:
    thrusters weaker than their commands, say). Either end is then the model's answer; how
    far the weighs are off is reported beside (monte_carlo.summarize)."""

    final_state: str
    reason: str
    t: float | None = None   #: when the decisive event comes [s] (None: none does)
    also: tuple[str, ...] = ()

    def admits(self, actual: str) -> bool:
        """Whether a flight that ended in `actual` ended as predicted (`outcome_matches`)."""
        return any(outcome_matches(state, actual) for state in (self.final_state, *self.also))


def predict_final_state(params: Mapping[str, Any], mission: Path, mode: str,
                        plan_payload: float | str, faults: Sequence[Any] = (),
                        weighed_kg: float | None = None) -> StatePrediction:
    """The final state (closed_loop.FINAL_STATES) a flight of `mission` in `mode` with the
    plan's payload `plan_payload` [kg] or "unknown", in the world `params` describe, with
    `faults` (hct_rov_sim.faults.Fault) injected, is predicted to end in.

    The supervisor decides on the object's mass in water; the world's own actuators fail
    where they do with it; whichever comes first ends the flight. `weighed_kg` [kg]: the
    mass the flight weighed the object at (summary `weighed_object_kg`); where the
    supervisor's decision differs at it, the world is marginal (`StatePrediction.also`)."""
    model = model_from_parameters(params)
    truth = Truth.from_parameters(params, model)
    plan = load_mission(mission, model, Limits.from_parameters(params),
                        'unknown' if is_unknown(plan_payload) else plan_payload)
    kg = float(truth.payload_kg) if truth.payload_kg is not None else (
        0.0 if is_unknown(plan_payload) else float(plan_payload))
    ordered = sorted(faults, key=lambda f: f.t)
    world = predict(params, mission, mode, plan_payload, faults)
    believed = (kg,) if weighed_kg is None or kg == 0.0 else (kg, float(weighed_kg))
    first, *rest = [_first_end(model, params, plan, mode, m, ordered, world)
                    for m in dict.fromkeys(believed)]
    states = [p.final_state for p in rest]
    # (Where the forgiving check found the object held everywhere, nothing was missed.)
    spare = world.report.min_spare_kg
    strict = world.report if world.report.feasible and spare is not None and spare >= 0.0 \
        else predict(params, mission, mode, plan_payload, faults, forgiving=False).report
    attach = next((e.t for e in plan.events if e.kind == 'attach_payload'), None)
    if strict.shortfall is not None and strict.shortfall.t < (
            math.inf if first.t is None else first.t) and kg > 0.0 and attach is not None:
        # The world's actuators are short before the supervisor decides (they are weaker
        # than the model's): the vehicle flies at its limit from there, by a miss the
        # abandon rule may forgive, and tilts or lags. A tilt of 1 degree takes some 15 kg
        # off the capacity, so the supervisor may let go of the object there, the
        # controller abandon, or the flight go on (measured: a 297 kg world on 70-94 %
        # thrusters pitched 1.5 degrees and was released 8 s before the plan's poses say).
        from hct_rov_control.supervisor import SupervisorSettings

        response = SupervisorSettings.from_parameters(params).overload_response
        states += [_letting_go(strict.shortfall.t, attach + plan.payload_ramp, response),
                   'abandoned', _flown_through(ordered)]
    also = tuple(dict.fromkeys(s for s in states if s != first.final_state))
    return StatePrediction(first.final_state, first.reason, first.t, also)


def _first_end(model: HctRovModel, params: Mapping[str, Any], plan: Any, mode: str,
               kg: float, ordered: Sequence[Any], world: Prediction) -> StatePrediction:
    """The flight's end when the supervisor believes the object weighs `kg` [kg] in water,
    and the world's own check (`world`) says where its actuators fail."""
    from hct_rov_control.supervisor import SupervisorSettings

    attach = next((e.t for e in plan.events if e.kind == 'attach_payload'), None)
    base: tuple[str, ...] = model.cables.names if mode == 'rov' else ()
    supervision = SupervisorSettings.from_parameters(params)
    margin, response = supervision.margin, supervision.overload_response
    ends: list[tuple[float, str, str]] = []  #: (t, state, reason) of the object's end
    if attach is not None and kg > 0.0:
        grasped = attach + plan.payload_ramp
        # The actuators out from the grasp on, and their changes: (from [s], lost).
        losses = [(f.t, getattr(model, ACTUATOR_FAULTS[f.kind]).names[f.index - 1])
                  for f in ordered if f.kind in ACTUATOR_FAULTS]
        # (A loss after the plan's end is checked at its last pose, where the vehicle holds.)
        starts = sorted({attach, *(min(t, plan.duration) for t, _ in losses if t > attach)})
        for k, start in enumerate(starts):
            end = starts[k + 1] if k + 1 < len(starts) else plan.duration
            lost = tuple(dict.fromkeys(base + tuple(n for t, n in losses
                                                    if min(t, plan.duration) <= start)))
            report = check_plan(model, plan, lost, payload_kg=kg, window=(start, end),
                                margin=margin)
            if not report.feasible and report.shortfall is not None:
                t = report.shortfall.t
                ends.append((t, _letting_go(t, grasped, response), report.reason()))
                break
        drop = next((f.t for f in ordered if f.kind == 'drop' and f.t >= attach), None)
        if drop is not None:
            ends.append((drop, 'dropped', f'the object falls off at t = {drop:g} s'))
    if world.outcome == ABANDONED and world.report.shortfall is not None:
        # The world's actuators failing first (weaker than the model's) end it there.
        ends.append((world.report.shortfall.t + 1e-9, 'abandoned', world.reason))
    if ends:
        t, state, reason = min(ends)
        return StatePrediction(state, reason, t)
    return StatePrediction(_flown_through(ordered),
                           'within capacity throughout' if ordered else 'no fault')


def _letting_go(t: float, grasped: float, response: str) -> str:
    """What the supervisor does with an object beyond capacity at t [s]: refuse it before
    the grasp ends at `grasped` [s], let go of it after; `safety.overload_response` "hold"
    abandons instead."""
    return 'abandoned' if response == 'hold' else (
        'grasp_refused' if t < grasped else 'released')


def _flown_through(faults: Sequence[Any]) -> str:
    """The final state of a flight within capacity: degraded with a fault, else nominal."""
    return 'degraded' if faults else 'nominal'


def outcome_matches(predicted: str, actual: str) -> bool:
    """A flight's final state meets the predicted one: the same, or a fault predicted flown
    through ("degraded") that the suite never had to notice ("nominal": a thruster commanded
    below what its telemetry can tell from zero, say)."""
    return actual == predicted or (predicted, actual) == ('degraded', 'nominal')

"""The in-process closed loop: planner, control law, allocator and plant, without ROS.

Deterministic (seeded sensors, fixed steps) and much faster than real time. The control loop
runs at `control_rate` on the true state or on the forward-kinetostatics estimate, with
injected faults and the actuator monitor. Returns the time series of everything and the
scenario summary.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.allocation import AllocationSettings, Allocator, Mode, Status
from hct_rov_control.control import ControlLaw, Gains, TrackingError
from hct_rov_control.dynamics import Payload
from hct_rov_control.estimation import Estimator, EstimatorSettings, Measurement
from hct_rov_control.exceptions import ModelError
from hct_rov_control.health import ActuatorMonitor, HealthSettings, abandon_reason
from hct_rov_control.kinematics import pose_to_se3, se3_to_pose
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.trajectory import Limits, Plan, Setpoint, load_mission
from hct_rov_sim.actuators import MODE_SLACK, MODE_TENSION
from hct_rov_sim.faults import Fault
from hct_rov_sim.hardware import SimulatedHardware

FloatArray = np.ndarray

STATUS_CODE = {Status.OK: 0, Status.SATURATED: 1, Status.INFEASIBLE_BEST_EFFORT: 2}


@dataclass(frozen=True)
class ScenarioSettings:
    dt: float = 1e-3                  #: plant step [s]
    control_rate: float = 100.0       #: control and allocation rate [Hz]
    settle_time: float = 5.0          #: simulated time after the mission's end [s]
    tolerance: float = 0.05           #: position tolerance of success [m]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'ScenarioSettings':
        d = ScenarioSettings()
        out = {}
        for name, key in (('dt', 'sim.dt'), ('control_rate', 'sim.control_rate'),
                          ('settle_time', 'sim.settle_time'), ('tolerance', 'mission.tolerance')):
            out[name] = positive_parameter(params, key, getattr(d, name))
        return ScenarioSettings(**out)


@dataclass
class ScenarioResult:
    columns: list[str]
    rows: np.ndarray          #: (samples, columns) at the control rate
    summary: dict[str, Any]

    def column(self, name: str) -> np.ndarray:
        return self.rows[:, self.columns.index(name)]

    def write(self, out: Path) -> None:
        import json
        out.mkdir(parents=True, exist_ok=True)
        with (out / 'timeseries.csv').open('w', newline='') as f:
            writer = csv.writer(f)
            writer.writerow(self.columns)
            writer.writerows(np.round(self.rows, 9).tolist())
        (out / 'summary.json').write_text(json.dumps(self.summary, indent=2) + '\n')


def columns_of(model: HctRovModel) -> list[str]:
    """The time-series columns of a scenario, offline or through ROS (one row per control tick)."""
    axes = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
    rates = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
    cols = ['t']
    cols += [f'ref_{a}' for a in axes] + [f'true_{a}' for a in axes]
    cols += [f'ref_{a}' for a in rates] + [f'true_{a}' for a in rates]
    cols += [f'ref_a{a}' for a in ('x', 'y', 'z')] + [f'ref_alpha_{a}' for a in ('x', 'y', 'z')]
    cols += [f'wrench_{a}' for a in ('fx', 'fy', 'fz', 'mx', 'my', 'mz')]
    cols += [f'tension_cmd_{n}' for n in model.cables.names]
    cols += [f'tension_{n}' for n in model.cables.names]
    cols += [f'thrust_cmd_{n}' for n in model.thrusters.names]
    cols += [f'thrust_{n}' for n in model.thrusters.names]
    cols += ['payload_kg', 'allocation_status', 'position_error']
    return cols


def run_scenario(model: HctRovModel, params: Mapping[str, Any], mode: str, payload_kg: float,
                 mission: str | Path, estimator: str = 'ground_truth',
                 use_imu: bool = True, faults: Sequence[Fault] = ()) -> ScenarioResult:
    """Fly `mission` in `mode` ("hct" or "rov") with `payload_kg` attached at its event.

    `estimator`: "ground_truth" feeds the control law the true state; "kinetostatic" feeds it
    the forward-kinetostatics estimate from the noisy encoders, load cells (and the IMU and
    depth sensor when `use_imu`), with the twist from a filtered difference of estimates.
    `faults` are injected at their times; the actuator monitor (hct_rov_control.health)
    detects failed actuators from the load cells and the thrusters' reported force and the
    allocator leaves them out; when, degraded, the actuators stay short of the wanted wrench
    for `health.abort_time`, the loop goes to the safe hold (thrusters at 0 N, winches holding
    their length) for the rest of the run. The summary's `faults` and `response` say what
    happened and when.
    """
    if estimator not in ('ground_truth', 'kinetostatic'):
        raise ModelError('estimator', estimator, 'expected "ground_truth" or "kinetostatic"')
    if mode not in ('hct', 'rov'):
        raise ModelError('mode', mode, 'expected "hct" or "rov"')
    if not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise ModelError('payload', payload_kg, 'expected a mass in water >= 0 [kg]')
    wall0 = time.perf_counter()
    settings = ScenarioSettings.from_parameters(params)
    plan: Plan = load_mission(mission, model, Limits.from_parameters(params), payload_kg)
    allocator = Allocator(model, AllocationSettings.from_parameters(model, params), Mode(mode))
    law = ControlLaw(model, Gains.from_parameters(params))
    start = plan.sample(0.0)
    first = allocator.solve(start.pose, law.wrench(start.oMb, np.zeros(6), start.oMb,
                                                   np.zeros(6), np.zeros(6))[0])
    # Start as after homing: pre-tensioned at the first allocation (rov: slack).
    hardware = SimulatedHardware(model, params, start.pose, first.tensions)
    plant, thrusters, winches = hardware.plant, hardware.thrusters, hardware.winches
    fk = Estimator(model, EstimatorSettings.from_parameters(params), start.pose) \
        if estimator == 'kinetostatic' else None
    est_twist = np.zeros(6)
    last_oMb = start.oMb
    est_errors: list[float] = []
    alpha = 1.0 - math.exp(-2 * math.pi * 5.0 / settings.control_rate)  # 5 Hz twist filter

    monitor = ActuatorMonitor(model, HealthSettings.from_parameters(params))
    pending = sorted(faults, key=lambda f: f.t)
    fault_log: list[dict[str, Any]] = []
    response: list[dict[str, Any]] = []
    stop: Setpoint | None = None  #: the pose held once the mission is abandoned
    short_since: float | None = None
    last_cmd = (first.tensions, np.zeros(model.p))
    released = np.full(model.m, mode != 'hct')  #: cables commanded slack last step

    steps_per_tick = max(1, int(round(1.0 / (settings.control_rate * settings.dt))))
    end = plan.duration + settings.settle_time
    n_ticks = int(end * settings.control_rate) + 1
    columns = columns_of(model)
    rows = np.zeros((n_ticks, len(columns)))
    violations = 0
    worst_missing = 0.0
    first_infeasible = None
    for tick in range(n_ticks):
        t = tick * steps_per_tick * settings.dt
        mass = plan.payload_at(t)
        if mass != plant.payload.mass_in_water:
            hardware.set_payload(mass)
            law.set_payload(Payload(mass_in_water=mass))
        ref = plan.sample(t)
        while pending and pending[0].t <= t + 1e-9:
            fault = pending.pop(0)
            hardware.inject(fault)
            fault_log.append(dict(fault.describe(model), t=round(t, 6)))
        z = hardware.measure()
        for failure in monitor.update(t, last_cmd[0], z.load_cells, last_cmd[1], z.true_thrusts):
            allocator.set_disabled(monitor.failed)
            response.append({'t': round(failure.t, 6), 'action': f'{failure.name} left out of '
                             'the allocation; the rest carry on', 'reason': failure.reason})
        if stop is not None:
            ref = stop  # the mission is abandoned: hold where the abort found the vehicle
        if fk is None:
            oMb, twist = plant.oMb, plant.twist_world
        else:
            imu_ok = use_imu and bool(np.all(np.isfinite(z.imu_rotation)))
            est = fk.estimate(Measurement(
                lengths=z.encoders, tensions=z.load_cells, thrusts=last_cmd[1],
                payload_kg=plant.payload.mass_in_water,
                imu_rotation=z.imu_rotation if imu_ok else None,
                depth=z.depth if use_imu else None, released=released))
            # An unusable estimate (diverged, ill-conditioned) is not used: the previous one
            # stands in for it, as estimator_node does not publish one.
            oMb = pose_to_se3(est.pose) if est.usable else last_oMb
            dt_c = steps_per_tick * settings.dt
            raw = np.concatenate([(oMb.translation - last_oMb.translation) / dt_c,
                                  pin.log3(oMb.rotation @ last_oMb.rotation.T) / dt_c])
            est_twist = est_twist + alpha * (raw - est_twist)
            twist = est_twist
            last_oMb = oMb
            est_errors.append(float(np.linalg.norm(oMb.translation - plant.oMb.translation)))
        wrench, error = law.wrench(oMb, twist, ref.oMb, ref.twist, ref.accel)
        error = TrackingError(np.concatenate([ref.oMb.translation - plant.oMb.translation,
                                              np.zeros(3)]), np.zeros(6))  # truth, for scoring
        result = allocator.solve(se3_to_pose(oMb), wrench)
        last_cmd = (result.tensions, result.thrusts)
        short = monitor.failed and result.status is Status.INFEASIBLE_BEST_EFFORT
        short_since = (short_since if short_since is not None else t) if short else None
        if stop is None and short_since is not None and \
                t - short_since >= monitor.settings.abort_time - 1e-9:
            stop = Setpoint(t, se3_to_pose(oMb), np.zeros(6), np.zeros(6), ref.segment, 1.0, True)
            response.append({'t': round(t, 6), 'action': 'mission abandoned: hold the pose of '
                             'that instant with what is left, every actuator inside its limits',
                             'reason': abandon_reason(monitor.failed, result.wrench_error,
                                                      monitor.settings.abort_time)})
        if result.status is Status.INFEASIBLE_BEST_EFFORT:
            missing = float(np.max(np.abs(result.wrench_error)))
            worst_missing = max(worst_missing, missing)
            if first_infeasible is None:
                first_infeasible = t
        thrusters.set_command(result.thrusts)
        if mode == 'hct':
            modes = [MODE_SLACK if n in result.disabled else MODE_TENSION
                     for n in model.cables.names]
        else:
            modes = [MODE_SLACK] * model.m
        winches.set_command(modes, result.cable_lengths, result.tensions)
        released = np.asarray(modes) == MODE_SLACK
        violations += limit_violations(model, result.tensions, result.thrusts)
        rows[tick] = np.concatenate([
            (t,), ref.pose, plant.pose, ref.twist, plant.twist_world, ref.accel, wrench, result.tensions,
            winches.tension, result.thrusts, thrusters.force,
            (plant.payload.mass_in_water, STATUS_CODE[result.status], error.position_norm)])
        for _ in range(steps_per_tick):
            hardware.step(settings.dt)
        if not np.all(np.isfinite(plant.oMb.translation)):
            raise ModelError('sim.dt', settings.dt, f'the simulation diverged at t = {t:.3f} s')
    summary = summarize(model, plan, mode, payload_kg, columns, rows, settings, violations,
                       worst_missing, first_infeasible, plant.t, time.perf_counter() - wall0)
    record_faults(summary, fault_log, response, monitor.failed,
                  None if stop is None else stop.t)
    summary['estimator'] = estimator if fk is None else \
        f'kinetostatic ({"with" if use_imu else "without"} IMU and depth)'
    if est_errors:
        e = np.asarray(est_errors)
        summary['estimation_rms_position_error_m'] = float(np.sqrt(np.mean(e**2)))
        summary['estimation_max_position_error_m'] = float(np.max(e))
    return ScenarioResult(columns, rows, summary)


def record_faults(summary: dict[str, Any], faults: list[dict[str, Any]],
                  response: list[dict[str, Any]], failed: list[str],
                  abandoned_at: float | None) -> None:
    """Add `faults`, `response`, `failed_actuators` and `final_state` to a summary."""
    summary['faults'] = faults
    summary['response'] = response
    summary['failed_actuators'] = list(failed)
    summary['final_state'] = 'abandoned' if abandoned_at is not None else (
        'degraded' if failed else 'nominal')
    if abandoned_at is not None:
        summary['failure_reason'] = (f'mission abandoned at t = {abandoned_at:.2f} s; '
                                     + summary['failure_reason']).rstrip('; ')


def limit_violations(model: HctRovModel, tensions: FloatArray, thrusts: FloatArray) -> int:
    """Commanded values outside the actuators' limits, or not finite (any shape of rows)."""
    lo_f, hi_f = model.thrusters.force_min, model.thrusters.force_max
    t, f = np.asarray(tensions), np.asarray(thrusts)
    with np.errstate(invalid='ignore'):
        out = int(np.sum(f < lo_f - 1e-9) + np.sum(f > hi_f + 1e-9)
                  + np.sum(t > model.cables.tension_max + 1e-9) + np.sum(t < -1e-9))
    return out + int(np.sum(~np.isfinite(t))) + int(np.sum(~np.isfinite(f)))


def summarize(model: HctRovModel, plan: Plan, mode: str, payload_kg: float,
              columns: list[str], rows: np.ndarray, settings: ScenarioSettings, violations: int,
              worst_missing: float, first_infeasible: float | None, sim_time: float,
              wall_time: float) -> dict[str, Any]:
    """The scenario summary from its time series (`t` from the mission start, plan unshifted)."""
    c = {name: k for k, name in enumerate(columns)}
    t = rows[:, c['t']]
    true_p = rows[:, [c['true_x'], c['true_y'], c['true_z']]]
    err = rows[:, c['position_error']]
    goal = plan.segments[0].end[:3]
    home = plan.segments[-1].end[:3]
    attach_t = next((e.t for e in plan.events if e.kind == 'attach_payload'), 0.0)
    tol = settings.tolerance
    near_goal = np.flatnonzero(np.linalg.norm(true_p - goal, axis=1) <= tol)
    after = t >= attach_t
    near_home = np.flatnonzero(after & (np.linalg.norm(true_p - home, axis=1) <= tol) &
                               (t >= plan.segments[-1].t0 + 1e-9))
    goal_reached = float(t[near_goal[0]]) if near_goal.size else None
    home_reached = float(t[near_home[0]]) if near_home.size else None
    final_gap = float(np.linalg.norm(true_p[-1] - home))
    thrust_cols = [c[f'thrust_cmd_{n}'] for n in model.thrusters.names]
    tension_cols = [c[f'tension_{n}'] for n in model.cables.names]
    status = rows[:, c['allocation_status']]
    success = bool(goal_reached is not None and home_reached is not None and final_gap <= tol
                   and violations == 0 and float(np.max(err)) <= tol)
    reason = ''
    if not success:
        parts = []
        if first_infeasible is not None:
            parts.append(f'thrusters saturated, cannot lift: from t = {first_infeasible:.1f} s '
                         f'the actuators miss up to {worst_missing:.0f} N of the wanted wrench')
        if goal_reached is None:
            parts.append(f'never within {tol:g} m of the goal')
        if home_reached is None or final_gap > tol:
            parts.append(f'ends {final_gap:.3f} m from home')
        if float(np.max(err)) > tol:
            parts.append(f'tracking error up to {float(np.max(err)):.3f} m')
        if violations:
            parts.append(f'{violations} actuator limit violations')
        reason = '; '.join(parts)
    return {
        'mode': mode, 'payload_kg': payload_kg, 'success': success, 'failure_reason': reason,
        'max_abs_thrust_N': float(np.max(np.abs(rows[:, thrust_cols]))),
        # Once the object hangs (after its ramp): the load sharing the paper is about.
        'max_abs_thrust_carrying_N': float(np.max(np.abs(
            rows[t >= attach_t + plan.payload_ramp][:, thrust_cols]), initial=0.0)),
        'max_tension_N': float(np.max(rows[:, tension_cols])) if tension_cols else 0.0,
        'rms_position_error_m': float(np.sqrt(np.mean(err**2))),
        'max_position_error_m': float(np.max(err)),
        'goal_reached_s': goal_reached, 'home_reached_s': home_reached,
        'saturation_fraction': float(np.mean(status > 0)),
        'limit_violations': int(violations),
        'sim_time_s': float(sim_time), 'wall_time_s': float(wall_time),
        'estimator': 'ground_truth',
    }

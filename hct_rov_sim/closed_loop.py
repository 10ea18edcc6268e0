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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.arrays import Vector
from hct_rov_control.allocation import Allocator, Mode, Status
from hct_rov_control.control import ControlLaw
from hct_rov_control.controller import Controller, ControllerSettings, Reference
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import all_finite
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.state import StateEstimator, StateSettings, StateUpdate
from hct_rov_control.trajectory import UNKNOWN, Limits, Plan, is_unknown, load_mission
from hct_rov_sim.faults import Fault
from hct_rov_sim.hardware import Measurements, SimulatedHardware

FloatArray = np.ndarray

#: allocation_status in the time series: as AllocationResult.STATUS_* (3: the safe hold).
STATUS_CODE = {Status.OK: 0, Status.SATURATED: 1, Status.INFEASIBLE_BEST_EFFORT: 2}
STATUS_SAFE_HOLD = 3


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
    cols += ['payload_kg', 'allocation_status', 'position_error', 'payload_estimate_kg']
    return cols


def run_scenario(model: HctRovModel, params: Mapping[str, Any], mode: str,
                 payload_kg: float | str, mission: str | Path, estimator: str = 'ground_truth',
                 use_imu: bool = True, faults: Sequence[Fault] = (),
                 node_params: Mapping[str, Mapping[str, Any]] | None = None,
                 compiled_sim: bool = True) -> ScenarioResult:
    """Fly `mission` in `mode` ("hct" or "rov") with `payload_kg` attached at its event.

    `payload_kg` is what the plan believes ("unknown": nothing). The world's payload is
    `sim.truth.payload_kg` when set, else the plan's (for "unknown", the mission file's), and
    `sim.truth.*` may change the rest of the world too (hct_rov_sim.truth); the controller
    never sees it.

    The loop steps `SimulatedHardware` and calls the pipeline's core objects, the same ones
    estimator_node and allocator_node call (`hct_rov_control.state.StateEstimator`,
    `hct_rov_control.controller.Controller`), with the same inputs: sensors, reference,
    payload. `estimator`: "ground_truth" feeds the controller the true state; "kinetostatic"
    the forward-kinetostatics estimate from the noisy encoders, load cells (and the IMU and
    depth sensor when `use_imu`). `faults` are injected at their times; the summary's `faults`
    and `response` say what the controller did about them, and when.

    `node_params`: per-node parameters ({"estimator_node": {...}, "allocator_node": {...}},
    as a parameters file's node blocks give them) on top of `params`. `compiled_sim`: False
    steps the simulator's Python specification (the benchmark's baseline), not its compiled
    step.
    """
    if estimator not in ('ground_truth', 'kinetostatic'):
        raise ModelError('estimator', estimator, 'expected "ground_truth" or "kinetostatic"')
    if mode not in ('hct', 'rov'):
        raise ModelError('mode', mode, 'expected "hct" or "rov"')
    wall0 = time.perf_counter()
    node_params = node_params or {}
    settings = ScenarioSettings.from_parameters(params)
    plan: Plan = load_mission(mission, model, Limits.from_parameters(params),
                              checked_payload(payload_kg))
    controller = Controller(model, ControllerSettings.from_parameters(
        model, {**params, **node_params.get('allocator_node', {}), 'mode': mode}))
    start = plan.sample(0.0)
    # Start as after homing: pre-tensioned at the first allocation (rov: slack).
    first = Allocator(model, controller.allocator.settings, Mode(mode)).solve(
        start.pose, ControlLaw(model).wrench(start.oMb, np.zeros(6), start.oMb, np.zeros(6),
                                             np.zeros(6))[0])
    hardware = SimulatedHardware(model, params, start.pose, first.tensions, native=compiled_sim)
    world_kg = world_payload(plan, mission, model, params, hardware.truth.payload_kg)
    plant = hardware.plant
    state = StateEstimator(model, StateSettings.from_parameters(
        {**params, **node_params.get('estimator_node', {})}), start.pose) \
        if estimator == 'kinetostatic' else None
    est_errors: list[float] = []
    pending = sorted(faults, key=lambda f: f.t)
    fault_log: list[dict[str, Any]] = []
    response: list[dict[str, Any]] = []
    abandoned_at: float | None = None

    steps_per_tick = max(1, int(round(1.0 / (settings.control_rate * settings.dt))))
    end = plan.duration + settings.settle_time
    n_ticks = int(end * settings.control_rate) + 1
    columns = columns_of(model)
    records: list[tuple] = []  #: a row's parts per tick, stacked into rows after the loop
    payload_known = plan.payload_known
    worst_missing = 0.0
    first_infeasible = None
    modes = released = None  #: the commands' winch modes, and the cables they release
    weighs: list[tuple[bool, float]] = []  #: (weighing, mass in water [kg]) each tick
    for tick in range(n_ticks):
        t = tick * steps_per_tick * settings.dt
        mass = plan.payload_at(t)  # what the plan believes
        fraction = plan.payload_fraction_at(t)
        hardware.set_payload(fraction * world_kg)  # the world's object, on the plan's schedule
        ref = plan.sample(t)
        while pending and pending[0].t <= t + 1e-9:
            fault = pending.pop(0)
            hardware.inject(fault)
            fault_log.append(dict(fault.describe(model), t=round(t, 6)))
        z = hardware.measure()  # the plant as it stands until hardware.step below
        controller.receive_load_cells(z.load_cells, t)
        controller.receive_esc(z.true_thrusts, t)  # the ESC telemetry of the mock
        controller.receive_encoders(z.encoders, t)
        if state is None:
            controller.receive_state(plant.oMb, z.true_twist, t)
        else:
            update = feed_sensors(state, z, t, use_imu)
            response += [response_entry(f'sensor_{e.kind}', e.t, e.reason, e.channel)
                         for e in update.events]
            if update.events:
                controller.receive_sensors_out(tuple(state.watch.out))
            if update.usable:
                controller.receive_state(update.oMb, update.twist, t)
            if update.oMb is not None:
                d = update.oMb.translation - plant.oMb.translation
                est_errors.append(math.sqrt(d.dot(d)))  # np.linalg.norm's bits, at a third
        controller.receive_reference(Reference(ref.oMb, ref.twist, ref.accel,
                                               mass if payload_known else None,
                                               fraction if plan.events else -1.0), t)
        out = controller.step(t)
        if out.payload is not None:
            weighs.append((out.payload.weighing, out.payload.mass_in_water))
        for event in out.events:
            if event.kind != 'safe_hold':
                response.append(response_entry(event.kind, event.t, event.reason, event.name))
            if event.kind == 'abandon':
                abandoned_at = t
        if out.release:
            hardware.release()  # the gripper opens in the tick the controller says so
        cmd = out.commands
        hardware.command_thrusters(cmd.thrusts)
        hardware.command_winches(cmd.modes, cmd.lengths, cmd.tensions)
        if state is not None:  # what acts on the vehicle until the next sample
            state.receive('thrusts', cmd.thrusts, t)
            if cmd.modes is not modes or modes.flags.writeable:
                # The controller shares one read-only modes array per case: its released
                # cables are those of the last tick until the case changes.
                modes, released = cmd.modes, cmd.released
            state.receive('released', released, t)
            # The plan's payload, and the one the controller found (the plan's is only its
            # prior), as estimator_node gets them from `reference` and `payload_estimate`.
            state.receive('payload', mass, t)
            if out.payload is not None:
                state.receive('weighed_payload', out.payload.mass_in_water, t)
        result = out.allocation
        if result is not None and result.status is Status.INFEASIBLE_BEST_EFFORT:
            worst_missing = max(worst_missing, float(np.max(np.abs(result.wrench_error))))
            if first_infeasible is None:
                first_infeasible = t
        wrench = np.zeros(6) if out.wrench is None else out.wrench
        records.append((
            t, ref.pose, plant.pose, ref.twist, z.true_twist, ref.accel, wrench,
            cmd.tensions, hardware.winches.tension.copy(), cmd.thrusts,
            hardware.thrusters.force.copy(),  # (the simulator steps these two in place)
            plant.payload.mass_in_water, STATUS_SAFE_HOLD if result is None else
            STATUS_CODE[result.status], 0.0,  # position_error: after the loop
            np.nan if out.payload is None else out.payload.mass_in_water))
        hardware.step(settings.dt, steps_per_tick)
        if not all_finite(plant.oMb.translation):
            raise ModelError('sim.dt', settings.dt, f'the simulation diverged at t = {t:.3f} s')
    # Stacked part by part once, not row by row: a concatenation in every tick cost about
    # 10 us of the tick's 320.
    rows = np.hstack([np.array(part, dtype=float).reshape(n_ticks, -1)
                      for part in zip(*records)])
    # Judged on the recorded rows at once rather than tick by tick (the same numbers).
    c = {name: k for k, name in enumerate(columns)}
    rows[:, c['position_error']] = np.linalg.norm(
        rows[:, [c['ref_x'], c['ref_y'], c['ref_z']]] -
        rows[:, [c['true_x'], c['true_y'], c['true_z']]], axis=1)
    violations = limit_violations(
        model, rows[:, [c[f'tension_cmd_{n}'] for n in model.cables.names]],
        rows[:, [c[f'thrust_cmd_{n}'] for n in model.thrusters.names]])
    injected = [(f.kind, f.t) for f in faults]
    summary = summarize(model, plan, mode, payload_kg, columns, rows, settings, violations,
                        worst_missing, first_infeasible, plant.t, time.perf_counter() - wall0,
                        injected)
    record_faults(summary, fault_log, response, controller.monitor.failed, abandoned_at)
    env = plant.env
    summary.update(speed_summary(columns, rows, injected, env.floor_z, env.walls))
    summary.update(world_summary(hardware.truth.describe(), plan, world_kg, columns, rows))
    summary['weighed_object_kg'] = first_weigh(weighs)
    summary['estimator'] = estimator if state is None else \
        f'kinetostatic ({"with" if use_imu else "without"} IMU and depth)'
    if est_errors:
        e = np.asarray(est_errors)
        summary['estimation_rms_position_error_m'] = float(np.sqrt(np.mean(e**2)))
        summary['estimation_max_position_error_m'] = float(np.max(e))
    return ScenarioResult(columns, rows, summary)


def node_parameters(config: str | Path) -> dict[str, dict[str, Any]]:
    """The node blocks of a parameters file that `run_scenario` takes as `node_params`
    (estimator_node's and allocator_node's), as the graph's nodes read them: a parameter
    means one thing offline and through ROS."""
    from hct_rov_control.model import read_parameters_file

    return {node: read_parameters_file(config, node)
            for node in ('estimator_node', 'allocator_node')}


def checked_payload(payload_kg: float | str) -> float | str:
    """A plan's payload: a mass in water >= 0 [kg] or "unknown".

    Raises:
        ModelError: anything else (named "payload").
    """
    if is_unknown(payload_kg):
        return UNKNOWN
    if isinstance(payload_kg, bool) or not isinstance(payload_kg, (int, float)) or \
            not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise ModelError('payload', payload_kg, 'expected a mass in water >= 0 [kg] or "unknown"')
    return float(payload_kg)


def world_payload(plan: Plan, mission: str | Path, model: HctRovModel,
                  params: Mapping[str, Any], truth_kg: float | None) -> float:
    """The mass in water of the world's object [kg]: the truth's, else the plan's, else (an
    unknown plan) the mission file's.

    Raises:
        ModelError: the plan and the mission file both say unknown and the truth is silent.
    """
    if truth_kg is not None:
        return truth_kg
    attached = [e.mass_in_water or 0.0 for e in plan.events if e.kind == 'attach_payload']
    if plan.payload_known:
        return attached[0] if attached else 0.0
    file_plan = load_mission(mission, model, Limits.from_parameters(params))
    if not file_plan.payload_known:
        raise ModelError('sim.truth.payload_kg', None, 'the payload is unknown to the plan and '
                         'to the mission file: say the world\'s with --truth payload_kg=KG')
    return next((e.mass_in_water or 0.0 for e in file_plan.events
                 if e.kind == 'attach_payload'), 0.0)


def feed_sensors(state: StateEstimator, z: Measurements, t: float, use_imu: bool = True
                 ) -> StateUpdate:
    """One sensor sample at t [s] into the estimator, as estimator_node passes its topics,
    and the estimate of that instant."""
    state.receive('encoders', z.encoders, t)
    state.receive('load_cells', z.load_cells, t)
    if use_imu:
        R = z.imu_rotation
        state.receive('imu', (R, z.imu_rate) if all_finite(R.reshape(-1)) else None, t)
        state.receive('depth', z.depth, t)
    return state.step(t)


def response_entry(kind: str, t: float, reason: str, name: str = '') -> dict[str, Any]:
    """One line of a summary's `response`: what the suite did at t [s], and why (offline from
    the controller's and the estimator's events, through ROS from allocator_node's and
    estimator_node's /diagnostics)."""
    if kind == 'failure':
        action = f'{name} left out of the allocation; the rest carry on'
    elif kind == 'probe':
        action = f'{name} back in the allocation on trial, near its probe force'
    elif kind == 'recovered':
        action = f'{name} back in the allocation'
    elif kind == 'load_lost':
        action = ('any payload held taken as gone; the cables taken up, none declared '
                  'broken')
    elif kind == 'sensor_excluded':
        action = f'sensor {name} left out of the estimate; the others carry on'
    elif kind == 'sensor_restored':
        action = f'sensor {name} back in the estimate'
    elif kind == 'input_lost':
        action = f'{name} lost to the actuator monitor: its cable is no longer judged'
    elif kind == 'input_restored':
        action = f'{name} back to the actuator monitor'
    elif kind == 'grasp_refused':
        action = ('grasp refused: the gripper opens before the weight comes on; the mission '
                  'flies on empty')
    elif kind == 'release':
        action = ('payload released: its weight leaves the feedforward at the same instant; '
                  'the mission flies on empty')
    elif kind == 'dropped':
        action = ('the object taken as fallen off: its weight leaves the feedforward; the '
                  'mission flies on empty')
    else:
        action = ('mission abandoned: hold the pose of that instant with what is left, every '
                  'actuator inside its limits')
    entry = {'t': round(float(t), 6), 'kind': kind, 'action': action, 'reason': reason}
    if not name:
        return entry
    if kind in _GRIPPER_ENDS:
        return entry  # (the gripper's)
    return {**entry, 'channel' if kind.startswith(('sensor_', 'input_')) else 'actuator': name}


#: A summary's `final_state`, and what each means (docs/faults.md).
FINAL_STATES = {
    'nominal': 'flown to its end within tolerance; nothing went wrong',
    'degraded': 'flown to its end within tolerance with an actuator or a sensor out',
    'grasp_refused': 'the object was beyond capacity at the grasp: not taken; flown home empty',
    'released': 'a fault left the object beyond capacity while carrying: let go of; flown '
                'home empty',
    'dropped': 'the object fell off on its own; flown home empty',
    'abandoned': 'short of the wrench: the pose of that instant held, the mission not flown on',
    'failed': 'not flown to its end, and the suite did not say why: a failure of the suite',
}

#: The response kinds that end the object's part of a mission, and the final state of each.
_GRIPPER_ENDS = {'grasp_refused': 'grasp_refused', 'release': 'released',
                 'dropped': 'dropped'}


def record_faults(summary: dict[str, Any], faults: list[dict[str, Any]],
                  response: list[dict[str, Any]], failed: list[str],
                  abandoned_at: float | None) -> None:
    """Add `faults`, `response`, `failed_actuators` and `final_state` (one of FINAL_STATES) to
    a summary. A mission whose object was refused, released or dropped is not a success,
    however well the vehicle flew home."""
    summary['faults'] = faults
    summary['response'] = response
    summary['failed_actuators'] = list(failed)
    ends = [r for r in response if r['kind'] in _GRIPPER_ENDS]
    if abandoned_at is not None:
        state = 'abandoned'
    elif ends:  # the first: a release that frees the cables looks like a drop after it
        state = _GRIPPER_ENDS[ends[0]['kind']]
    elif not summary['success']:
        state = 'failed'
    elif failed or any(r['kind'] not in ('recovered', 'sensor_restored', 'input_restored')
                       for r in response):
        state = 'degraded'
    else:
        state = 'nominal'
    summary['final_state'] = state
    if abandoned_at is not None:
        summary['success'] = False  # the mission was not flown to its end
        why = next((r['reason'] for r in response if r['action'].startswith('mission abandoned')),
                   '')
        summary['failure_reason'] = (f'mission abandoned at t = {abandoned_at:.2f} s'
                                     + (f' ({why})' if why else '') + '; '
                                     + summary['failure_reason']).rstrip('; ')
    elif ends:
        end = ends[0]
        summary['success'] = False  # the object was not brought home
        summary['failure_reason'] = (f'{state.replace("_", " ")} at t = {end["t"]:.2f} s '
                                     f'({end["reason"]}); ' +
                                     summary['failure_reason']).rstrip('; ')


#: Faults that move a load off the vehicle or onto the others faster than any command can
#: answer (an object falling off, a cable snapping or slipping under load): for the 0.5 s
#: after one, physics decides the speed, not the suite; for the TRANSFER_RECOVERY after it
#: the vehicle settles, and the tracking tolerance is not judged.
UNCOMMANDED_TRANSFERS = ('drop', 'cable', 'slack')
TRANSFER_RECOVERY = 2.0  #: [s]


def outside_transfers(t: np.ndarray, faults: Sequence[tuple[str, float]],
                      window: float) -> np.ndarray:
    """Which samples at times `t` [s] lie outside the `window` [s] after each uncommanded
    load transfer among `faults` ((kind, time [s]) each)."""
    judged = np.ones(len(t), dtype=bool)
    for kind, at in faults:
        if kind in UNCOMMANDED_TRANSFERS:
            judged &= ~((t >= at) & (t < at + window))
    return judged


def speed_summary(columns: list[str], rows: np.ndarray, faults: Sequence[tuple[str, float]],
                  floor_z: float, walls: Vector, contact: float = 0.01,
                  after_drop: float = 0.5) -> dict[str, float]:
    """The vehicle's true peak speed [m/s], the same outside the `after_drop` [s] that follow
    an uncommanded load transfer (UNCOMMANDED_TRANSFERS), and its speed where its origin is within
    `contact` [m] of the floor or a wall (0 when it never is)."""
    c = {name: k for k, name in enumerate(columns)}
    t = rows[:, c['t']]
    speed = np.linalg.norm(rows[:, [c['true_vx'], c['true_vy'], c['true_vz']]], axis=1)
    judged = outside_transfers(t, faults, after_drop)
    p = rows[:, [c['true_x'], c['true_y'], c['true_z']]]
    near = (p[:, 2] <= floor_z + contact) | (p[:, 0] <= walls[0] + contact) | \
        (p[:, 0] >= walls[1] - contact) | (p[:, 1] <= walls[2] + contact) | \
        (p[:, 1] >= walls[3] - contact)
    return {'peak_speed_m_s': float(np.max(speed)),
            'peak_speed_judged_m_s': float(np.max(speed[judged], initial=0.0)),
            'contact_speed_m_s': float(np.max(speed[near], initial=0.0))}


def first_weigh(estimates: Iterable[tuple[bool, float]]) -> float | None:
    """The mass in water [kg] the first weigh hold found: its last estimate, of (weighing,
    mass in water [kg]) pairs in time order (None without a weigh). The hold lasts past the
    plan's ramp, so that is the whole object the supervisor decides on."""
    found = None
    for weighing, mass in estimates:
        if weighing:
            found = mass
        elif found is not None:
            break
    return None if found is None else float(found)


def world_summary(truth: Mapping[str, Any], plan: Plan, world_kg: float,
                  columns: list[str], rows: np.ndarray) -> dict[str, Any]:
    """What the world was (`truth`, `world_payload_kg`) and how well the controller found its
    payload: the last estimate and its error [kg], and `payload_identified_s`, how long after
    the lift-off (the attach event) the estimate came within 2 % of the truth for good."""
    c = {name: k for k, name in enumerate(columns)}
    t, est = rows[:, c['t']], rows[:, c['payload_estimate_kg']]
    held = rows[:, c['payload_kg']]
    out: dict[str, Any] = {'truth': dict(truth), 'world_payload_kg': world_kg,
                           'payload_estimate_kg': None, 'payload_estimate_error_kg': None,
                           'payload_identified_s': None}
    finite = np.isfinite(est)
    if finite.any():
        last = int(np.flatnonzero(finite)[-1])
        out['payload_estimate_kg'] = float(est[last])
        out['payload_estimate_error_kg'] = float(est[last] - held[last])
    attach = next((e.t for e in plan.events if e.kind == 'attach_payload'), None)
    detach = next((e.t for e in plan.events if e.kind == 'detach_payload'), math.inf)
    if attach is not None and world_kg > 0 and finite.any():
        window = (t >= attach) & (t < detach) & finite
        good = np.abs(est - world_kg) <= 0.02 * world_kg
        bad_after = np.flatnonzero(window & ~good)
        last_bad = float(t[bad_after[-1]]) if bad_after.size else attach
        out['payload_identified_s'] = None if bad_after.size and bad_after[-1] == \
            np.flatnonzero(window)[-1] else round(last_bad - attach + 0.01, 3)
    return out


def thrust_step_rms(model: HctRovModel, columns: list[str], rows: np.ndarray,
                    before: float) -> float:
    """RMS of the thrust commands' step-to-step change before t = `before` [s] [N]: how much of
    the command is noise (a T200 fed a noisy command hums and heats)."""
    c = {name: k for k, name in enumerate(columns)}
    keep = rows[:, c['t']] < before
    f = rows[keep][:, [c[f'thrust_cmd_{n}'] for n in model.thrusters.names]]
    return float(np.sqrt(np.mean(np.diff(f, axis=0) ** 2))) if len(f) > 1 else 0.0


def limit_violations(model: HctRovModel, tensions: FloatArray, thrusts: FloatArray) -> int:
    """Commanded values outside the actuators' limits, or not finite (any shape of rows)."""
    lo_f, hi_f = model.thrusters.force_min, model.thrusters.force_max
    t, f = np.asarray(tensions), np.asarray(thrusts)
    # A NaN fails both comparisons, so it counts once, as any value out of its band.
    inside_f = (f >= lo_f - 1e-9) & (f <= hi_f + 1e-9)
    inside_t = (t >= -1e-9) & (t <= model.cables.tension_max + 1e-9)
    return int(inside_f.size - np.count_nonzero(inside_f)) + \
        int(inside_t.size - np.count_nonzero(inside_t))


def tension_over_rating(model: HctRovModel, commanded: FloatArray, true: FloatArray,
                        measured: FloatArray | None = None) -> dict[str, Any]:
    """How many cable samples [rows x cables] were above the cable's `tension_max`: commanded,
    true (the simulated cable's), and measured (the load cells', when given), and by how much
    at most [N]. The commands are bounded by the QP; the true tension is what a winch that
    pays out too slowly, or a drum locked under a moving vehicle, does to the cable."""
    rating = np.asarray(model.cables.tension_max, dtype=float)
    out: dict[str, Any] = {'rating_N': rating.tolist()}
    for name, values in (('commanded', commanded), ('true', true), ('measured', measured)):
        if values is None:
            continue
        over = np.asarray(values, dtype=float) - rating
        out[name] = int(np.count_nonzero(over > 1e-9))
        out[f'{name}_max_over_N'] = float(np.max(over, initial=0.0))
    return out


def summarize(model: HctRovModel, plan: Plan, mode: str, payload_kg: float | str,
              columns: list[str], rows: np.ndarray, settings: ScenarioSettings, violations: int,
              worst_missing: float, first_infeasible: float | None, sim_time: float,
              wall_time: float, faults: Sequence[tuple[str, float]] = ()) -> dict[str, Any]:
    """The scenario summary from its time series (`t` from the mission start, plan unshifted).

    `faults`: (kind, time [s]) of each fault injected. The tracking tolerance of success is
    judged outside the `TRANSFER_RECOVERY` that follows an uncommanded load transfer (the
    others' cables take a lost cable's load at once, and the vehicle settles from that);
    `max_position_error_m` is the whole flight's."""
    c = {name: k for k, name in enumerate(columns)}
    t = rows[:, c['t']]
    true_p = rows[:, [c['true_x'], c['true_y'], c['true_z']]]
    err = rows[:, c['position_error']]
    judged_err = float(np.max(err[outside_transfers(t, faults, TRANSFER_RECOVERY)],
                              initial=0.0))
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
                   and violations == 0 and judged_err <= tol)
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
        if judged_err > tol:
            parts.append(f'tracking error up to {judged_err:.3f} m')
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
        'thrust_step_rms_N': thrust_step_rms(model, columns, rows, attach_t if plan.events
                                             else math.inf),
        'rms_position_error_m': float(np.sqrt(np.mean(err**2))),
        'max_position_error_m': float(np.max(err)),
        'max_position_error_judged_m': judged_err,
        'goal_reached_s': goal_reached, 'home_reached_s': home_reached,
        'saturation_fraction': float(np.mean(status > 0)),
        'limit_violations': int(violations),
        'tension_over_rating': tension_over_rating(
            model, rows[:, [c[f'tension_cmd_{n}'] for n in model.cables.names]],
            rows[:, tension_cols]),
        'sim_time_s': float(sim_time), 'wall_time_s': float(wall_time),
        'estimator': 'ground_truth',
    }

"""A scenario's time series and summary from the rosbag2 a ROS-graph run recorded (no rclpy).

The rows are those of the in-process loop (`closed_loop.columns_of`), one per `allocation`
message, with every other topic held at its latest sample at or before that message's stamp
(header stamps: simulated time). `t` counts from the mission's start, which the reference
stream carries (`TrajectorySetpoint.time_from_start`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.arrays import Vector
from hct_rov_control.health import event_in_message
from hct_rov_control.sensor_watch import sensor_event_in_message
from hct_rov_control.kinematics import se3_to_pose
from hct_rov_control.model import HctRovModel
from hct_rov_control.recording import Stream, read_streams
from hct_rov_control.trajectory import Plan
from hct_rov_sim.closed_loop import (ScenarioResult, ScenarioSettings, columns_of,
                                     first_weigh, limit_violations, record_faults,
                                     response_entry, speed_summary, summarize,
                                     tension_over_rating, world_summary)

FloatArray = np.ndarray

#: AllocationResult.STATUS_INFEASIBLE_BEST_EFFORT and STATUS_SAFE_HOLD.
_INFEASIBLE, _SAFE_HOLD = 2, 3


class BagError(ValueError):
    """The bag lacks what a scenario summary needs (names the topic)."""


def _pose(p) -> FloatArray:
    q = p.orientation
    quat = pin.Quaternion(q.w, q.x, q.y, q.z)
    quat.normalize()
    return se3_to_pose(pin.SE3(quat.matrix(), np.array([p.position.x, p.position.y,
                                                        p.position.z])))


def _vec(v) -> list[float]:
    return [v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z]


def _wrench(w) -> list[float]:
    return [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]


def _ordered(names, values, wanted) -> list[float]:
    names = list(names)
    return [float(values[names.index(n)]) for n in wanted]


def _monitor_events(diagnostics: Stream) -> list[tuple[float, str, str, str]]:
    """(stamp [s], kind, actuator or channel, reason) of each monitor event and abandon
    allocator_node said on /diagnostics, and each sensor channel estimator_node left out or
    took back, in order: the same events the in-process loop gives."""
    events = []
    for t, array in zip(diagnostics.t, diagnostics.msgs):
        for status in array.status:
            found = None
            if status.name.endswith('allocator_node'):
                found = event_in_message(status.message)
            elif status.name.endswith('estimator_node'):
                sensor = sensor_event_in_message(status.message)
                found = sensor and (f'sensor_{sensor[0]}', *sensor[1:])
            if found:
                events.append((float(t), *found))
    return events


REQUIRED = ('allocation', 'reference', 'ground_truth', 'ground_truth/actuators',
            'wrench_command')


def scenario_from_bag(bag: Path, model: HctRovModel, plan: Plan, mode: str,
                      payload_kg: float | str, settings: ScenarioSettings,
                      namespace: str = '/hct_rov', wall_time: float = 0.0,
                      faults: list[dict[str, Any]] | None = None,
                      truth: dict[str, Any] | None = None,
                      world_kg: float | None = None,
                      contacts: tuple[float, Vector] = (-0.5, (-math.inf, math.inf,
                                                                      -math.inf, math.inf))
                      ) -> ScenarioResult:
    """Rebuild the scenario's time series and summary from what the nodes published.

    `plan` is the mission as loaded (starting at 0); `truth` and `world_kg` what the mock's
    world was (default: the model's, the plan's payload). Raises BagError when a needed topic
    is missing or the mission never started.
    """
    streams = read_streams(bag, namespace, [*REQUIRED, 'payload', 'odom',
                                            '/diagnostics', 'payload_estimate',
                                            'thrusters/command', 'winches/load_cells'])
    said = _monitor_events(streams['/diagnostics'])
    for topic in REQUIRED:
        if not streams[topic].msgs:
            raise BagError(f'{namespace}/{topic}: no messages in {bag}')
    ref = streams['reference']
    started = [k for k, m in enumerate(ref.msgs) if m.time_from_start >= 0.0]
    if not started:
        raise BagError(f'{namespace}/reference: the mission never started')
    t0 = ref.t[started[-1]] - ref.msgs[started[-1]].time_from_start
    alloc = streams['allocation']
    end = plan.duration + settings.settle_time
    keep = [k for k, t in enumerate(alloc.t) if 0.0 <= t - t0 <= end + 1e-6]
    if not keep:
        raise BagError(f'{namespace}/allocation: nothing between the mission start and its end')
    times = alloc.t[keep]
    cables, thrusters = list(model.cables.names), list(model.thrusters.names)
    actuator_names = cables + thrusters
    index = {name: streams[name].at(times) for name in
             ('reference', 'ground_truth', 'ground_truth/actuators', 'wrench_command',
              'payload', 'payload_estimate')}
    columns = columns_of(model)
    rows = np.zeros((len(keep), len(columns)))
    worst_missing, first_infeasible = 0.0, None
    # What the allocator's monitor did, when, and why, from its /diagnostics.
    inside = [e for e in said if e[1] != 'abandon' and 0.0 <= e[0] - t0 <= end + 1e-6]
    response = [response_entry(kind, t - t0, reason, name) for t, kind, name, reason in inside]
    failed: list[str] = []  # declared and not recovered, as the loop's monitor.failed
    for _, kind, name, _ in inside:
        if kind == 'failure' and name not in failed:
            failed.append(name)
        elif kind == 'recovered' and name in failed:
            failed.remove(name)
    abandon_reasons = [reason for _, kind, _, reason in said if kind == 'abandon']
    abandoned_at = None
    for row, (k, t) in enumerate(zip(keep, times)):
        a = alloc.msgs[k]
        if abandoned_at is None and a.status_text.startswith('abandoned'):
            abandoned_at = float(t - t0)
            response.append(response_entry('abandon', abandoned_at, abandon_reasons[0]
                                           if abandon_reasons else a.status_text))
        r = ref.msgs[max(index['reference'][row], 0)]
        g = streams['ground_truth'].msgs[max(index['ground_truth'][row], 0)]
        act = streams['ground_truth/actuators'].msgs[max(index['ground_truth/actuators'][row], 0)]
        w = streams['wrench_command'].msgs[max(index['wrench_command'][row], 0)]
        kp = index['payload'][row]
        payload = float(streams['payload'].msgs[kp].data) if kp >= 0 else 0.0
        ke = index['payload_estimate'][row]
        estimate = float(streams['payload_estimate'].msgs[ke].mass_in_water) if ke >= 0 \
            else np.nan
        true_actuators = _ordered(act.name, act.effort, actuator_names)
        ref_pose, true_pose = _pose(r.pose), _pose(g.pose.pose)
        wanted, achieved = np.array(_wrench(a.wrench_wanted)), np.array(_wrench(a.wrench_achieved))
        if a.status == _INFEASIBLE:
            worst_missing = max(worst_missing, float(np.max(np.abs(wanted - achieved))))
            if first_infeasible is None:
                first_infeasible = float(t - t0)
        rows[row] = np.concatenate([
            (t - t0,), ref_pose, true_pose, _vec(r.twist), _vec(g.twist.twist), _vec(r.accel),
            _wrench(w.wrench), _ordered(a.cable_names, a.tensions, cables),
            true_actuators[:len(cables)], _ordered(a.thruster_names, a.thrusts, thrusters),
            true_actuators[len(cables):],
            (payload, min(int(a.status), 3), np.linalg.norm(ref_pose[:3] - true_pose[:3]),
             estimate)])
    c = {name: i for i, name in enumerate(columns)}
    violations = limit_violations(model, rows[:, [c[f'tension_cmd_{n}'] for n in cables]],
                                  rows[:, [c[f'thrust_cmd_{n}'] for n in thrusters]])
    injected = [(f['kind'], f['t']) for f in faults or []]
    summary = summarize(model, plan, mode, payload_kg, columns, rows, settings, violations,
                        worst_missing, first_infeasible, float(times[-1] - t0), wall_time,
                        injected)
    if truth and truth.get('payload_kg') is not None:
        # What the mock's world held: its object on the plan's schedule (the payload topic
        # carries the plan's belief).
        rows[:, c['payload_kg']] = [plan.payload_fraction_at(t) * truth['payload_kg']
                                    for t in rows[:, c['t']]]
    if world_kg is None:  # the mock flew the plan's object
        attached = [e.mass_in_water for e in plan.events if e.kind == 'attach_payload']
        world_kg = (attached[0] or 0.0) if attached else 0.0
    summary.update(world_summary(truth or {}, plan, world_kg, columns, rows))
    estimates = streams['payload_estimate']
    summary['weighed_object_kg'] = first_weigh(
        (m.weighing, m.mass_in_water) for t, m in zip(estimates.t, estimates.msgs)
        if 0.0 <= t - t0 <= end + 1e-6)
    status = rows[:, c['allocation_status']]
    summary['safe_hold_s'] = float(np.sum(status == _SAFE_HOLD) / max(len(times), 1)
                                   * (times[-1] - times[0]))
    summary['control_rate_hz'] = float((len(times) - 1) / max(times[-1] - times[0], 1e-9))
    summary['command_age_ms'] = _command_ages(streams['thrusters/command'], t0, end)
    cells = streams['winches/load_cells']
    cell_msgs = [m for t, m in zip(cells.t, cells.msgs) if 0.0 <= t - t0 <= end + 1e-6]
    if cell_msgs:
        measured = np.array([_ordered(m.name, m.effort, cables) for m in cell_msgs])
        summary['tension_over_rating'] = tension_over_rating(
            model, rows[:, [c[f'tension_cmd_{n}'] for n in cables]],
            rows[:, [c[f'tension_{n}'] for n in cables]], measured)
    summary.update(_estimation_errors(streams, t0, end))
    response.sort(key=lambda entry: entry['t'])
    record_faults(summary, faults or [], response, failed, abandoned_at)
    summary.update(speed_summary(columns, rows, injected, *contacts))
    return ScenarioResult(columns, rows, summary)


def _command_ages(commands: Stream, t0: float, end: float) -> dict[str, float]:
    """The age of the sample each command answered when it went out (its stamp minus its
    `sample_stamp`; holds answer none) [ms]: p50, p99, max and count."""
    ages = [1e3 * t - 1e-6 * (m.sample_stamp.sec * 1_000_000_000 + m.sample_stamp.nanosec)
            for t, m in zip(commands.t, commands.msgs)
            if 0.0 <= t - t0 <= end + 1e-6 and (m.sample_stamp.sec or m.sample_stamp.nanosec)]
    if not ages:
        return {'p50': math.nan, 'p99': math.nan, 'max': math.nan, 'count': 0}
    a = np.asarray(ages)
    return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max()), 'count': int(a.size)}


def _estimation_errors(streams: dict[str, Stream], t0: float, end: float) -> dict[str, float]:
    """RMS and max distance between the estimate (odom: every one) and the ground truth of
    the same stamp."""
    est, truth = streams['odom'], streams['ground_truth']
    inside = [k for k, t in enumerate(est.t) if 0.0 <= t - t0 <= end]
    if not inside:
        return {}
    at = truth.at(est.t[inside])
    errors = []
    for k, j in zip(inside, at):
        if j < 0:
            continue
        p, q = est.msgs[k].pose.pose.position, truth.msgs[j].pose.pose.position
        errors.append(np.linalg.norm([p.x - q.x, p.y - q.y, p.z - q.z]))
    e = np.asarray(errors)
    return {'estimation_rms_position_error_m': float(np.sqrt(np.mean(e**2))),
            'estimation_max_position_error_m': float(np.max(e))}

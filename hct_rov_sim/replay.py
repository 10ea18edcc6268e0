"""`hct-rov replay`: a recorded bag's inputs fed through the control core again (no rclpy).

The sensors, the reference, the payload and the parameter changes a bag recorded go, stamp by
stamp, into the same `StateEstimator` and `Controller` that estimator_node and allocator_node
run, through the same message conversions; the commands they give are compared with the
recorded ones. With the recorded configuration a lockstep bag replays to its own commands;
with other settings (`--set control.kp=4.0`) it shows what they would have done on the same
sensor data.

Order. Within one stamp the lockstep graph is causal: the sensors of S, then the estimate of S,
then the reference of S, then the allocator's step at S, then the commands stamped S (which the
estimator uses from S + dt on). The replay walks the bag in that order. What it cannot know
from a bag is when each node received each message: in a wall-clock run a command may have
answered an older sample than the replay pairs it with; the comparison shows where.

The estimator replays from the first estimate the bag holds (before it, estimator_node was not
running or had nothing usable, and its state was the initial one); the controller steps at the
stamp of each recorded `allocation`. The monitor judges the evidence against the recorded
commands, which the recorded sensors answer. What the replay reads from each message is what
the nodes read (`hct_rov_control.messages`, `kinematics.se3_from_pose_message`, ...).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from hct_rov_control.controller import Commands, Controller, ControllerSettings, Reference
from hct_rov_control import yaml_numbers
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.kinematics import se3_from_pose_message, se3_to_pose
from hct_rov_control.messages import (GRAPH_TOPICS, PAYLOAD_CHANNELS, STATE_CHANNELS,
                                      absolute_topic, by_name,
                                      filter_checkpoint, payload_fraction, payload_rates,
                                      planned_payload, state_input)
from hct_rov_control.model import (HctRovModel, model_from_parameters, parse_parameters,
                                   read_parameters_file)
from hct_rov_control.recording import LAUNCH_METADATA_KEY, decode_metadata, typestore
from hct_rov_control.state import StateEstimator, StateSettings
from hct_rov_sim.closed_loop import ScenarioResult, limit_violations

FloatArray = np.ndarray

#: What the replay reads: topic (relative to the namespace) -> whether it needs it.
NEEDED = {'winches/encoders': True, 'winches/load_cells': True, 'reference': True,
          'thrusters/command': True, 'winches/command': True, 'allocation': True,
          'imu': False, 'pressure': False, 'thrusters/state': False, 'payload': False,
          'payload_estimate': False,
          'odom': False, 'filter_state': False, 'ground_truth': False,
          '/parameter_events': False}
TOPICS = {topic: (GRAPH_TOPICS[topic], needed) for topic, needed in NEEDED.items()}
NODES = ('estimator_node', 'allocator_node')

# Causal order within one stamp (module docstring).
_SENSORS, _ESTIMATE, _REFERENCE, _PARAMETERS, _STEP, _COMMANDS = range(6)
_ORDER = {'odom': _ESTIMATE, 'filter_state': _ESTIMATE, 'winches/encoders': _SENSORS,
          'winches/load_cells': _SENSORS, 'imu': _SENSORS, 'pressure': _SENSORS,
          'thrusters/state': _SENSORS, 'reference': _REFERENCE,
          'payload': _REFERENCE, '/parameter_events': _PARAMETERS, 'allocation': _STEP,
          'thrusters/command': _COMMANDS, 'winches/command': _COMMANDS,
          'payload_estimate': _COMMANDS}


class ReplayError(HctRovError):
    """The bag cannot be replayed (names the topic and what is wrong)."""


@dataclass
class Replay(ScenarioResult):
    """What a replay gives: the time series and the summary, and the comparison of its
    commands with the recorded ones."""

    comparison: dict[str, Any] = field(default_factory=dict)

    def write(self, out: Path) -> None:
        super().write(out)
        (out / 'comparison.json').write_text(json.dumps(self.comparison, indent=2) + '\n')


# -- configuration ----------------------------------------------------------------------------


def recorded_configuration(bag: Path) -> dict[str, Any] | None:
    """What the launcher started the graph with (`hct_rov/launch` in metadata.yaml), or None."""
    import yaml
    try:
        meta = yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())
    except (OSError, yaml.YAMLError):
        return None
    custom = (meta or {}).get('rosbag2_bagfile_information', {}).get('custom_data') or {}
    text = custom.get(LAUNCH_METADATA_KEY)
    return None if text is None else json.loads(decode_metadata(text))


def parse_sets(items: list[str]) -> dict[str, dict[str, Any]]:
    """`[NODE:]KEY=VALUE` (VALUE a YAML scalar or flow list) -> {node or "": {key: value}}.

    Raises:
        ModelError: naming the item.
    """
    import yaml

    from hct_rov_control import parameter_schema

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, text = item.partition('=')
        node, colon, name = key.rpartition(':')
        if not sep or not name:
            raise ModelError('--set', item, 'expected [NODE:]KEY=VALUE, e.g. control.kp=4.0')
        if colon and node not in NODES:
            raise ModelError('--set', item, f'unknown node {node!r}; expected one of '
                             + ', '.join(NODES))
        if not parameter_schema.is_known(name, node or None):
            raise ModelError('--set', item, parameter_schema.unknown_reason(name, node or None))
        try:
            value = yaml_numbers.load(text)
        except yaml.YAMLError:
            raise ModelError('--set', item, 'VALUE is not a YAML scalar or flow list') from None
        out.setdefault(node, {})[name] = value
    return out


def node_parameters(bag: Path, config: Path | None, sets: Mapping[str, Mapping[str, Any]]
                    ) -> tuple[dict[str, dict[str, Any]], str]:
    """Each node's parameters for the replay and where they come from: the bag's recorded
    configuration (or `config`, when given or when the bag has none), then `sets` on top."""
    from hct_rov_control.model import default_config_path

    recorded = recorded_configuration(bag)
    params: dict[str, dict[str, Any]] = {}
    for node in NODES:
        if config is None and recorded is not None:
            values = parse_parameters(recorded['config_text'], node, recorded['config'])
            values.update(recorded['nodes'].get(node, {}))
        else:
            values = read_parameters_file(config or default_config_path(), node)
        values.update(sets.get('', {}))
        values.update(sets.get(node, {}))
        params[node] = values
    source = ('the bag (as launched)' if config is None and recorded is not None else
              str(config or default_config_path()) + (' (the bag keeps no configuration)'
                                                      if recorded is None else ''))
    return params, source


# -- reading the bag --------------------------------------------------------------------------


def _stamp_ns(msg, recorded_ns: int) -> int:
    header = getattr(msg, 'header', None)
    if header is not None:
        return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
    stamp = getattr(msg, 'stamp', None)  # a ParameterEvent
    if stamp is not None:
        return stamp.sec * 1_000_000_000 + stamp.nanosec
    return recorded_ns  # an unstamped message: when the recorder got it


def read_inputs(bag: Path, namespace: str) -> list[tuple[int, int, int, str, Any]]:
    """Every message of `TOPICS` as (stamp [ns], causal order, sequence, topic, message), in
    replay order.

    Raises:
        ReplayError: a needed topic is missing, or a topic has another type (names it).
    """
    full = {absolute_topic(t, namespace): t for t in TOPICS}
    if not (Path(bag) / 'metadata.yaml').is_file():
        raise ReplayError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    items = []
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in full]
        for c in connections:
            wanted = TOPICS[full[c.topic]][0]
            if c.msgtype != wanted:
                raise ReplayError(f'{c.topic}: recorded as {c.msgtype}, the replay needs {wanted}')
        present = {full[c.topic] for c in connections if c.msgcount}
        missing = [absolute_topic(t, namespace) for t, (_, needed) in TOPICS.items()
                   if needed and t not in present]
        if missing:
            raise ReplayError(f'{bag}: no messages on {", ".join(missing)}; the replay needs '
                              'them')
        for seq, (conn, recorded_ns, raw) in enumerate(reader.messages(connections=connections)):
            topic = full[conn.topic]
            msg = reader.deserialize(raw, conn.msgtype)
            items.append((_stamp_ns(msg, recorded_ns), _ORDER.get(topic, _REFERENCE), seq,
                          topic, msg))
    items.sort(key=lambda item: item[:3])
    return items


def _parameter_value(value) -> Any:
    """A rcl_interfaces/ParameterValue as Python (None for NOT_SET)."""
    kind = value.type
    fields = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
              5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
              8: 'double_array_value', 9: 'string_array_value'}
    if kind not in fields:
        return None
    v = getattr(value, fields[kind])
    return v.tolist() if isinstance(v, np.ndarray) else (list(v) if kind >= 5 else v)


# -- the replay -------------------------------------------------------------------------------


def replay(bag: Path, model: HctRovModel, params: Mapping[str, Mapping[str, Any]],
           namespace: str = '/hct_rov', tolerance: float = 1e-9) -> Replay:
    """Feed the bag's inputs through the core; compare its commands with the recorded ones.

    Raises:
        ReplayError: the bag lacks a needed topic or has one of another type; its actuators
            are not the configuration's (another rig's bag, or another config); no recorded
            command could be compared.
        ModelError: a parameter is bad (names it).
    """
    items = read_inputs(bag, namespace)
    _check_actuators(items, model)
    run = _Run(model, params, items)
    for stamp, _, _, topic, msg in items:
        try:
            run.feed(stamp, topic, msg)
        except ModelError:
            run.dropped += 1  # malformed (names that are not the model's): the nodes drop it too
    result = _report(model, run.steps, run.recorded, run.events, run.t0, tolerance, bag)
    result.summary['malformed_messages_dropped'] = run.dropped
    if not result.comparison['steps_compared']:
        raise ReplayError(f'{bag}: none of the {result.comparison["steps"]} replayed steps has a '
                          'recorded command to compare with')
    return result


#: The topics whose names are the actuators', and the field that holds them.
_NAMED = {'winches/encoders': ('name', 'cables'), 'winches/load_cells': ('name', 'cables'),
          'winches/command': ('names', 'cables'), 'thrusters/command': ('names', 'thrusters'),
          'thrusters/state': ('name', 'thrusters')}


def _check_actuators(items: Sequence[tuple[int, int, int, str, Any]], model: HctRovModel) -> None:
    """The first message of each named topic names the configuration's actuators (any order).

    Raises:
        ReplayError: naming the topic, the bag's names and the configuration's.
    """
    seen: set[str] = set()
    for _, _, _, topic, msg in items:
        if topic not in _NAMED or topic in seen:
            continue
        seen.add(topic)
        field, kind = _NAMED[topic]
        names = list(getattr(msg, field))
        expected = list(getattr(model, kind).names)
        if sorted(names) != sorted(expected):
            raise ReplayError(f'{topic}: the bag\'s {kind} are {names}, the configuration\'s '
                              f'{expected}: a bag of another rig or configuration (--config)')


class _Run:
    """The replay's state: the two core objects and what the bag said last."""

    def __init__(self, model: HctRovModel, params: Mapping[str, Mapping[str, Any]],
                 items: list) -> None:
        self.model = model
        self.cables, self.thrusters = list(model.cables.names), list(model.thrusters.names)
        self.state = StateEstimator(model, StateSettings.from_parameters(params['estimator_node']))
        self.controller = Controller(model, ControllerSettings.from_parameters(
            model, params['allocator_node']))
        self.allocator_params = dict(params['allocator_node'])
        #: The estimate the replay's estimator goes on from: estimator_node's first one in the
        #: bag (before it the node was not running, or had nothing usable, or the recorder had
        #: not heard it yet). With the state filter: the first with its `filter_state`
        #: checkpoint; the estimates before it go to the controller as recorded.
        self.checkpoints = {s: m for s, _, _, t, m in items if t == 'filter_state'}
        odoms = [s for s, _, _, t, _ in items if t == 'odom']
        if self.state.filter is not None and self.checkpoints:
            odoms = [s for s in odoms if s in self.checkpoints]
        self.first_estimate = odoms[0] if odoms else None
        self.sample_topics = {'winches/encoders', 'winches/load_cells'} | (
            {t for _, _, _, t, _ in items if t in ('imu', 'pressure')})
        self.sample: dict[str, int] = {}  # latest stamp of each topic of the estimator's sample
        self.estimated = -1
        self.recorded: dict[int, dict[str, Any]] = {}  # stamp -> the recorded commands then
        self.last_thrust: np.ndarray | None = None
        self.last_winch: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.truth = self.reference = self.t0 = None
        self.steps: list[tuple] = []
        self.events: list[dict[str, Any]] = []
        self.dropped = 0

    def feed(self, stamp: int, topic: str, msg) -> None:
        t = stamp * 1e-9
        state, controller = self.state, self.controller
        if topic in STATE_CHANNELS:
            try:
                value = state_input(self.model, topic, msg)  # as estimator_node reads it
            except ValueError:
                self.dropped += 1  # and drops it
                return
            if value is not None or STATE_CHANNELS[topic] not in PAYLOAD_CHANNELS:
                state.receive(STATE_CHANNELS[topic], value, t, t)
        if topic in ('winches/encoders', 'winches/load_cells', 'imu', 'pressure'):
            if topic == 'winches/load_cells':
                controller.receive_load_cells(value, t)
            elif topic == 'winches/encoders':
                controller.receive_encoders(value, t)
            self.sample[topic] = stamp
            if len(self.sample) == len(self.sample_topics) and \
                    len(set(self.sample.values())) == 1 and stamp > self.estimated and \
                    self.first_estimate is not None and stamp > self.first_estimate:
                self.estimated = stamp
                update = state.step(t)
                if update.usable:
                    controller.receive_state(update.oMb, update.twist, t)
        elif topic == 'thrusters/state':
            controller.receive_esc(by_name(msg, 'effort', self.thrusters, topic), t)
        elif topic == 'reference':
            self.reference = msg
            controller.receive_reference(Reference(
                se3_from_pose_message(msg.pose), _vec(msg.twist), _vec(msg.accel),
                planned_payload(msg), payload_fraction(msg), *payload_rates(msg)), t)
            if msg.time_from_start >= 0.0:
                self.t0 = t - msg.time_from_start
        elif topic == 'payload':
            if math.isfinite(msg.data) and msg.data >= 0:
                controller.receive_payload(float(msg.data))
                state.receive('declared_payload', float(msg.data), t, t)
        elif topic == '/parameter_events':
            changed = {p.name: _parameter_value(p.value) for p in msg.changed_parameters}
            if msg.node.endswith('/allocator_node') and changed:
                self.allocator_params.update(changed)
                controller.configure(ControllerSettings.from_parameters(self.model,
                                                                     self.allocator_params))
                self.events.append({'t': t, 'parameters': changed})
        elif topic == 'thrusters/command':
            self.last_thrust = by_name(msg, 'force', self.thrusters, topic)
            self.recorded.setdefault(stamp, {})['thrusts'] = self.last_thrust
        elif topic == 'winches/command':
            modes = by_name(msg, 'mode', self.cables, topic)
            self.last_winch = (modes, by_name(msg, 'length', self.cables, topic),
                               by_name(msg, 'tension', self.cables, topic))
            self.recorded.setdefault(stamp, {})['winches'] = self.last_winch
        elif topic == 'odom' and self.estimated < 0:
            # The replay starts in the state the bag first shows: estimator_node's estimates
            # before the recorder heard it (discovery takes a moment) are not in the bag.
            twist = _vec(msg.twist.twist)
            controller.receive_state(se3_from_pose_message(msg.pose.pose), twist, t)
            if stamp == self.first_estimate:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                checkpoint = self.checkpoints.get(stamp)
                state.seed(np.array([p.x, p.y, p.z]), (q.x, q.y, q.z, q.w), twist, t,
                           None if checkpoint is None else filter_checkpoint(checkpoint))
                self.estimated = stamp
        elif topic == 'ground_truth':
            self.truth = msg
        elif topic == 'allocation':
            # The monitor judges the evidence against what the hardware executes: the recorded
            # commands, which the recorded sensors answer.
            applied = None if self.last_thrust is None or self.last_winch is None else \
                Commands(self.last_thrust, *self.last_winch)
            out = controller.step(t, applied)
            self.events += [{'t': e.t, 'kind': e.kind, 'message': e.message}
                            for e in out.events if e.kind != 'safe_hold']
            self.steps.append((stamp, out, self.reference, self.truth, state.oMb))


def _vec(v) -> FloatArray:
    return np.array([v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y,
                     v.angular.z])


# -- the comparison and the time series -------------------------------------------------------


def _report(model: HctRovModel, steps, recorded, event_log, t0, tolerance, bag) -> Replay:
    cables, thrusters = list(model.cables.names), list(model.thrusters.names)
    channels = ([f'thrust:{n}' for n in thrusters] + [f'tension:{n}' for n in cables]
                + [f'length:{n}' for n in cables] + [f'mode:{n}' for n in cables])
    worst = dict.fromkeys(channels, 0.0)
    first: dict[str, float | None] = dict.fromkeys(channels)
    axes = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
    has_truth = any(s[3] is not None for s in steps)
    columns = (['t', 'stamp_s'] + [f'ref_{a}' for a in axes] + [f'est_{a}' for a in axes]
               + ([f'true_{a}' for a in axes] if has_truth else [])
               + [f'wrench_{a}' for a in ('fx', 'fy', 'fz', 'mx', 'my', 'mz')]
               + [f'thrust_cmd_{n}' for n in thrusters]
               + [f'recorded_thrust_cmd_{n}' for n in thrusters]
               + [f'tension_cmd_{n}' for n in cables]
               + [f'recorded_tension_cmd_{n}' for n in cables]
               + [f'thrust_difference_{n}' for n in thrusters]
               + [f'tension_difference_{n}' for n in cables]
               + ['payload_kg', 'allocation_status', 'position_error'])
    rows = []
    start = t0 if t0 is not None else (steps[0][0] * 1e-9 if steps else 0.0)
    compared = 0
    nan6 = np.full(6, np.nan)
    for stamp, out, ref, truth, oMb in steps:
        t = stamp * 1e-9
        cmd = out.commands
        rec = recorded.get(stamp, {})
        if 'thrusts' in rec and 'winches' in rec:
            compared += 1
            modes, lengths, tensions = rec['winches']
            pairs = [(f'thrust:{n}', a, b) for n, a, b in zip(thrusters, cmd.thrusts, rec['thrusts'])]
            pairs += [(f'tension:{n}', a, b) for n, a, b in zip(cables, cmd.tensions, tensions)]
            pairs += [(f'length:{n}', a, b) for n, a, b in zip(cables, cmd.lengths, lengths)]
            pairs += [(f'mode:{n}', a, b) for n, a, b in zip(cables, cmd.modes, modes)]
            for name, a, b in pairs:
                d = abs(float(a) - float(b))
                worst[name] = max(worst[name], d)
                if d > tolerance and first[name] is None:
                    first[name] = round(t - start, 9)
        ref_pose = nan6 if ref is None else se3_to_pose(se3_from_pose_message(ref.pose))
        est_pose = nan6 if oMb is None else se3_to_pose(oMb)
        true_pose = se3_to_pose(se3_from_pose_message(truth.pose.pose)) \
            if truth is not None else nan6
        actual = true_pose if has_truth else est_pose
        rec_thrusts = rec.get('thrusts', np.full(len(thrusters), np.nan))
        rec_tensions = rec['winches'][2] if 'winches' in rec else np.full(len(cables), np.nan)
        result = out.allocation
        rows.append(np.concatenate([
            (t - start, t), ref_pose, est_pose, *([true_pose] if has_truth else []),
            np.zeros(6) if out.wrench is None else out.wrench, cmd.thrusts, rec_thrusts,
            cmd.tensions, rec_tensions, cmd.thrusts - rec_thrusts, cmd.tensions - rec_tensions,
            (np.nan if ref is None or planned_payload(ref) is None else planned_payload(ref),
             3 if result is None else {'ok': 0, 'saturated': 1}.get(result.status.value, 2),
             float(np.linalg.norm(ref_pose[:3] - actual[:3])))]))
    table = np.array(rows) if rows else np.zeros((0, len(columns)))
    differing = {n: {'max_abs_difference': worst[n], 'first_difference_t': first[n]}
                 for n in channels}
    firsts = [v for v in first.values() if v is not None]
    comparison = {
        'tolerance': tolerance, 'steps': len(steps), 'steps_compared': compared,
        'identical': not firsts, 'first_difference_t': min(firsts) if firsts else None,
        'max_abs_difference': max(worst.values(), default=0.0), 'channels': differing}
    c = {name: k for k, name in enumerate(columns)}
    err = table[:, c['position_error']] if len(table) else np.zeros(1)
    thrust = table[:, [c[f'thrust_cmd_{n}'] for n in thrusters]] if len(table) else np.zeros((1, 1))
    tension = table[:, [c[f'tension_cmd_{n}'] for n in cables]] if len(table) else np.zeros((1, 1))
    # The sensors are the recorded ones: the vehicle went where the recorded commands took it,
    # so the tracking figures are the recorded run's, whatever the replayed commands.
    summary = {
        'bag': str(bag), 'steps': len(steps),
        'position_error_from': 'ground_truth' if has_truth else
        'the estimate (the bag has no ground_truth)',
        'recorded_rms_position_error_m': float(np.sqrt(np.nanmean(err ** 2))),
        'recorded_max_position_error_m': float(np.nanmax(err)),
        'max_abs_thrust_N': float(np.max(np.abs(thrust))),
        'max_tension_N': float(np.max(tension)),
        'limit_violations': int(limit_violations(model, tension, thrust)),
        'safe_hold_steps': int(np.sum(table[:, c['allocation_status']] == 3)) if len(table) else 0,
        # Steps the bag gives no reference for yet: the recorder had not heard trajectory_node.
        'steps_without_reference': sum(1 for step in steps if step[2] is None),
        'events': event_log,
        'identical_to_recorded': comparison['identical'],
    }
    if has_truth:
        e = np.linalg.norm(table[:, [c['est_x'], c['est_y'], c['est_z']]]
                           - table[:, [c['true_x'], c['true_y'], c['true_z']]], axis=1)
        summary['estimation_rms_position_error_m'] = float(np.sqrt(np.nanmean(e ** 2)))
    return Replay(columns, table, summary, comparison)


def write_replay_plots(result: Replay, out: Path, title: str) -> list[Path]:
    """pose (reference, estimate and, when recorded, the truth), commands (replayed against
    recorded) and tracking_error."""
    from hct_rov_sim.plots import Figures

    figure = Figures(result.columns, result.rows, out, title)
    axes = ('x', 'y', 'z')
    figure('pose', [
        ('position', [(f'ref_{a}', f'{a} ref') for a in axes] +
         [(f'est_{a}', f'{a} estimate') for a in axes] +
         [(f'true_{a}', f'{a} true') for a in axes], 'm'),
        ('orientation', [(f'ref_{a}', f'{a} ref') for a in ('roll', 'pitch', 'yaw')] +
         [(f'est_{a}', f'{a} estimate') for a in ('roll', 'pitch', 'yaw')], 'rad')])
    cols = result.columns
    thrusters = [n[len('thrust_cmd_'):] for n in cols if n.startswith('thrust_cmd_')]
    cables = [n[len('tension_cmd_'):] for n in cols if n.startswith('tension_cmd_')]
    figure('commands', [
        ('thrust, replayed', [(f'thrust_cmd_{n}', n) for n in thrusters], 'N'),
        ('replayed - recorded', [(f'thrust_difference_{n}', n) for n in thrusters], 'N'),
        ('tension, replayed', [(f'tension_cmd_{n}', n) for n in cables], 'N'),
        ('replayed - recorded', [(f'tension_difference_{n}', n) for n in cables], 'N')])
    figure('tracking_error', [('position error', [('position_error', '|p_ref - p|')], 'm')])
    return figure.written


def model_for(params: Mapping[str, Mapping[str, Any]]) -> HctRovModel:
    return model_from_parameters(params['allocator_node'])

"""`hct-rov`: the command line of the suite.

Each sub-command imports what it needs when it runs, so `hct-rov model` never loads rclpy.
Errors the suite raises on purpose (`HctRovError`) end as one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from hct_rov_control.arrays import Vector
from hct_rov_control.exceptions import HctRovError

EXIT_USAGE = 2


class CliError(HctRovError):
    """Bad command-line input."""


def payload_value(text: str) -> float | str:
    """--payload: a mass in water [kg] or "unknown"."""
    if text.strip().lower() == 'unknown':
        return 'unknown'
    return finite_float(text)


def finite_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f'not finite: {text!r}')
    return x


#: The longest duration a command takes [s] (a day): beyond it a number is a typo.
MAX_DURATION = 86400.0


def positive_seconds(text: str) -> float:
    """A duration [s] in (0, MAX_DURATION]."""
    x = finite_float(text)
    if not 0.0 < x <= MAX_DURATION:
        raise argparse.ArgumentTypeError(f'expected a duration in (0, {MAX_DURATION:g}] s, '
                                         f'got {text!r}')
    return x


def existing_file(text: str) -> Path:
    """A file that exists ("-" for stdin where the help says so)."""
    path = Path(text)
    if text != '-' and not path.is_file():
        raise argparse.ArgumentTypeError(f'{text}: ' + ('a directory, expected a file'
                                                        if path.is_dir() else 'no such file'))
    return path


def existing_dir(text: str) -> Path:
    """A directory that exists (a bag)."""
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: ' + ('a file, expected a directory'
                                                        if path.exists() else 'no such directory'))
    return path


def output_dir(text: str) -> Path:
    """A directory to write into: anything but an existing file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: a file, expected a directory to write into')
    return path


def output_file(text: str) -> Path:
    """A file to write: not a directory, in a directory that exists."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: a directory, expected a file to write')
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: no such directory {path.parent}')
    return path


def _add_config(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', type=existing_file, default=None,
                        help='ROS parameters file with the shared model '
                             '(default: the bundled config/lirmm_pool.yaml)')


def _rows(a: Any) -> list[list[float]]:
    return [[float(x) for x in row] for row in a]


# --------------------------------------------------------------------------------------------
# model


def model_report(config: Path | None, pose: Vector | None) -> dict[str, Any]:
    """Cable lengths, unit vectors, W_c, W_t and dl/dgamma at a pose (default: home)."""
    import numpy as np

    from hct_rov_control.kinematics import length_jacobian, wrench_matrices
    from hct_rov_control.model import load_model

    model = load_model(config)
    gamma = np.asarray(pose if pose is not None else model.home, dtype=float)
    geometry, W_c, W_t = wrench_matrices(model, gamma)
    return {
        'frame_id': model.frame_id,
        'pose': gamma.tolist(),
        'cable_names': list(model.cables.names),
        'cable_lengths': geometry.lengths.tolist(),
        'unit_vectors': _rows(geometry.units),
        'thruster_names': list(model.thrusters.names),
        'W_c': _rows(W_c),
        'W_t': _rows(W_t),
        'length_jacobian': _rows(length_jacobian(model, gamma)),
    }


def _print_model(report: dict[str, Any]) -> None:
    x, y, z, r, p, yaw = report['pose']
    print(f'pose [m, rad] in {report["frame_id"]}: x={x:.4f} y={y:.4f} z={z:.4f} '
          f'roll={r:.4f} pitch={p:.4f} yaw={yaw:.4f}')
    print(f'{"cable":<10} {"length [m]":>11}   unit vector (vehicle -> anchor)')
    for name, length, u in zip(report['cable_names'], report['cable_lengths'],
                               report['unit_vectors']):
        print(f'{name:<10} {length:>11.4f}   [{u[0]:+.4f} {u[1]:+.4f} {u[2]:+.4f}]')


def cmd_model(args: argparse.Namespace) -> int:
    report = model_report(args.config, args.pose)
    if args.json:
        print(json.dumps(report))
    else:
        _print_model(report)
    return 0


# --------------------------------------------------------------------------------------------
# allocate


def _vector(value: Any, size: int, name: str) -> list[float]:
    if not isinstance(value, list) or len(value) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value):
        raise CliError(f'{name}: expected {size} finite numbers, got {value!r}')
    return [float(v) for v in value]


def run_batch(source: Path, handle: Callable[[dict], dict]) -> int:
    """One JSON object in per line of `source` ("-": stdin), one JSON line out, in order.

    A bad line stops the run with an error naming the line; the lines before it are printed.
    """
    try:
        text = sys.stdin.read() if str(source) == '-' else Path(source).read_text()
    except OSError as exc:
        raise CliError(f'{source}: cannot read: {exc.strerror}') from None
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            item = json.loads(line)
            if not isinstance(item, dict):
                raise CliError('expected a JSON object')
            out = handle(item)
        except (json.JSONDecodeError, HctRovError, TypeError, ValueError) as exc:
            raise CliError(f'{source}: line {number}: {exc}') from None
        print(json.dumps(out), flush=True)
    return 0


def allocate_one(allocators: dict[str, Any], pose: Vector, wrench: Vector,
                 payload_kg: float, mode: str) -> dict[str, Any]:
    """One allocation: `wrench` plus the support of `payload_kg` (in water) at the gripper."""
    import numpy as np

    from hct_rov_control.dynamics import Payload, payload_wrench
    from hct_rov_control.kinematics import rotation

    if mode not in allocators:
        raise CliError(f'mode: expected "hct" or "rov", got {mode!r}')
    if not math.isfinite(payload_kg) or payload_kg < 0:
        raise CliError(f'payload: expected a finite mass >= 0 [kg], got {payload_kg!r}')
    allocator = allocators[mode]
    gamma = np.asarray(pose, dtype=float)
    w = np.asarray(wrench, dtype=float) - payload_wrench(
        allocator.model, rotation(gamma[3:]), Payload(mass_in_water=payload_kg))
    return allocator.solve(gamma, w).as_dict()


def cmd_allocate(args: argparse.Namespace) -> int:
    from hct_rov_control.allocation import AllocationSettings, Allocator
    from hct_rov_control.model import default_config_path, read_parameters_file, model_from_parameters

    params = read_parameters_file(args.config or default_config_path(), 'allocator_node')
    model = model_from_parameters(params)
    settings = AllocationSettings.from_parameters(model, params)
    allocators = {mode: Allocator(model, settings, mode) for mode in ('hct', 'rov')}
    if args.batch is not None:
        return run_batch(args.batch, lambda item: allocate_one(
            allocators, _vector(item.get('pose'), 6, 'pose'),
            _vector(item.get('wrench', [0.0] * 6), 6, 'wrench'),
            float(item.get('payload', 0.0)), item.get('mode', 'hct')))
    if args.pose is None:
        raise CliError('--pose is required without --batch')
    out = allocate_one(allocators, args.pose, args.wrench, args.payload, args.mode)
    if args.json:
        print(json.dumps(out))
    else:
        print(f'status: {out["status"]}   mode: {out["mode"]}   solver: {out["solver"]} '
              f'({out["iterations"]} iterations, {out["solve_time_s"] * 1e6:.0f} us)')
        print('tensions [N]:  ' + ' '.join(f'{t:8.2f}' for t in out['tensions']))
        print('thrusts  [N]:  ' + ' '.join(f'{f:8.2f}' for f in out['thrusts']))
        print('wrench error:  ' + ' '.join(f'{e:8.3g}' for e in out['wrench_error']))
        if out['saturated']:
            print('saturated:     ' + ', '.join(out['saturated']))
    return 0


# --------------------------------------------------------------------------------------------
# plan and goal


def cmd_plan(args: argparse.Namespace) -> int:
    import numpy as np

    from hct_rov_control.model import default_config_path, model_from_parameters, read_parameters_file
    from hct_rov_control.exceptions import GoalRejected
    from hct_rov_control.trajectory import Limits, Segment, check_goal, shortest_duration

    params = read_parameters_file(args.config or default_config_path(), 'trajectory_node')
    model = model_from_parameters(params)
    limits = Limits.from_parameters(params)
    try:
        start = check_goal(args.start, model.frame_id, model, limits)
    except GoalRejected as exc:
        raise CliError(f'--from: {exc.field}: {exc.reason} (got {exc.value})') from None
    try:
        goal = check_goal(args.to, model.frame_id, model, limits)
    except GoalRejected as exc:
        raise CliError(f'--to: {exc.field}: {exc.reason} (got {exc.value})') from None
    if args.duration is not None and args.duration <= 0:
        raise CliError(f'--duration: must be > 0 [s], got {args.duration}')
    if not 0 < args.rate <= 10_000:
        raise CliError(f'--rate: must be in (0, 10000] Hz, got {args.rate}')
    T = args.duration or shortest_duration(start, goal, limits)
    seg = Segment(start, goal, T)
    times = np.linspace(0.0, T, max(2, int(round(T * args.rate)) + 1))
    samples = [seg.sample(float(t)) for t in times]
    if args.csv:
        cols = ['t', 'x', 'y', 'z', 'roll', 'pitch', 'yaw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz',
                'ax', 'ay', 'az', 'alpha_x', 'alpha_y', 'alpha_z']
        print(','.join(cols))
        for sp in samples:
            print(','.join(f'{v:.9g}' for v in [sp.t, *sp.pose, *sp.twist, *sp.accel]))
    else:
        print(json.dumps({'duration': T, 't': times.tolist(),
                          'pose': [sp.pose.tolist() for sp in samples],
                          'twist': [sp.twist.tolist() for sp in samples],
                          'accel': [sp.accel.tolist() for sp in samples]}))
    return 0


def cmd_goal(args: argparse.Namespace) -> int:
    from hct_rov_control.nodes.goal_client import send_goal

    return send_goal([getattr(args, axis) for axis in GOAL_AXES], args.duration, args.wait,
                     args.timeout, args.namespace, args.frame_id)


# --------------------------------------------------------------------------------------------
# estimate


def _measurement(item: dict, m: int, p: int) -> Any:
    from hct_rov_control.estimation import Measurement

    unknown = set(item) - {'lengths', 'tensions', 'thrusts', 'payload', 'imu_rpy', 'depth',
                           'initial_pose'}
    if unknown:
        raise CliError(f'unknown keys {sorted(unknown)}')
    for key in ('lengths', 'tensions', 'thrusts'):
        if key not in item:
            raise CliError(f'{key}: missing')
    import numpy as np

    imu = item.get('imu_rpy')
    return Measurement(lengths=np.array(_vector(item['lengths'], m, 'lengths')),
                       tensions=np.array(_vector(item['tensions'], m, 'tensions')),
                       thrusts=np.array(_vector(item['thrusts'], p, 'thrusts')),
                       payload_kg=float(item.get('payload', 0.0)),
                       imu_rpy=None if imu is None else np.array(_vector(imu, 3, 'imu_rpy')),
                       depth=None if item.get('depth') is None else float(item['depth']))


def cmd_estimate(args: argparse.Namespace) -> int:
    from hct_rov_control.estimation import Estimator, EstimatorSettings
    from hct_rov_control.model import default_config_path, model_from_parameters, read_parameters_file

    params = read_parameters_file(args.config or default_config_path(), 'estimator_node')
    model = model_from_parameters(params)
    estimator = Estimator(model, EstimatorSettings.from_parameters(params))

    def one(item: dict) -> dict:
        if item.get('initial_pose') is not None:
            estimator.reset(_vector(item['initial_pose'], 6, 'initial_pose'))
        out = estimator.estimate(_measurement(item, model.m, model.p)).as_dict()
        return {k: out[k] for k in ('pose', 'covariance', 'status', 'iterations', 'residual',
                                    'condition_number', 'tensions', 'thrusts', 'excluded_cables')}

    if args.batch is not None:
        return run_batch(args.batch, one)
    if args.lengths is None or args.tensions is None or args.thrusts is None:
        raise CliError('--lengths, --tensions and --thrusts are required without --batch')
    item = {'lengths': args.lengths, 'tensions': args.tensions, 'thrusts': args.thrusts,
            'payload': args.payload, 'imu_rpy': args.imu_rpy, 'depth': args.depth,
            'initial_pose': args.initial_pose}
    out = one(item)
    if args.json:
        print(json.dumps(out))
    else:
        x, y, z, r, p, yaw = out['pose']
        sd = [math.sqrt(max(out['covariance'][k][k], 0.0)) for k in range(6)]
        print(f"status: {out['status']}   {out['iterations']} iterations, residual "
              f"{out['residual']:.3g}, condition number {out['condition_number']:.3g}")
        print(f'pose: x={x:.4f} y={y:.4f} z={z:.4f} roll={r:.4f} pitch={p:.4f} yaw={yaw:.4f}')
        print('1-sigma [m, rad]: ' + ' '.join(f'{v:.2e}' for v in sd))
    return 0


# --------------------------------------------------------------------------------------------
# scenario


def _scenario_inputs(args: argparse.Namespace):
    from hct_rov_control.model import default_config_path, model_from_parameters, read_parameters_file

    config = Path(args.config or default_config_path())
    params = read_parameters_file(config)
    mission = Path(args.mission or default_config_path().parent / 'missions' / 'paper.yaml')
    return config, params, model_from_parameters(params), mission


def fly(args: argparse.Namespace, mode: str, payload: float | str, out: Path,
        through_ros: bool, estimator: str, faults: Sequence[str] = (),
        truth: Sequence[str] = (), real_time: bool = False,
        domain_id: int | None = None) -> dict[str, Any]:
    """One scenario, offline or through the ROS graph (in lockstep, or in wall-clock time with
    `real_time`): write it under `out`, return its summary.

    `estimator`: ground_truth, kinetostatic or kinetostatic_no_imu (offline only).
    `domain_id`: the graph's ROS domain (default: ROS_DOMAIN_ID).
    """
    import os

    from hct_rov_sim.plots import write_plots

    from hct_rov_sim.truth import parse_assignment

    if not isinstance(payload, str) and (not math.isfinite(payload) or payload < 0):
        raise CliError(f'--payload: expected a mass in water >= 0 [kg] or "unknown", got {payload}')
    config, params, model, mission = _scenario_inputs(args)
    params = {**params, **dict(parse_assignment(text) for text in truth)}
    from hct_rov_sim.faults import Fault

    injected = [Fault.parse(text, model) for text in faults]
    if through_ros:
        from hct_rov_sim.graph_scenario import run_through_ros

        if estimator == 'kinetostatic_no_imu':
            raise CliError('--estimator kinetostatic_no_imu: only --offline has it (estimator_node '
                           'always fuses the IMU and depth it receives)')
        domain = int(os.environ.get('ROS_DOMAIN_ID', '0')) if domain_id is None else domain_id
        result = run_through_ros(model, config, params, mode, payload, mission, out, domain,
                                 estimator, faults=injected, real_time=real_time)
    else:
        from hct_rov_sim.closed_loop import node_parameters, run_scenario

        node_params = node_parameters(config)
        result = run_scenario(model, params, mode, payload, mission,
                              'ground_truth' if estimator == 'ground_truth' else 'kinetostatic',
                              use_imu=estimator != 'kinetostatic_no_imu', faults=injected,
                              node_params=node_params)
        result.summary['through'] = 'offline'
    result.summary['plots'] = [str(p) for p in write_plots(
        result.columns, result.rows, out / 'plots',
        f'{mode.upper()} {payload if isinstance(payload, str) else format(payload, "g")} kg '
        f'({"ROS graph" if through_ros else "offline"})')]
    result.write(out)
    return result.summary


def cmd_scenario(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.real_time and not args.through_ros:
        raise CliError('--real-time: only with --through-ros (the offline loop has no clock)')
    s = fly(args, args.mode, args.payload, out, args.through_ros, args.estimator, args.fault,
            args.truth, args.real_time)
    print(json.dumps(s, indent=2))
    print(f'\nwrote {out / "timeseries.csv"}, {out / "summary.json"} and {len(s["plots"])} plots '
          f'in {out / "plots"}' + (f', the bag in {s["bag"]}' if 'bag' in s else ''),
          file=sys.stderr)
    return 0 if s['success'] or args.allow_failure else 1


# --------------------------------------------------------------------------------------------
# launch


def cmd_launch(args: argparse.Namespace) -> int:
    import os

    from hct_rov_control.launcher import Launcher
    from hct_rov_control.model import default_config_path, load_model

    config = args.config or default_config_path()
    load_model(config)  # refuse a bad configuration before starting anything
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    if args.record is not None and Path(args.record).exists():
        raise CliError(f'--record: {args.record} exists; rosbag2 will not overwrite a bag')
    launcher = Launcher(config, args.namespace, args.mission, args.use_sim_time, args.network,
                        domain, mock_hardware=not args.no_mock_hardware,
                        respawn_limit=args.respawn, record=args.record, compose=args.compose)
    launcher.say('launcher', f'ROS_DOMAIN_ID={domain}, discovery '
                             f'{"SUBNET" if args.network else "LOCALHOST"}, namespace '
                             f'{args.namespace}; Ctrl-C stops everything')
    return launcher.run(args.duration)


def cmd_record(args: argparse.Namespace) -> int:
    import subprocess

    out = Path(args.out)
    if args.recover is not None:
        from hct_rov_control.recording import recover

        if out.exists():
            raise CliError(f'--out: {out} exists; rosbag2 will not overwrite a bag')
        if not Path(args.recover).is_dir():
            raise CliError(f'--recover: {args.recover} is not a bag directory')
        try:
            counts = recover(Path(args.recover), out)
        except FileNotFoundError as exc:
            raise CliError(f'--recover: {exc}') from None
        print(f'recovered {sum(counts.values())} messages on {len(counts)} topics into {out}')
        for topic, n in sorted(counts.items()):
            print(f'  {topic}: {n}')
        return 0
    if out.exists():
        raise CliError(f'--out: {out} exists; rosbag2 will not overwrite a bag')
    topics = args.topics or ['']
    cmd = [sys.executable, '-m', 'hct_rov_control.nodes.recorder_node', '--ros-args',
           '-p', f'output:={out.resolve()}', '-p', f'topics:=[{",".join(repr(t) for t in topics)}]']
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """The paper's four scenarios (rov/hct x 15/250 kg) and their comparison."""
    from hct_rov_sim.concurrent_runs import run_concurrently

    if args.jobs < 1:
        raise CliError(f'--jobs: expected a count >= 1, got {args.jobs}')
    out = Path(args.out)
    names = [(mode, kg, f'{mode}_{kg:g}kg') for mode in ('rov', 'hct') for kg in (15.0, 250.0)]
    if args.through_ros:
        taken = [name for _, _, name in names if (out / name / 'bag').exists()]
        if taken:  # refused before any graph flies, not after the first ones
            raise CliError(f'--out: {out / taken[0] / "bag"} exists; rosbag2 will not '
                           f'overwrite a bag (remove {out} or pass another --out)')
    comparison: dict[str, Any] = {'through': 'ros' if args.through_ros else 'offline',
                                  'scenarios': {}}
    print(f'{", ".join(name for _, _, name in names)}: {args.jobs} at a time ...',
          file=sys.stderr, flush=True)
    # The pose is known, as in the paper: the comparison is about load sharing, and the
    # ROV-only vehicle's slack cables could not give it anyway.
    tasks = [partial(_fly_task, args, mode, kg, out / name, args.through_ros, 'ground_truth')
             for mode, kg, name in names]
    summaries = run_concurrently(
        tasks, args.jobs, int(os.environ.get('ROS_DOMAIN_ID', '0')),
        lambda k, s: print(f'{names[k][2]}: success {s["success"]}, {s["wall_time_s"]:.0f} s',
                           file=sys.stderr, flush=True))
    comparison['scenarios'] = {name: s for (_, _, name), s in zip(names, summaries)}
    runs = comparison['scenarios']
    comparison['thrust_reduction_15kg'] = 1.0 - runs['hct_15kg']['max_abs_thrust_N'] / \
        runs['rov_15kg']['max_abs_thrust_N']
    comparison['thrust_reduction_15kg_carrying'] = 1.0 - \
        runs['hct_15kg']['max_abs_thrust_carrying_N'] / runs['rov_15kg']['max_abs_thrust_carrying_N']
    comparison['paper_thrust_reduction_15kg'] = 0.7273
    (out / 'comparison.json').write_text(json.dumps(comparison, indent=2) + '\n')
    text = comparison_table(comparison)
    (out / 'comparison.md').write_text(text)
    print(text)
    print(f'wrote {out / "comparison.md"}, {out / "comparison.json"} and a folder per scenario',
          file=sys.stderr)
    return 0


def _fly_task(args: argparse.Namespace, mode: str, kg: float | str, out: Path, through_ros: bool,
              estimator: str, domain_id: int) -> dict[str, Any]:
    """`fly`, as a task of `run_concurrently` (the domain last)."""
    return fly(args, mode, kg, out, through_ros, estimator, domain_id=domain_id)


def comparison_table(comparison: dict[str, Any]) -> str:
    """comparison.md: one row per scenario, then the thrust reduction against the paper's."""
    lines = [f"Through: {comparison['through']}.", '',
             '| scenario | success | positioning | peak thrust [N] | peak thrust carrying [N] | '
             'peak tension [N] | RMS / max error [mm] | reason |',
             '| --- | --- | --- | ---: | ---: | ---: | ---: | --- |']
    for name, s in comparison['scenarios'].items():
        lines.append(f"| {name} | {'yes' if s['success'] else 'no'} | {s['estimator'].split()[0]} | "
                     f"{s['max_abs_thrust_N']:.1f} | {s['max_abs_thrust_carrying_N']:.1f} | "
                     f"{s['max_tension_N']:.0f} | {s['rms_position_error_m'] * 1e3:.1f} / "
                     f"{s['max_position_error_m'] * 1e3:.1f} | {s['failure_reason']} |")
    lines.append('')
    lines.append(f"Peak-thrust reduction with 15 kg (1 - hct / rov), whole run: "
                 f"{comparison['thrust_reduction_15kg'] * 100:.1f} %; while carrying the object: "
                 f"{comparison['thrust_reduction_15kg_carrying'] * 100:.1f} % (the paper: 72.73 %).")
    lines.append('Before the grasp the neutral ROV-only vehicle needs no thrust, while the HCT-ROV '
                 'pushes down against its cables\' minimum tension (cables.tension_min).')
    return '\n'.join(lines) + '\n'


# --------------------------------------------------------------------------------------------
# replay


def cmd_replay(args: argparse.Namespace) -> int:
    """A bag's recorded inputs through the control core again, compared with its commands."""
    from hct_rov_sim.replay import (ReplayError, model_for, node_parameters, parse_sets, replay,
                                    write_replay_plots)

    bag, out = Path(args.bag), Path(args.out)
    if not (bag / 'metadata.yaml').is_file():
        raise CliError(f'BAG: {bag} is not a rosbag2 bag directory (no metadata.yaml)')
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise CliError(f'--tolerance: expected a number >= 0, got {args.tolerance}')
    params, source = node_parameters(bag, args.config, parse_sets(args.set))
    try:
        result = replay(bag, model_for(params), params, args.namespace, args.tolerance)
    except ReplayError as exc:
        raise CliError(str(exc)) from None
    result.summary['configuration'] = source
    result.summary['set'] = list(args.set)
    result.summary['plots'] = [str(p) for p in write_replay_plots(
        result, out / 'plots', f'replay of {bag.resolve().parent.name}/{bag.name}'
        + (f' ({", ".join(args.set)})' if args.set else ''))]
    result.write(out)
    c = result.comparison
    print(f'replayed {c["steps"]} control steps of {bag} through the core '
          f'(configuration: {source}{"; set " + ", ".join(args.set) if args.set else ""})')
    if c['identical']:
        print(f'commands: identical to the recorded ones within {c["tolerance"]:g} '
              f'({c["steps_compared"]} steps compared; largest difference '
              f'{c["max_abs_difference"]:.3g})')
    else:
        print(f'commands: differ from the recorded ones from t = {c["first_difference_t"]:.2f} s '
              f'(largest difference {c["max_abs_difference"]:.4g})')
        print(f'{"channel":<16} {"max |difference|":>17}   first differs at [s]')
        for name, ch in c['channels'].items():
            if ch['first_difference_t'] is not None:
                print(f'{name:<16} {ch["max_abs_difference"]:>17.6g}   '
                      f'{ch["first_difference_t"]:.2f}')
    s = result.summary
    if s['steps_without_reference']:
        print(f'the bag has no reference for its first {s["steps_without_reference"]} control '
              'steps (the recorder did not hear trajectory_node yet): the core holds safe there')
    print(f'replayed commands: peak thrust {s["max_abs_thrust_N"]:.1f} N, peak tension '
          f'{s["max_tension_N"]:.0f} N, {s["limit_violations"]} limit violations, '
          f'{s["safe_hold_steps"]} safe-hold steps')
    print(f'the recorded run (the sensors replayed are its own): tracking error vs '
          f'{s["position_error_from"]} {s["recorded_rms_position_error_m"] * 1e3:.2f} mm RMS, '
          f'{s["recorded_max_position_error_m"] * 1e3:.2f} mm max')
    print(f'wrote {out / "comparison.json"}, {out / "summary.json"}, {out / "timeseries.csv"} '
          f'and {len(s["plots"])} plots in {out / "plots"}')
    return 0


# --------------------------------------------------------------------------------------------
# bench


def cmd_bench(args: argparse.Namespace) -> int:
    from hct_rov_control.model import load_model

    model = load_model(args.config)
    if args.target in ('allocation', 'estimation'):
        from hct_rov_control.benchmarks import allocation as qp, estimation as fk

        if args.target == 'allocation':
            report, table = qp.run(model, size=args.problems or 10_000), qp.format_table
        else:
            report, table = fk.run(model, count=args.problems or 200), fk.format_table
        print(json.dumps(report) if args.json else table(report))
        return 0
    if args.target == 'capacity':
        from hct_rov_control.benchmarks import capacity as bench_capacity
        from hct_rov_control.model import default_config_path, read_parameters_file
        from hct_rov_control.trajectory import Limits

        limits = Limits.from_parameters(read_parameters_file(args.config or default_config_path()))
        load = list(os.getloadavg())
        report = bench_capacity.run(model, limits, poses=args.problems or 200,
                                    threads=os.cpu_count() or 1)
        if args.write is not None:
            import numpy as np

            from hct_rov_control.trajectory import load_mission

            plan = load_mission(_default_mission(), model, limits)
            path = np.array([plan.sample(float(t)).pose[:3]
                             for t in np.linspace(0.0, plan.duration, 200)])
            written = bench_capacity.write_results(
                report, Path(args.write), 'hct-rov ' + ' '.join(sys.argv[1:]), load, path)
            print('wrote ' + ', '.join(map(str, written)), file=sys.stderr)
        printable = {k: v for k, v in report.items() if k != 'map'}
        print(json.dumps(printable) if args.json else bench_capacity.format_table(report))
        return 0
    if args.target == 'graph':
        from hct_rov_control.benchmarks import graph
        from hct_rov_control.model import default_config_path
        from hct_rov_control.rosenv import REPO

        if not (args.duration > 0 and 1.0 <= args.rate <= 1000.0):
            raise CliError(f'--duration {args.duration:g} / --rate {args.rate:g}: expected a '
                           'duration > 0 s and a rate in [1, 1000] Hz')
        config = (args.config or default_config_path()).resolve()
        report = graph.run(config, default_config_path().parent / 'missions' / 'paper.yaml',
                           int(os.environ.get('ROS_DOMAIN_ID', '0')),
                           REPO / 'build' / 'bench_graph', args.duration, args.rate,
                           callbacks=args.callbacks)
        print(json.dumps(report) if args.json else graph.format_table(report))
        return 0
    if args.target == 'wall-clock':
        from hct_rov_control.benchmarks import wall_clock
        from hct_rov_control.rosenv import REPO

        if not (1 <= args.runs <= 100 and 0 <= args.hogs <= 64):
            raise CliError(f'--runs {args.runs} / --hogs {args.hogs}: expected 1 to 100 runs '
                           'and 0 to 64 hogs')
        report = wall_clock.run(REPO / 'build' / 'bench_wall_clock', args.runs, args.hogs,
                                args.config)
        print(json.dumps(report) if args.json else wall_clock.format_table(report))
        return 0
    # scenario: the in-process loop against real time, the compiled simulator against Python.
    from hct_rov_control.model import default_config_path, read_parameters_file
    from hct_rov_sim import loop_benchmark

    params = read_parameters_file(args.config or default_config_path())
    report = loop_benchmark.run(model, params,
                                default_config_path().parent / 'missions' / 'paper.yaml')
    print(json.dumps(report) if args.json else loop_benchmark.format_table(report))
    return 0


# --------------------------------------------------------------------------------------------
# capacity and check-mission


def _capacity_inputs(args: argparse.Namespace):
    from hct_rov_control.model import default_config_path, model_from_parameters, read_parameters_file
    from hct_rov_control.trajectory import Limits

    params = read_parameters_file(args.config or default_config_path(), 'trajectory_node')
    return params, model_from_parameters(params), Limits.from_parameters(params)


def _margin(args: argparse.Namespace, params: dict[str, Any]) -> list[float]:
    """--margin, else the config's capacity.margin, else none."""
    from hct_rov_control.capacity import margin_box

    value = args.margin if args.margin is not None else params.get('capacity.margin', [0.0] * 6)
    try:
        return margin_box(value).tolist()
    except HctRovError as exc:
        raise CliError(f'--margin: {exc}') from None


def _jobs(value: int) -> int:
    if value < 1:
        raise CliError(f'--jobs: expected a count >= 1, got {value}')
    return value


def cmd_capacity(args: argparse.Namespace) -> int:
    import numpy as np

    from hct_rov_control.capacity import Capacity, check_actuators, fault_cases

    params, model, limits = _capacity_inputs(args)
    disabled = check_actuators(model, args.fault, '--fault')
    margin = _margin(args, params)
    if (args.pose is None) == (args.grid is None):
        raise CliError('expected --pose X Y Z ROLL PITCH YAW or --grid STEP (one of them)')
    if args.pose is not None:
        if args.faults is not None:
            raise CliError('--faults: only with --grid (--pose gives the cases of --fault)')
        kg = 0.0 if args.payload is None else args.payload
        cases = fault_cases(model, 'none', disabled)
        result = Capacity(model, cases, margin).at_pose(args.pose, kg)[0]
        report = {'pose': list(args.pose), 'payload_kg': kg, 'margin_box': margin,
                  **result.to_json()}
        if args.json:
            print(json.dumps(report))
        else:
            held = ('nothing' if result.max_payload_kg is None else
                    f'{result.min_payload_kg:.1f} .. {result.max_payload_kg:.1f} kg')
            print(f'case {result.case.name}: holds {held} in water at the gripper '
                  f'({result.method})')
            print(f'capacity margin at {kg:g} kg: {result.margin:.1f} N (N m)')
            print('limiting: ' + (', '.join(f'{x.name} at {x.bound} ({x.value:g} N)'
                                            for x in result.limiting) or 'none'))
        return 0
    from hct_rov_control import capacity_map
    from hct_rov_control.trajectory import load_mission

    if not (math.isfinite(args.grid) and 0.005 <= args.grid <= 1.0):
        raise CliError(f'--grid: expected a step in [0.005, 1] m, got {args.grid}')
    if args.out is None:
        raise CliError('--out: required with --grid')
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f'--out: {out} exists and is not a directory')
    yaw = float(model.home[5]) if args.yaw is None else args.yaw
    cases = fault_cases(model, args.faults or 'single', disabled)
    cmap = capacity_map.compute(Capacity(model, cases, margin), limits.workspace_min,
                                limits.workspace_max, args.grid, [0.0, 0.0, yaw],
                                _jobs(args.jobs))
    mission_path = Path(args.mission or _default_mission())
    plan = load_mission(mission_path, model, limits)
    path = np.array([plan.sample(float(t)).pose[:3]
                     for t in np.linspace(0.0, plan.duration, 200)])
    written = capacity_map.write(cmap, out, path, 250.0 if args.payload is None else args.payload,
                                 {'margin_box': margin, 'mission': str(mission_path),
                                  'disabled': list(disabled), 'jobs': args.jobs})
    print((out / 'capacity.md').read_text())
    print(f'{cmap.max_payload_kg.size} evaluations ({len(cases)} cases x '
          f'{cmap.max_payload_kg[0].size} poses) in {cmap.seconds:.1f} s with {args.jobs} '
          f'thread(s); wrote ' + ', '.join(str(p) for p in written), file=sys.stderr)
    return 0


def _default_mission() -> Path:
    from hct_rov_control.model import default_config_path

    return default_config_path().parent / 'missions' / 'paper.yaml'


def cmd_check_mission(args: argparse.Namespace) -> int:
    from hct_rov_control.capacity import check_actuators
    from hct_rov_control.preflight import check_plan
    from hct_rov_control.trajectory import load_mission

    params, model, limits = _capacity_inputs(args)
    disabled = check_actuators(model, args.fault, '--fault')
    if args.payload is not None and not (math.isfinite(args.payload) and args.payload >= 0):
        raise CliError(f'--payload: expected a mass in water >= 0 [kg], got {args.payload}')
    if not Path(args.mission).is_file():
        raise CliError(f'MISSION: no such file: {args.mission}')
    plan = load_mission(args.mission, model, limits)
    tolerant = args.fault_tolerance or bool(params.get('mission.require_fault_tolerance', False))
    report = check_plan(model, plan, disabled, _margin(args, params), tolerant, args.payload)
    reason = report.reason(tolerant)
    if args.json:
        print(json.dumps({'mission': str(args.mission), 'reason': reason or None,
                          **report.to_json()}))
    else:
        kg = f'{report.assumed_kg:g} kg' if report.payload_known and args.payload is not None \
            else ('the plan\'s payload' if report.payload_known else
                  f'an unknown payload (checked at {report.assumed_kg:g} kg)')
        print(f'{args.mission} with {kg}, {report.samples} samples, actuators lost: '
              f'{", ".join(report.disabled) or "none"}')
        if reason:
            print(f'REFUSED: {reason}')
        else:
            print(f'feasible: the least spare payload is {report.min_spare_kg:.1f} kg at '
                  f't = {report.min_spare_t:.1f} s')
        if report.fault_tolerant is not None:
            print('fault-tolerant: ' + ('yes' if report.fault_tolerant else 'no, ' + '; '.join(
                f'{s.case.name} at t = {s.t:.1f} s' for s in report.fault_shortfalls)))
    ok = report.feasible and (report.fault_tolerant is not False or not tolerant)
    return 0 if ok else 1


# --------------------------------------------------------------------------------------------
# demo (the README's main job)


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the paper's HCT-ROV 250 kg mission through the whole node graph on the
    mock hardware, recorded, plotted and summarised, next to the same mission offline."""
    out = Path(args.out)
    if (out / 'ros' / 'bag').exists():
        raise CliError(f'--out: {out / "ros" / "bag"} exists; rosbag2 will not overwrite a bag '
                       f'(remove {out} or pass another --out)')
    from hct_rov_control.trajectory import mission_payload
    from hct_rov_sim.concurrent_runs import run_concurrently

    if args.mission is None:
        kg: float | str = 250.0
        what = ('HCT-ROV, 250 kg, the paper\'s mission (home -> 1 m deeper in 40 s, grasp, home '
                'by 80 s)')
    else:  # the file's own object (scenario --payload overrides it; the demo does not)
        kg = mission_payload(args.mission)
        what = (f'HCT-ROV (hct mode), {args.mission} with its payload_kg '
                f'({kg if isinstance(kg, str) else f"{kg:g} kg"})')
    print(f'{what}: every node as its own process on the mock hardware, in simulated time, '
          'recorded; beside it, the same mission in the in-process loop, for comparison ...',
          flush=True)
    ros, offline = run_concurrently(
        [partial(_fly_task, args, 'hct', kg, out / where, where == 'ros', 'kinetostatic')
         for where in ('ros', 'offline')],
        min(2, os.cpu_count() or 1), int(os.environ.get('ROS_DOMAIN_ID', '0')))
    for label, s in (('ROS graph', ros), ('offline', offline)):
        print(f"\n{label}: success {s['success']}"
              + ('' if s['success'] else f" ({s['failure_reason']})"))
        print(f"  position error {s['rms_position_error_m'] * 1e3:.1f} mm RMS, "
              f"{s['max_position_error_m'] * 1e3:.1f} mm max; estimate off by "
              f"{s.get('estimation_rms_position_error_m', 0.0) * 1e3:.2f} mm RMS")
        print(f"  peak thrust {s['max_abs_thrust_N']:.1f} N, peak tension "
              f"{s['max_tension_N']:.0f} N, {s['limit_violations']} limit violations; "
              f"{s['sim_time_s']:.0f} s simulated in {s['wall_time_s']:.0f} s")
        if s.get('thrust_step_rms_N') is not None:
            print(f"  thrust commands' step-to-step RMS before the grasp "
                  f"{s['thrust_step_rms_N']:.2f} N (sensor noise reaching the T200s)")
    from hct_rov_sim.replay import model_for, node_parameters, replay, write_replay_plots

    bag = Path(ros['bag'])
    params, _ = node_parameters(bag, None, {})
    again = replay(bag, model_for(params), params)
    write_replay_plots(again, out / 'replay' / 'plots', 'replay of the demo bag')
    again.write(out / 'replay')
    c = again.comparison
    print(f"\nreplay of the bag through the control core: {c['steps']} steps, commands "
          + ('identical to the recorded ones' if c['identical'] else
             f"differ from t = {c['first_difference_t']:.2f} s") +
          f" (largest difference {c['max_abs_difference']:.3g}; {out / 'replay'})")
    print(f"\nbag:        {ros['bag']}")
    print(f"summary:    {out / 'ros' / 'summary.json'}  (offline: {out / 'offline' / 'summary.json'})")
    print(f"timeseries: {out / 'ros' / 'timeseries.csv'}")
    print(f"plots:      {out / 'ros' / 'plots'}/ ({', '.join(Path(p).stem for p in ros['plots'])})")
    print(f"launch log: {out / 'ros' / 'launch.log'}")
    return 0 if ros['success'] else 1


# --------------------------------------------------------------------------------------------


def _configure_model(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--pose', type=finite_float, nargs=6, metavar=('X', 'Y', 'Z', 'ROLL', 'PITCH', 'YAW'),
                   help='vehicle pose [m, rad] (default: mission.home)')
    p.add_argument('--json', action='store_true', help='print one JSON object')


def _configure_allocate(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--pose', type=finite_float, nargs=6, metavar=('X', 'Y', 'Z', 'ROLL', 'PITCH', 'YAW'),
                   help='vehicle pose [m, rad]')
    p.add_argument('--wrench', type=finite_float, nargs=6, default=[0.0] * 6,
                   metavar=('FX', 'FY', 'FZ', 'MX', 'MY', 'MZ'),
                   help='wrench the actuators must apply, world axes, moment about the body '
                        'origin [N, N m] (default 0)')
    p.add_argument('--mode', choices=('hct', 'rov'), default='hct')
    p.add_argument('--payload', type=finite_float, default=0.0, metavar='KG',
                   help='also support a payload of this mass in water at the gripper [kg]')
    p.add_argument('--batch', type=existing_file, metavar='FILE.jsonl',
                   help='one {"pose", "wrench", "payload", "mode"} object per line ("-": stdin)')
    p.add_argument('--json', action='store_true', help='print one JSON object')


def _six(p: argparse.ArgumentParser, flag: str, dest: str, text: str, required: bool) -> None:
    p.add_argument(flag, dest=dest, type=finite_float, nargs=6, required=required,
                   metavar=('X', 'Y', 'Z', 'ROLL', 'PITCH', 'YAW'), help=text)


def _configure_plan(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    _six(p, '--from', 'start', 'start pose [m, rad]', True)
    _six(p, '--to', 'to', 'goal pose [m, rad]', True)
    p.add_argument('--duration', type=finite_float, help='segment duration [s] (default: the '
                   'shortest within the limits)')
    p.add_argument('--rate', type=finite_float, default=10.0, help='samples per second (10)')
    fmt = p.add_mutually_exclusive_group(required=True)
    fmt.add_argument('--csv', action='store_true', help='a header row, then one row per sample')
    fmt.add_argument('--json', action='store_true', help='one JSON object')


GOAL_AXES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')


def _configure_goal(p: argparse.ArgumentParser) -> None:
    # Six positionals rather than one of nargs=6: argparse before Python 3.12 cannot print the
    # help of a positional with a tuple metavar (ValueError).
    for axis in GOAL_AXES:
        p.add_argument(axis, type=finite_float, metavar=axis.upper(),
                       help=f'goal {axis} in the world frame [{"m" if len(axis) == 1 else "rad"}]')
    p.add_argument('--duration', type=finite_float, default=0.0,
                   help='move duration [s] (0: the shortest within the limits)')
    p.add_argument('--wait', action='store_true', help='use the MoveTo action, print progress, '
                   'exit 0 only on arrival')
    p.add_argument('--timeout', type=finite_float, default=300.0,
                   help='give up after this long [s] (300)')
    p.add_argument('--namespace', default='/hct_rov', help='graph namespace (/hct_rov)')
    p.add_argument('--frame-id', dest='frame_id', default='pool', help='goal frame (pool)')


def _configure_estimate(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--lengths', type=finite_float, nargs='+', help='encoders: paid-out lengths [m]')
    p.add_argument('--tensions', type=finite_float, nargs='+', help='load cells [N]')
    p.add_argument('--thrusts', type=finite_float, nargs='+', help='commanded thrusts [N]')
    p.add_argument('--payload', type=finite_float, default=0.0, metavar='KG',
                   help='mass in water at the gripper [kg]')
    p.add_argument('--imu-rpy', dest='imu_rpy', type=finite_float, nargs=3,
                   metavar=('ROLL', 'PITCH', 'YAW'), help='IMU orientation [rad]')
    p.add_argument('--depth', type=finite_float, help='height of the body origin [m]')
    _six(p, '--initial-pose', 'initial_pose', 'starting guess [m, rad] (default: mission.home)',
         False)
    p.add_argument('--batch', type=existing_file, metavar='FILE.jsonl',
                   help='one {"lengths", "tensions", "thrusts", "payload", "imu_rpy", "depth", '
                        '"initial_pose"} object per line ("-": stdin); each warm-starts the next')
    p.add_argument('--json', action='store_true', help='print one JSON object')


def _configure_scenario(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--mode', choices=('rov', 'hct'), required=True)
    p.add_argument('--payload', type=payload_value, required=True, metavar='KG',
                   help='mass in water of the object attached at the goal, as the plan has it '
                        '[kg], or "unknown" (the plan carries none; the suite weighs it)')
    p.add_argument('--truth', action='append', default=[], metavar='KEY=VALUE',
                   help='make the simulated world differ from the model (repeatable; VALUE a '
                        'YAML scalar or flow list): payload_kg, mass, displaced_mass, com, cob, '
                        'thruster_efficiency, load_cell_bias, load_cell_scale, encoder_offset, '
                        'cable_axial_stiffness, anchor_offsets, attachment_offsets, '
                        'disturbance, current, '
                        'wave_amplitude; e.g. --truth payload_kg=200 --truth '
                        'disturbance=[4,-3,-15,0,0,1.5]')
    p.add_argument('--mission', type=existing_file, help='mission file (default: config/missions/paper.yaml)')
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument('--offline', action='store_true',
                       help='the in-process loop: planner, control law, allocator and plant, no ROS')
    where.add_argument('--through-ros', action='store_true',
                       help='every node as its own process on the mock hardware, in simulated '
                            'time; also records the bag into OUT/bag')
    p.add_argument('--real-time', action='store_true',
                   help='with --through-ros: wall-clock time, no lockstep, as at the pool: '
                        'the chain event-driven (an estimate per winch sample, a command per '
                        'estimate; docs/timing.md), the same outputs')
    p.add_argument('--out', type=output_dir, required=True, help='output directory')
    p.add_argument('--estimator', choices=('ground_truth', 'kinetostatic', 'kinetostatic_no_imu'),
                   default='ground_truth',
                   help='what the control law sees: the true state (default, fastest; through '
                        'ROS the mock hardware publishes it in place of estimator_node), or the '
                        'forward-kinetostatics estimate from the noisy sensors, with or without '
                        'the IMU and depth sensor (without: --offline only)')
    p.add_argument('--allow-failure', action='store_true',
                   help='exit 0 even when the scenario fails (rov with 250 kg does)')
    p.add_argument('--fault', action='append', default=[], metavar='KIND:INDEX@TIME_S',
                   help='inject a fault (repeatable): KIND thruster, cable, slack (the winch '
                        'slips), encoder, load_cell, imu or drop (the object falls off the '
                        'gripper); INDEX 1-based; TIME_S from the mission start, e.g. cable:2@60')


def _configure_launch(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--namespace', default='/hct_rov', help='graph namespace (/hct_rov)')
    p.add_argument('--mission', type=existing_file, help='mission file for trajectory_node to fly')
    p.add_argument('--use-sim-time', action='store_true', help='nodes follow /clock')
    p.add_argument('--network', action='store_true',
                   help='discover beyond this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET)')
    p.add_argument('--no-mock-hardware', action='store_true',
                   help='leave out mock_hardware_node: real winch and ESC drivers run instead')
    p.add_argument('--respawn', type=int, default=3, help='restarts per crashed node (3)')
    p.add_argument('--compose', action='store_true',
                   help='estimator, allocator and trajectory nodes in one process '
                        '(control_container): a fraction of the CPU and latency')
    p.add_argument('--duration', type=positive_seconds, help='stop after this long [s]')
    p.add_argument('--record', type=output_dir, metavar='DIR',
                   help='also record every topic into this rosbag2 MCAP bag')


def _configure_record(p: argparse.ArgumentParser) -> None:
    p.add_argument('--out', type=output_dir, required=True,
                   help='bag directory to create (rosbag2, MCAP)')
    p.add_argument('--recover', type=existing_dir, metavar='DAMAGED',
                   help='instead of recording: rebuild a complete bag at --out from the bag '
                        'DAMAGED whose recorder died before closing it')
    p.add_argument('topics', nargs='*', metavar='TOPIC', help='topics to record (default: all)')


def _configure_paper(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--mission', type=existing_file, help='mission file (default: config/missions/paper.yaml)')
    p.add_argument('--through-ros', action='store_true',
                   help='through the ROS graph on the mock hardware (a bag per scenario)')
    p.add_argument('--out', type=output_dir, required=True, help='output directory')
    p.add_argument('--jobs', type=int, default=min(4, os.cpu_count() or 1),
                   help='scenarios flown at once, each graph in a ROS domain of its own '
                        '(default: the CPU count, at most 4)')


def _configure_bench(p: argparse.ArgumentParser) -> None:
    p.add_argument('target', choices=('allocation', 'estimation', 'scenario', 'graph', 'capacity',
                                      'wall-clock'),
                   help='allocation: the QP against the alternatives; estimation: ours against '
                        'scipy least_squares; scenario: the in-process loop against real time, '
                        'with the compiled simulator and its Python specification; graph: the '
                        'node graph in wall-clock time against an rclpy floor; capacity: '
                        'hyperplane shifting against the LP, and the 5 cm map x 13 cases; '
                        'wall-clock: the paper\'s HCT 250 kg mission through the graph in '
                        'wall-clock time, quiet and with CPU hogs, against its lockstep run')
    _add_config(p)
    p.add_argument('--problems', type=int, default=None,
                   help='problem count (allocation 10000, estimation 200, capacity 200 poses '
                        'for the LP)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--duration', type=positive_seconds, default=20.0,
                   help='graph: seconds measured per run (floor, burst floor, suite twice)')
    p.add_argument('--rate', type=float, default=100.0,
                   help='graph: the sensors\' and the control side\'s rate [Hz]')
    p.add_argument('--write', default=None, metavar='DIR',
                   help='capacity: also write DIR/capacity.md (with its provenance) and '
                        'DIR/capacity.png, e.g. docs/results')
    p.add_argument('--runs', type=int, default=3,
                   help='wall-clock: runs per condition (quiet, and with the hogs)')
    p.add_argument('--hogs', type=int, default=2,
                   help='wall-clock: CPU-bound processes competing for the cores')
    p.add_argument('--callbacks', action='store_true',
                   help='graph: also the CPU of each callback of the event-driven suite\'s '
                        'processes (HCT_ROV_CALLBACK_CPU), and where the rest goes')


def _configure_replay(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', type=existing_dir, metavar='BAG',
                   help='rosbag2 bag directory (a `hct-rov launch '
                   '--record`, `scenario --through-ros` or `ros2 bag record` bag)')
    p.add_argument('--out', type=output_dir, required=True, help='output directory')
    p.add_argument('--config', type=existing_file, default=None,
                   help='ROS parameters file (default: the configuration the bag recorded, '
                        'else the bundled config/lirmm_pool.yaml)')
    p.add_argument('--set', action='append', default=[], metavar='[NODE:]KEY=VALUE',
                   help='change a parameter for the replay (repeatable; VALUE a YAML scalar or '
                        'flow list; NODE estimator_node or allocator_node, default both), e.g. '
                        'control.kp=4.0 or estimator_node:twist_cutoff=5.0')
    p.add_argument('--namespace', default='/hct_rov', help='graph namespace (/hct_rov)')
    p.add_argument('--tolerance', type=float, default=1e-9,
                   help='a command differing by more than this counts as different (1e-9)')


def _configure_robustness(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--mission', type=existing_file, help='mission file (default: config/missions/paper.yaml)')
    p.add_argument('--out', type=output_dir, required=True, help='output directory')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 2,
                   help='cases run in parallel, offline and through the graph (each graph in a '
                        'ROS domain of its own; default: the CPU count)')
    p.add_argument('--case', action='append', default=[], metavar='NAME',
                   help='run only this case (repeatable); default: the whole matrix')
    p.add_argument('--through-ros', action='store_true',
                   help='also fly a subset (nominal, payload_unknown, trim_+2kg; or the '
                        '--case ones) through the node graph in lockstep, and check that it '
                        'gives the offline verdicts')
    p.add_argument('--monte-carlo', type=int, metavar='N',
                   help='fly N seeded random worlds within the documented ranges '
                        '(docs/faults.md) instead of the named cases; --case K flies world K '
                        'alone')
    p.add_argument('--rigs', type=int, metavar='N',
                   help='fly N seeded random rigs that differ from the model by a survey\'s '
                        'errors alone (anchors, attachments, drum zeros, load cells; '
                        'hct_rov_sim/monte_carlo.py, SURVEY), uncalibrated, on the plan\'s '
                        'payload; --case K flies rig K alone')
    p.add_argument('--seed', type=int, default=1, help='the Monte Carlo seed (default 1)')
    p.add_argument('--address', help='the Dask scheduler to run on (tcp://host:8786); '
                                     'default: local worker processes')
    p.add_argument('--write', metavar='DIR', help='with --monte-carlo or --rigs: also write '
                                                  'monte_carlo.md (uncalibrated.md), with its '
                                                  'provenance, into DIR (docs/results)')


def _sweep_inputs(args: argparse.Namespace) -> tuple[Path, Path]:
    from hct_rov_control.model import default_config_path

    if args.jobs < 1:
        raise CliError(f'--jobs: expected a count >= 1, got {args.jobs}')
    config = Path(args.config or default_config_path())
    mission = Path(args.mission or default_config_path().parent / 'missions' / 'paper.yaml')
    return config.resolve(), mission.resolve()


def _print_progress(row: dict, done: int, total: int) -> None:
    verdict = 'ok' if row.get('passed', row.get('success')) else 'FAILED'
    print(f'[{done}/{total}] {row["key"]}: {row["final_state"]} ({verdict})', file=sys.stderr)


def cmd_monte_carlo(args: argparse.Namespace) -> int:
    from hct_rov_control.provenance import header
    from hct_rov_sim import monte_carlo
    from hct_rov_sim.sweep import run_sweep, throughput

    rigs = args.rigs is not None
    flag, count = ('--rigs', args.rigs) if rigs else ('--monte-carlo', args.monte_carlo)
    if count < 1:
        raise CliError(f'{flag}: expected a count >= 1, got {count}')
    config, mission = _sweep_inputs(args)
    cases = None
    what = 'rig' if rigs else 'world'
    if args.case:
        try:
            cases = [int(c) for c in args.case]
        except ValueError:
            raise CliError(f'--case: with {flag}, {what} numbers 0..{count - 1}, got '
                           f'{args.case}') from None
        bad = [c for c in cases if not 0 <= c < count]
        if bad:
            raise CliError(f'--case: {what} {bad[0]} is not in 0..{count - 1}')
    out = Path(args.out)
    load = list(os.getloadavg())
    stats: dict = {}
    rows = run_sweep(monte_carlo.fly_task,
                     monte_carlo.tasks(args.seed, count, config, mission, cases, rigs=rigs),
                     out, args.jobs, args.address, _print_progress, stats)
    provenance = header('hct-rov robustness ' + ' '.join(sys.argv[2:]), load) + \
        throughput(stats) + '\n'
    if rigs:
        passed = monte_carlo.write_rigs(rows, out, args.seed, provenance)
        if args.write:
            monte_carlo.write_rigs(rows, Path(args.write), args.seed, provenance,
                                   with_json=False)
        print((out / 'uncalibrated.md').read_text())
        return 0 if passed == sum(not r.get('baseline') for r in rows) else 1
    summary = monte_carlo.write(rows, out, args.seed, provenance)
    if args.write:
        monte_carlo.write(rows, Path(args.write), args.seed, provenance, with_json=False)
    print((out / 'monte_carlo.md').read_text())
    return 0 if summary['successes'] == summary['worlds'] else 1


def cmd_robustness(args: argparse.Namespace) -> int:
    from hct_rov_sim.robustness import CASES, case_named, run_matrix

    if args.monte_carlo is not None and args.rigs is not None:
        raise CliError('--rigs: not with --monte-carlo (one sweep at a time)')
    if args.monte_carlo is not None or args.rigs is not None:
        return cmd_monte_carlo(args)
    if args.write:
        raise CliError(f'--write: only with --monte-carlo or --rigs (got --write {args.write})')
    config, mission = _sweep_inputs(args)
    cases = [case_named(n) for n in args.case] if args.case else list(CASES)
    out = Path(args.out)
    rows = run_matrix(config, mission, out, args.jobs, cases)
    print((out / 'robustness.md').read_text())
    ok = all(r['passed'] for r in rows)
    if args.through_ros:
        from hct_rov_sim.robustness import THROUGH_ROS, run_through_ros_subset

        subset = [c for c in cases if c.name in THROUGH_ROS] if not args.case else cases
        offline = {r['case']: r for r in rows}
        ros = run_through_ros_subset(config, mission, out / 'ros', subset,
                                     int(os.environ.get('ROS_DOMAIN_ID', '0')), args.jobs)
        print((out / 'ros' / 'robustness.md').read_text())
        for r in ros:
            same = r['passed'] == offline[r['case']]['passed']
            print(f"{r['case']}: offline {'passed' if offline[r['case']]['passed'] else 'FAILED'}, "
                  f"through ROS {'passed' if r['passed'] else 'FAILED'}"
                  + ('' if same else '  <- verdicts differ'))
            ok &= r['passed'] and same
    print(f'wrote {out / "robustness.md"}, {out / "robustness.json"}, {out / "robustness.png"} '
          f'and a folder per case', file=sys.stderr)
    return 0 if ok else 1


def _configure_faults(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--mission', type=existing_file, help='mission file (default: config/missions/paper.yaml)')
    p.add_argument('--out', type=output_dir, required=True,
                   help='output directory (faults.json, faults.md, '
                                                'faults.png, and runs/ to resume from)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 2,
                   help='local worker processes (default: the CPU count)')
    p.add_argument('--address', help='the Dask scheduler to run on (tcp://host:8786); '
                                     'default: local worker processes')
    p.add_argument('--phase', action='append', default=[], help='only this phase (repeatable)')
    p.add_argument('--payload', action='append', default=[], type=payload_value,
                   help='only this payload (repeatable): 15, 250 or unknown')
    p.add_argument('--kind', action='append', default=[], metavar='KIND:INDEX',
                   help='only this fault (repeatable), e.g. cable:2')
    p.add_argument('--write', metavar='DIR', help='also write faults.md and faults.png, with '
                                                  'their provenance, into DIR (docs/results)')


def cmd_faults(args: argparse.Namespace) -> int:
    from hct_rov_control.model import model_from_parameters, read_parameters_file
    from hct_rov_control.provenance import header
    from hct_rov_control.trajectory import Limits, load_mission
    from hct_rov_sim import fault_matrix
    from hct_rov_sim.sweep import run_sweep, throughput

    config, mission = _sweep_inputs(args)
    params = read_parameters_file(config)
    model = model_from_parameters(params)
    plan = load_mission(mission, model, Limits.from_parameters(params))
    bad = [p for p in args.phase if p not in fault_matrix.PHASES]
    if bad:
        raise CliError(f'--phase: {bad[0]!r} is not one of {", ".join(fault_matrix.PHASES)}')
    kinds = fault_matrix.fault_kinds(model)
    bad = [k for k in args.kind if k not in kinds]
    if bad:
        raise CliError(f'--kind: {bad[0]!r} is not one of {", ".join(kinds)}')
    try:
        tasks = fault_matrix.tasks(model, plan, config, mission,
                                   args.phase or fault_matrix.PHASES,
                                   args.payload or fault_matrix.PAYLOADS, args.kind or None)
    except ValueError as exc:
        raise CliError(f'--mission: {exc}') from None
    out = Path(args.out)
    load = list(os.getloadavg())
    stats: dict = {}
    rows = run_sweep(fault_matrix.fly_task, tasks, out, args.jobs, args.address,
                     _print_progress, stats)
    provenance = header('hct-rov faults ' + ' '.join(sys.argv[2:]), load) + \
        throughput(stats) + '\n'
    fault_matrix.write(rows, out, provenance)
    if args.write:
        fault_matrix.write(rows, Path(args.write), provenance, with_json=False)
    print((out / 'faults.md').read_text())
    return 0 if all(r['passed'] for r in rows) else 1


def cmd_results(args: argparse.Namespace) -> int:
    """Every measured result of docs/results/ (or those --only names), each written by the
    command that measures it with its provenance."""
    from hct_rov_sim import results

    failed = results.run(args.only, Path(args.dir), Path(args.out), args.jobs, os.environ,
                         say=lambda text: print(text, flush=True))
    if failed:
        print(f'failed, nothing written for them: {", ".join(failed)}', file=sys.stderr)
    return 1 if failed else 0


def _configure_results(p: argparse.ArgumentParser) -> None:
    from hct_rov_sim.results import NAMES

    p.add_argument('--only', action='append', default=[], choices=NAMES, metavar='NAME',
                   help='only this result (repeatable): ' + ', '.join(NAMES))
    p.add_argument('--dir', default='docs/results', help='where the results go (docs/results)')
    p.add_argument('--out', type=output_dir, default=Path('out/results'),
                   help='the runs\' own outputs (bags, per-run folders; out/results)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 2,
                   help='worker processes of the sweeps (default: the CPU count)')


def cmd_check_driver(args: argparse.Namespace) -> int:
    from hct_rov_control.model import load_model
    from hct_rov_control.nodes.driver_check import check_driver

    return check_driver(load_model(args.config), args.namespace, args.duration, args.force)


def _configure_check_driver(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--namespace', default='/hct_rov', help='the driver\'s namespace (/hct_rov)')
    p.add_argument('--duration', type=positive_seconds, default=2.0,
                   help='how long to listen to the driver\'s start-up state before '
                        'commanding it [s] (2); the whole check takes about 10 s more')
    p.add_argument('--force', action='store_true',
                   help='command the driver even while another node (a suite) commands it: '
                        'without it the check refuses to run beside one (exit 3)')


def _configure_capacity(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--pose', type=finite_float, nargs=6, metavar=('X', 'Y', 'Z', 'ROLL', 'PITCH', 'YAW'),
                   help='one pose [m, rad]: its capacity, margin and limiting actuators')
    p.add_argument('--payload', type=finite_float, default=None, metavar='KG',
                   help='--pose: the payload whose capacity margin is given [kg] (0); --grid: '
                        'the payload of the fault-tolerant heat map (250)')
    p.add_argument('--fault', action='append', default=[], metavar='NAME',
                   help='an actuator lost (repeatable): a cable or thruster name of the model, '
                        'e.g. cable2 or t5')
    p.add_argument('--margin', type=finite_float, nargs=6, default=None,
                   metavar=('FX', 'FY', 'FZ', 'MX', 'MY', 'MZ'),
                   help='disturbance box half widths [N, N m], every corner of which must be '
                        'held too (default: the config\'s capacity.margin)')
    p.add_argument('--json', action='store_true', help='--pose: print one JSON object')
    p.add_argument('--grid', type=finite_float, default=None, metavar='STEP',
                   help='map the workspace box (workspace.min/max) at this step [m]')
    p.add_argument('--out', type=output_dir, default=None, help='--grid: output directory')
    p.add_argument('--yaw', type=finite_float, default=None,
                   help='--grid: the fixed yaw [rad] (default: mission.home\'s); roll = pitch = 0')
    p.add_argument('--faults', choices=('none', 'single', 'pairs'), default=None,
                   help='--grid: the fault cases beside nominal (default single: each actuator '
                        'lost alone; pairs: also each pair)')
    p.add_argument('--mission', type=existing_file, default=None,
                   help='--grid: the mission whose path the heat maps draw (default: the paper\'s)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                   help='--grid: threads (default: the CPU count)')


def _configure_check_mission(p: argparse.ArgumentParser) -> None:
    p.add_argument('mission', metavar='MISSION', help='mission file (config/missions/*.yaml)')
    _add_config(p)
    p.add_argument('--payload', type=finite_float, default=None, metavar='KG',
                   help='the mass in water to check at the plan\'s attach events [kg] '
                        '(default: the mission\'s payload_kg; an unknown one is checked at 0)')
    p.add_argument('--fault', action='append', default=[], metavar='NAME',
                   help='an actuator declared failed (repeatable): cable2, t5, ...')
    p.add_argument('--margin', type=finite_float, nargs=6, default=None,
                   metavar=('FX', 'FY', 'FZ', 'MX', 'MY', 'MZ'),
                   help='disturbance box half widths [N, N m] (default: capacity.margin)')
    p.add_argument('--fault-tolerance', action='store_true',
                   help='also require every single actuator loss to leave the plan flyable '
                        '(default: the config\'s mission.require_fault_tolerance)')
    p.add_argument('--json', action='store_true', help='print one JSON object')


def cmd_parameters(args: argparse.Namespace) -> int:
    """Build each node on the shipped config, in a ROS domain of its own, and write or check
    hct_rov_control/parameters.json and docs/parameters.md."""
    import subprocess

    from hct_rov_control import parameter_schema
    from hct_rov_control.model import default_config_path
    from hct_rov_control.nodes import parameter_table
    from hct_rov_control.rosenv import fresh_domain_id, release_domain_id, ros_environment

    domain = fresh_domain_id()
    try:
        proc = subprocess.run(
            [sys.executable, '-m', 'hct_rov_control.nodes.parameter_table',
             str(default_config_path())], env=ros_environment(domain), capture_output=True,
            text=True, timeout=300)
    finally:
        release_domain_id(domain)
    if proc.returncode != 0:
        raise CliError('building the nodes failed: ' + proc.stderr.strip()[-2000:])
    table = json.loads(proc.stdout.strip().splitlines()[-1])
    files = {parameter_schema.TABLE:
             json.dumps(parameter_table.known(table), indent=1) + '\n',
             Path(args.docs): parameter_table.markdown(table)}
    stale = [str(path) for path, text in files.items()
             if not path.is_file() or path.read_text() != text]
    if args.write:
        for path, text in files.items():
            path.write_text(text)
        print('wrote ' + ', '.join(str(p) for p in files))
        return 0
    if stale:
        print('out of date (run hct-rov parameters --write): ' + ', '.join(stale),
              file=sys.stderr)
        return 1
    print(f'{sum(len(v) for v in table.values())} parameters of {len(table)} nodes: '
          'the committed table and docs are up to date')
    return 0


def _configure_parameters(p: argparse.ArgumentParser) -> None:
    p.add_argument('--write', action='store_true',
                   help='write hct_rov_control/parameters.json and the docs page (default: '
                        'check them, exit 1 when out of date)')
    p.add_argument('--docs', default=str(Path(__file__).resolve().parents[1] / 'docs' /
                                         'parameters.md'),
                   help='the generated docs page (default: docs/parameters.md)')


def _configure_urdf(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--out', type=output_file, help='write it to this file (default: print it)')


def cmd_urdf(args: argparse.Namespace) -> int:
    from hct_rov_control.model import load_model
    from hct_rov_control.urdf import urdf

    text = urdf(load_model(args.config))
    if args.out is None:
        print(text, end='')
        return 0
    args.out.write_text(text)
    print(f'wrote {args.out}', file=sys.stderr)
    return 0


def calibration_items(text: str) -> tuple[str, ...]:
    """--what: a comma-separated subset of anchors, attachments, encoders, load_cells."""
    from hct_rov_control.calibration import WHAT

    items = tuple(dict.fromkeys(t.strip() for t in text.split(',') if t.strip()))
    unknown = [t for t in items if t not in WHAT]
    if unknown or not items:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a comma-separated subset of '
                                         f'{",".join(WHAT)}')
    return items


def _configure_calibrate(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', type=existing_dir, nargs='?', help='a rosbag2 of a flight (the '
                   'calibration mission\'s: config/missions/calibration.yaml)')
    p.add_argument('--out', type=Path, required=True,
                   help='the calibrated parameters file to write (the input\'s, but for the '
                        'identified values); its report goes beside it as OUT.md. With '
                        '--fly: the output directory')
    _add_config(p)
    p.add_argument('--what', type=calibration_items, default=None,
                   help='what to identify (default: anchors,attachments,encoders,load_cells)')
    p.add_argument('--namespace', default='/hct_rov', help='the topics\' namespace in the bag')
    p.add_argument('--fly', action='store_true',
                   help='in simulation, the whole recipe: a rig off its model by a survey\'s '
                        'errors (--seed), its calibration flight through the ROS graph, the '
                        'calibration, and the 250 kg paper mission before and after')
    p.add_argument('--seed', type=int, default=7, help='with --fly: the rig\'s seed')
    p.add_argument('--mission', type=existing_file, default=None,
                   help='with --fly: the calibration flight (default: '
                        'config/missions/calibration.yaml)')


def _fly_recipe(args: argparse.Namespace) -> int:
    from hct_rov_control.rosenv import fresh_domain_id, release_domain_id, ros_environment
    from hct_rov_sim import calibration_flight

    if args.bag is not None or args.config is not None or args.what is not None:
        raise CliError('--fly: takes no BAG, --config or --what (it flies the bundled rig)')
    if args.out.exists() and not args.out.is_dir():
        raise CliError(f'--out: {args.out} is a file; with --fly, an output directory')
    domain = fresh_domain_id()
    try:
        result = calibration_flight.recipe(args.seed, args.out, ros_environment(domain),
                                           args.mission or calibration_flight.MISSION)
    except calibration_flight.RecipeError as exc:
        raise CliError(str(exc)) from None
    finally:
        release_domain_id(domain)
    text = calibration_flight.markdown(result)
    (args.out / 'recipe.md').write_text(text)
    print(text, end='')
    print(f'wrote {args.out}/recipe.md, calibrated.yaml and calibrated.md', file=sys.stderr)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from hct_rov_control.calibrated_config import with_calibration
    from hct_rov_control.calibration import WHAT, Sigmas, calibrate, report
    from hct_rov_control.estimation import EstimatorSettings
    from hct_rov_control.flight_samples import samples_from_bag
    from hct_rov_control.model import (default_config_path, load_model, model_from_parameters,
                                       parse_parameters, read_parameters_file)

    if args.fly:
        return _fly_recipe(args)
    if args.bag is None:
        raise CliError('BAG: a bag of the flight to calibrate from (or --fly)')
    if args.seed != 7 or args.mission is not None:
        raise CliError('--seed and --mission go with --fly')
    try:
        output_file(str(args.out))
    except argparse.ArgumentTypeError as exc:
        raise CliError(f'--out: {exc}') from None
    config = args.config or default_config_path()
    model = load_model(config)
    settings = EstimatorSettings.from_parameters(read_parameters_file(config, 'estimator_node'))
    # (The encoders' own noise: the geometry's error is what is identified.)
    sigmas = Sigmas(encoder=settings.encoder_sigma, imu=settings.imu_sigma,
                    depth=settings.depth_sigma, load_cell=settings.load_cell_sigma,
                    thrust=settings.thrust_sigma, slack_tension=settings.slack_tension,
                    axial_stiffness=settings.axial_stiffness)
    samples = samples_from_bag(args.bag, model, args.namespace)
    result = calibrate(model, samples, args.what or WHAT, sigmas)
    text = with_calibration(Path(config).read_text(), result, model.cables.names,
                            str(args.bag))
    model_from_parameters(parse_parameters(text, path=args.out))  # loads as the input did
    args.out.write_text(text)
    said = report(result, model, str(args.bag))
    report_path = args.out.with_suffix('.md')
    report_path.write_text(said)
    print(said, end='')
    print(f'wrote {args.out} and {report_path}', file=sys.stderr)
    return 0


def _configure_demo(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--mission', type=existing_file,
                   help='mission file, flown in hct mode with its own payload_kg (default: '
                        'config/missions/paper.yaml with 250 kg, the paper\'s heavy lift)')
    p.add_argument('--out', type=output_dir, default=Path('out/demo'),
                   help='output directory (default: out/demo)')


#: name -> (help, add the arguments, run).
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None],
                          Callable[[argparse.Namespace], int]]] = {
    'model': ('cable lengths, unit vectors, W_c and W_t at a pose', _configure_model, cmd_model),
    'allocate': ('split a wrench between cable tensions and thruster forces (QP)',
                 _configure_allocate, cmd_allocate),
    'plan': ('sample a quintic plan offline (CSV or JSON)', _configure_plan, cmd_plan),
    'goal': ('send a goal pose to the running graph', _configure_goal, cmd_goal),
    'estimate': ('the pose from encoders and load cells (forward kinetostatics)',
                 _configure_estimate, cmd_estimate),
    'scenario': ('fly a mission and write timeseries.csv, summary.json and plots',
                 _configure_scenario, cmd_scenario),
    'launch': ('every node as its own process, with respawn and clean Ctrl-C',
               _configure_launch, cmd_launch),
    'record': ('record topics into a rosbag2 MCAP bag (Ctrl-C closes it)', _configure_record,
               cmd_record),
    'paper': ('the paper\'s four scenarios and comparison.md/json', _configure_paper, cmd_paper),
    'replay': ('feed a bag\'s recorded inputs through the control core again and compare the '
               'commands (tune gains offline on pool data)', _configure_replay, cmd_replay),
    'robustness': ('the mission in worlds unlike the model (payload, trim, thrusters, '
                   'sensors, survey): a table of verdicts', _configure_robustness,
                   cmd_robustness),
    'faults': ('every fault at every phase of the mission, each run against the outcome the '
               'capacity model predicts: faults.md, faults.json, faults.png', _configure_faults,
               cmd_faults),
    'check-driver': ('check a live winch/ESC driver (the mock, or yours) against the '
                     'real-hardware contract: a pass/fail table', _configure_check_driver,
                     cmd_check_driver),
    'capacity': ('the payload the actuators hold at a pose, or a map of the workspace per '
                 'fault case (hyperplane shifting, checked by an LP)', _configure_capacity,
                 cmd_capacity),
    'check-mission': ('pre-flight check of a mission against the capacity model (the plan\'s '
                      'accelerations, its payload, lost actuators, a disturbance margin)',
                      _configure_check_mission, cmd_check_mission),
    'results': ('every measured result of docs/results/, each written by its command with '
                'its provenance (an hour and more on 2 cores; --only NAME for one)',
                _configure_results, cmd_results),
    'bench': ('benchmarks against the alternatives, measured in the same run',
              _configure_bench, cmd_bench),
    'parameters': ('every node\'s parameters, read from the nodes themselves: check or '
                   'write the committed table and docs/parameters.md', _configure_parameters,
                   cmd_parameters),
    'calibrate': ('identify the anchors, attachments, encoder offsets and load cells from a '
                  'recorded flight, and write the calibrated parameters file',
                  _configure_calibrate, cmd_calibrate),
    'urdf': ('the vehicle as a URDF, from the model (what robot_description carries)',
             _configure_urdf, cmd_urdf),
    'demo': ('the main job: the paper\'s HCT 250 kg mission through the ROS graph, with a bag, '
             'plots and a summary',
             _configure_demo, cmd_demo),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hct-rov', description='Hybrid cable-thruster ROV suite (ROS 2 Jazzy).')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, (help_text, configure, run) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        configure(p)
        p.set_defaults(run=run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except HctRovError as exc:
        print(f'hct-rov {args.command}: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into `head` and the like: stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    sys.exit(main())

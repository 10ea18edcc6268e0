"""A scenario through the ROS graph: every node as its own process on the mock hardware,
recorded into a rosbag2, then summarised from what the nodes published (no rclpy here: the
launcher starts processes, the bag is read with rosbags).

By default the mock hardware is the /clock source in lockstep with the allocator's commands,
so the control loop runs at its nominal 100 Hz of simulated time however loaded the machine
is, and the run takes as long as the graph needs, usually less than real time. With
`real_time` the graph runs as at the pool: wall-clock time, the chain event-driven, the
mock stepping its plant on the wall clock; messages arrive late, in bursts and out of step,
and the outputs are the same files.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.launcher import Launcher
from hct_rov_control.model import HctRovModel
from hct_rov_control.trajectory import Limits, is_unknown, load_mission
from hct_rov_sim.bag_series import scenario_from_bag
from hct_rov_sim.closed_loop import (ScenarioResult, ScenarioSettings, checked_payload,
                                     world_payload)
from hct_rov_sim.faults import Fault
from hct_rov_sim.plant import Environment
from hct_rov_sim.truth import PREFIX as TRUTH_PREFIX
from hct_rov_sim.truth import Truth

#: Simulated time the graph holds home before the mission, for the cables to take their
#: tension and the estimator to converge [s].
MISSION_START_DELAY = 3.0

NAMESPACE = '/hct_rov'


class GraphRunError(HctRovError):
    """The graph did not fly the mission (names the log that says why)."""


def run_through_ros(model: HctRovModel, config: Path, params: Mapping[str, Any], mode: str,
                    payload_kg: float | str, mission: Path, out: Path, domain_id: int,
                    estimator: str = 'kinetostatic', timeout: float = 1800.0,
                    faults: Sequence[Fault] = (),
                    node_params: Mapping[str, Mapping[str, Any]] | None = None,
                    real_time: bool = False) -> ScenarioResult:
    """Fly `mission` in `mode` with `payload_kg` through the node graph; write the bag into
    `out/bag` and the launch output into `out/launch.log`.

    `faults` go to the mock hardware, timed from the mission start; the allocator's actuator
    monitor has to find them from the load cells and the ESC telemetry.
    `payload_kg` is the plan's (a mass, or "unknown"); `sim.truth.*` in `params` go to the
    mock hardware, whose world then differs from the model (hct_rov_sim.truth).
    `node_params`: per-node parameters on top of the run's ({"allocator_node": {...}}).
    `real_time`: wall-clock time, no lockstep (the estimator and the allocator step on each
    sample and estimate as it arrives, as at the pool).
    `estimator`: "kinetostatic" runs estimator_node on the noisy winch, load-cell, IMU and depth
    topics; "ground_truth" leaves it out and has the mock hardware publish the true pose as
    estimated_pose and odom (a perfect positioning system, as the offline default).

    Raises:
        ModelError: a bad argument (names it).
        GraphRunError: the graph did not finish the mission within `timeout` [s] of wall time.
    """
    if mode not in ('hct', 'rov'):
        raise ModelError('mode', mode, 'expected "hct" or "rov"')
    if estimator not in ('kinetostatic', 'ground_truth'):
        raise ModelError('estimator', estimator, 'expected "kinetostatic" or "ground_truth"')
    settings = ScenarioSettings.from_parameters(params)
    plan = load_mission(mission, model, Limits.from_parameters(params), checked_payload(payload_kg))
    truth = Truth.from_parameters(params, model)
    world_kg = world_payload(plan, mission, model, params, truth.payload_kg)
    out = Path(out)
    bag = out / 'bag'
    if bag.exists():
        raise ModelError('out', str(out), f'{bag} exists; rosbag2 will not overwrite a bag')
    out.mkdir(parents=True, exist_ok=True)
    # The clock waits for the commands (which follow each estimate) and for the reference, so
    # that no node of the control loop falls behind.
    lockstep = ['thrusters/command', 'winches/command', 'reference']
    overrides: dict[str, dict[str, object]] = {
        'allocator_node': {'mode': mode, 'step_on': 'arrival' if real_time else 'estimate'},
        'trajectory_node': {'mission_payload_kg': -1.0 if is_unknown(payload_kg)
                            else float(payload_kg),
                            'mission_payload_unknown': is_unknown(payload_kg),
                            'mission_start_delay': MISSION_START_DELAY,
                            'exit_after_mission': float(settings.settle_time) + 0.2,
                            # A scenario flies what it is asked, as the paper flew its ROV
                            # with 250 kg, and as the in-process loop does: `hct-rov
                            # check-mission` (the same check) says beforehand what will fail.
                            'feasibility_mode': 'none', 'rate': 100.0,
                            # In lockstep the estimator waits for the reference, and the mock's
                            # vehicle starts at home; in wall-clock time, where the estimate says.
                            'start_at': 'estimate' if real_time else 'home'},
        'estimator_node': {'step_on': 'arrival' if real_time else 'sensors'},
        'mock_hardware_node': {'publish_positioning': estimator == 'ground_truth',
                               'lockstep_topics': list(lockstep),
                               'faults': [f'{f.kind}:{f.index}@{f.t!r}' for f in faults] or [''],
                               # Correctness over liveness: a loaded machine may stall a node
                               # for a moment, and stepping without its answer would change
                               # the physics; the timeout only bridges the nodes' start-up.
                               'lockstep_timeout': 2.0,
                               # The world's object, whatever the plan believes.
                               **{k: v for k, v in params.items() if k.startswith(TRUTH_PREFIX)},
                               **({TRUTH_PREFIX + 'payload_kg': world_kg}
                                  if is_unknown(payload_kg) else {})},
    }
    for node, values in (node_params or {}).items():
        overrides.setdefault(node, {}).update(values)
    wall0 = time.perf_counter()
    with (out / 'launch.log').open('w') as log:
        launcher = Launcher(config, NAMESPACE, mission, use_sim_time=not real_time,
                            domain_id=domain_id,
                            out=log, record=bag, overrides=overrides, respawn_limit=0,
                            stop_on_failure=True,
                            without=('estimator_node',) if estimator == 'ground_truth' else ())
        launcher.run(timeout)
    wall = time.perf_counter() - wall0
    if launcher.failed:
        raise GraphRunError(f'node(s) failed: {launcher.failed} (exit codes); see '
                            f'{out / "launch.log"}')
    if 'trajectory_node' not in launcher.finished:
        raise GraphRunError(f'the graph did not finish the mission within {timeout:g} s of wall '
                            f'time; see {out / "launch.log"}')
    truth_seen = dict(truth.describe(), **({'payload_kg': world_kg}
                                           if is_unknown(payload_kg) else {}))
    env = Environment.from_parameters(params)
    result = scenario_from_bag(bag, model, plan, mode, payload_kg, settings, NAMESPACE, wall,
                               [f.describe(model) for f in faults], truth_seen, world_kg,
                               (env.floor_z, env.walls))
    result.summary['estimator'] = ('kinetostatic (estimator_node: encoders, load cells, IMU and '
                                   'depth)' if estimator == 'kinetostatic' else
                                   'ground_truth (mock positioning)')
    result.summary['through'] = 'ros'
    result.summary['clock'] = 'wall (real time)' if real_time else 'simulated (lockstep)'
    result.summary['bag'] = str(bag)
    return result

"""The calibration recipe in simulation (no rclpy here: the steps run as `hct-rov` processes):
a rig off its model by a survey's errors, its calibration flight through the ROS graph and
recorded, `hct-rov calibrate` on the bag, and the 250 kg paper mission flown on the surveyed
and on the calibrated parameters file, in the same world."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hct_rov_control.calibration import in_gauge
from hct_rov_control.model import HctRovModel, default_config_path, load_model
from hct_rov_control.provenance import REPO

#: The shipped calibration flight and the weight it hangs at the gripper [kg in water].
MISSION = REPO / 'config' / 'missions' / 'calibration.yaml'
WEIGHT_KG = 50.0


class RecipeError(RuntimeError):
    """A step of the recipe failed (names it, with the end of its output)."""


def survey_errors(seed: int) -> dict[str, np.ndarray]:
    """A rig off its model by a survey's errors, independent and uniform per value: anchors
    +-10 mm, attachments and drum zeros +-5 mm, load cells +-5 N and +-3 %. Anchor 1's x, y
    and anchor 2's y are exact: they are what the survey measures from (the frame the anchors
    define)."""
    rng = np.random.default_rng(seed)
    anchors = rng.uniform(-0.01, 0.01, (4, 3))
    anchors[0, :2] = anchors[1, 1] = 0.0
    return {'anchor_offsets': anchors, 'attachment_offsets': rng.uniform(-0.005, 0.005, (4, 3)),
            'encoder_offset': rng.uniform(-0.005, 0.005, 4),
            'load_cell_bias': rng.uniform(-5.0, 5.0, 4),
            'load_cell_scale': 1.0 + rng.uniform(-0.03, 0.03, 4)}


def truth_args(world: Mapping[str, np.ndarray], surveyed: HctRovModel,
               model: HctRovModel | None = None) -> list[str]:
    """`--truth` arguments for `world` (offsets from the `surveyed` model) flown on `model`
    (default: the surveyed one). The world's anchors and attachments are the flown config's
    plus the offsets, so from another config the offsets are what is left to the same world."""
    model = model or surveyed
    rest = {'anchor_offsets': surveyed.cables.anchors - model.cables.anchors,
            'attachment_offsets': surveyed.cables.attachments - model.cables.attachments}
    args = []
    for key, value in world.items():
        value = np.asarray(value) + rest.get(key, 0.0)
        args += ['--truth', f'{key}=[' + ','.join(f'{v:.7f}' for v in np.ravel(value)) + ']']
    return args


def hct_rov(env: Mapping[str, str], *args: str) -> subprocess.CompletedProcess:
    """One `hct-rov` command, in the checkout.

    Raises:
        RecipeError: it exited with 2 or more (refused input, a crash).
    """
    proc = subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', *args], cwd=REPO,
                          env=dict(env), capture_output=True, text=True, check=False)
    if proc.returncode not in (0, 1):
        raise RecipeError(f'hct-rov {args[0]} failed (exit {proc.returncode}): '
                          + (proc.stdout + proc.stderr)[-2000:])
    return proc


def scenario(env: Mapping[str, str], out: Path, *args: str) -> dict[str, Any]:
    """`hct-rov scenario` in hct mode on the estimate; its summary."""
    hct_rov(env, 'scenario', '--mode', 'hct', '--estimator', 'kinetostatic', '--out', str(out),
            '--allow-failure', *args)
    return json.loads((out / 'summary.json').read_text())


def recipe(seed: int, out: Path, env: Mapping[str, str], mission: Path = MISSION,
           weight_kg: float = WEIGHT_KG) -> dict[str, Any]:
    """Fly, record, calibrate and fly again (module text), in the rig of `seed`. Returns the
    calibration's report, the written and the true values, and the two flights' summaries."""
    out.mkdir(parents=True, exist_ok=True)
    surveyed = load_model(default_config_path())
    world = survey_errors(seed)
    scenario(env, out / 'flight', '--through-ros', '--mission', str(mission), '--payload',
             f'{weight_kg:g}', *truth_args(world, surveyed))
    calibrated = out / 'calibrated.yaml'
    report = hct_rov(env, 'calibrate', str(out / 'flight' / 'bag'), '--out',
                     str(calibrated)).stdout
    model = load_model(calibrated)
    flights = {name: scenario(env, out / name, '--offline', '--payload', '250', '--config',
                              str(config), *truth_args(world, surveyed, flown))
               for name, config, flown in (('surveyed', default_config_path(), surveyed),
                                           ('calibrated', calibrated, model))}
    anchors, attachments, heading = in_gauge(surveyed, world['anchor_offsets'],
                                             world['attachment_offsets'])
    errors = {'anchors [mm]': 1e3 * np.abs(model.cables.anchors - anchors),
              'attachments [mm]': 1e3 * np.abs(model.cables.attachments - attachments),
              'drum zeros [mm]': 1e3 * np.abs(model.cables.encoder_offsets
                                              - world['encoder_offset']),
              'load-cell bias [N]': np.abs(model.cables.load_cell_bias - world['load_cell_bias']),
              'load-cell scale [%]': 1e2 * np.abs(model.cables.load_cell_scale
                                                  - world['load_cell_scale']),
              'IMU heading [mrad]': np.array([1e3 * abs(model.imu_heading_offset - heading)])}
    before = {'anchors [mm]': 1e3 * np.abs(surveyed.cables.anchors - anchors),
              'attachments [mm]': 1e3 * np.abs(surveyed.cables.attachments - attachments),
              'drum zeros [mm]': 1e3 * np.abs(world['encoder_offset']),
              'load-cell bias [N]': np.abs(world['load_cell_bias']),
              'load-cell scale [%]': 1e2 * np.abs(world['load_cell_scale'] - 1.0),
              'IMU heading [mrad]': np.array([1e3 * abs(heading)])}
    return {'seed': seed, 'report': report, 'errors': errors, 'before': before,
            'flights': flights, 'mission': mission}


def markdown(result: Mapping[str, Any]) -> str:
    """The recipe's result as the docs show it."""
    mission = Path(result['mission'])
    try:
        mission = mission.relative_to(REPO)
    except ValueError:
        pass
    lines = [f'The calibration recipe in simulation (docs/calibration.md), in the rig of seed '
             f'{result["seed"]}: a survey\'s errors, independent per value (anchors +-10 mm, '
             'attachments and drum zeros +-5 mm, load cells +-5 N and +-3 %), with the '
             f'sensors\' noise. `{mission}` flown through the ROS graph and recorded, '
             '`hct-rov calibrate` on its bag, then the 250 kg paper mission on the estimate in '
             'the same world, on the surveyed and on the calibrated parameters file.', '',
             '| value | largest error surveyed | largest error calibrated |',
             '| --- | ---: | ---: |']
    for key, err in result['errors'].items():
        lines.append(f'| {key} | {float(np.max(result["before"][key])):.2f} | '
                     f'{float(np.max(err)):.2f} |')
    lines += ['', '| paper mission, 250 kg | final state | rms / max error [mm] | '
              'estimate rms [mm] | true tension over the rating |',
              '| --- | --- | ---: | ---: | --- |']
    for name, s in result['flights'].items():
        over = s['tension_over_rating']['true']
        lines.append(f'| {name} | {s["final_state"]} | {1e3 * s["rms_position_error_m"]:.2f} / '
                     f'{1e3 * s["max_position_error_m"]:.1f} | '
                     f'{1e3 * s["estimation_rms_position_error_m"]:.2f} | '
                     f'{"none" if not over else over} |')
    lines += ['', 'The calibration\'s report:', '', result['report'].replace('# Calibration',
                                                                                 '## Calibration')]
    return '\n'.join(lines).rstrip() + '\n'

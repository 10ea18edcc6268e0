"""`hct-rov bench capacity`: hyperplane shifting against the LP, and the workspace map.

The same random poses and fault cases (nominal and each single loss) go through the compiled
hyperplane shifting (`Capacity.at_pose`, one pose at a time from Python) and through the
independent LP (`lp_payload`, scipy's HiGHS, a maximisation and a minimisation per case), in
one run; then the 5 cm map of the workspace box x 13 cases (`Capacity.grid`, threaded), whose
target is 60 s on a 2-core machine.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from hct_rov_control import capacity_map
from hct_rov_control.capacity import Capacity, fault_cases, lp_payload
from hct_rov_control.model import HctRovModel
from hct_rov_control.trajectory import Limits

#: The map the target speaks of, and its budget [s].
MAP_STEP = 0.05
MAP_TARGET_S = 60.0


def random_poses(limits: Limits, count: int, seed: int, tilt: float = 0.2) -> np.ndarray:
    """(count, 6) poses in the workspace box, roll and pitch within +-tilt [rad], any yaw."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(limits.workspace_min, limits.workspace_max, (count, 3))
    return np.hstack([xyz, rng.uniform(-tilt, tilt, (count, 2)), rng.uniform(-np.pi, np.pi, (count, 1))])


def run(model: HctRovModel, limits: Limits, poses: int = 200, threads: int = 2,
        lp_poses: int = 40, seed: int = 7) -> dict:
    cases = fault_cases(model, 'single')
    capacity = Capacity(model, cases)
    sample = random_poses(limits, poses, seed)
    start = time.perf_counter()
    ours = [capacity.at_pose(pose) for pose in sample]
    ours_s = time.perf_counter() - start
    lp_poses = min(lp_poses, poses)
    start = time.perf_counter()
    lp = [[lp_payload(model, pose, case.lost, None)[0] for case in cases]
          for pose in sample[:lp_poses]]
    lp_s = time.perf_counter() - start
    worst = 0.0
    for row_ours, row_lp in zip(ours, lp):
        for result, ref in zip(row_ours, row_lp):
            if result.max_payload_kg is not None and np.isfinite(ref):
                worst = max(worst, abs(result.max_payload_kg - ref) / max(1.0, abs(ref)))
    axes = [np.arange(lo, hi + 1e-9, MAP_STEP) for lo, hi in
            zip(limits.workspace_min, limits.workspace_max)]
    start = time.perf_counter()
    cmap = capacity_map.compute(capacity, limits.workspace_min, limits.workspace_max, MAP_STEP,
                                [0.0, 0.0, float(model.home[5])], threads)
    map_s, lp_cells = time.perf_counter() - start, cmap.lp_cells
    cells = int(np.prod([len(a) for a in axes]))
    per_pose = len(cases) * poses / ours_s
    per_lp = len(cases) * lp_poses / lp_s
    return {
        'cases': len(cases), 'poses': poses, 'lp_poses': lp_poses,
        'hpsm_evaluations_per_s': per_pose, 'lp_evaluations_per_s': per_lp,
        'hpsm_over_lp': per_pose / per_lp, 'max_relative_difference': worst,
        'map_step_m': MAP_STEP, 'map_poses': cells, 'map_evaluations': cells * len(cases),
        'map_seconds': map_s, 'map_evaluations_per_s': cells * len(cases) / map_s,
        'map_lp_cells': lp_cells, 'map_target_s': MAP_TARGET_S, 'threads': threads,
        'cpu_count': os.cpu_count(), 'subsets_per_pose': capacity.core.subsets,
        'map': cmap,
    }


def format_table(r: dict) -> str:
    return '\n'.join([
        f"capacity: {r['cases']} cases (nominal + each single loss), {r['subsets_per_pose']} "
        f"5-column subsets a pose",
        f"{'method':<34} {'evaluations/s':>14} {'ratio':>8}",
        f"{'LP (scipy HiGHS), baseline':<34} {r['lp_evaluations_per_s']:>14.0f} {1.0:>8.1f}",
        f"{'hyperplane shifting, one pose':<34} {r['hpsm_evaluations_per_s']:>14.0f} "
        f"{r['hpsm_over_lp']:>8.1f}",
        f"{'hyperplane shifting, map':<34} {r['map_evaluations_per_s']:>14.0f} "
        f"{r['map_evaluations_per_s'] / r['lp_evaluations_per_s']:>8.1f}",
        f"largest relative difference to the LP over {r['lp_poses']} poses x {r['cases']} "
        f"cases: {r['max_relative_difference']:.2e}",
        f"the {r['map_step_m'] * 100:g} cm map: {r['map_poses']} poses x {r['cases']} cases = "
        f"{r['map_evaluations']} evaluations in {r['map_seconds']:.1f} s on {r['threads']} "
        f"thread(s) (target {r['map_target_s']:g} s: "
        f"{'met' if r['map_seconds'] <= r['map_target_s'] else 'NOT met'}); "
        f"{r['map_lp_cells']} cells fell back to the LP",
    ])


def write_results(report: dict, out: Path, command: str, load_before: list[float],
                  path_xyz: np.ndarray) -> list[Path]:
    """docs/results/capacity.md (provenance, the speed table, the map's volumes) and
    capacity.png (the map's heat maps, the paper's path on them)."""
    from hct_rov_control.provenance import header

    cmap = report['map']
    box = float(np.prod([a[-1] - a[0] + cmap.step for a in cmap.axes]))
    text = ('# Capacity: speed and the workspace map\n\n' + header(command, load_before) +
            '\n## Speed\n\n```text\n' + format_table(report) + '\n```\n\n'
            '## The map\n\n' + capacity_map.markdown(cmap, capacity_map.volumes(cmap), box) +
            '\n![capacity heat maps](capacity.png)\n')
    out.mkdir(parents=True, exist_ok=True)
    (out / 'capacity.md').write_text(text)
    png = capacity_map.heat_maps(cmap, out / 'capacity.png', path_xyz, 250.0)
    return [out / 'capacity.md', png]

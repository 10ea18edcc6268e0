"""The capacity of the workspace box on a grid: `hct-rov capacity --grid`'s files.

`capacity.npz` holds the axes and max_payload_kg[case, ix, iy, iz] [kg] (NaN where nothing is
held); `capacity.json` the cases and volumes; `capacity.md` the volume table; the PNG files
heat maps of z slices with the mission's path.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hct_rov_control.arrays import Vector
from hct_rov_control.capacity import NOMINAL, Capacity, FaultCase

FloatArray = np.ndarray
#: The payloads [kg] whose volumes the table gives: the paper's two, and two beyond them.
THRESHOLDS_KG = (15.0, 100.0, 250.0, 300.0)


@dataclass(frozen=True)
class CapacityMap:
    """max_payload_kg over a grid, per fault case (nominal first)."""

    cases: list[FaultCase]
    axes: list[FloatArray]          #: x, y, z [m]
    rpy: FloatArray                 #: the fixed orientation [rad]
    max_payload_kg: FloatArray      #: (cases, nx, ny, nz) [kg], NaN: nothing held
    step: float                     #: [m]
    seconds: float                  #: time taken [s]
    lp_cells: int                   #: cells the LP answered
    margin: FloatArray              #: the disturbance box's half widths [N, N m]

    @property
    def singles(self) -> FloatArray:
        """(k, nx, ny, nz): the single-fault cases beyond the nominal one (the cases that lose
        one actuator more than the nominal case does)."""
        base = len(self.cases[0].lost)
        idx = [k for k, c in enumerate(self.cases) if len(c.lost) == base + 1]
        return self.max_payload_kg[idx]

    @property
    def fault_tolerant(self) -> FloatArray:
        """(nx, ny, nz): the payload held whichever single actuator is lost (and with none)."""
        base = len(self.cases[0].lost)
        idx = [k for k, c in enumerate(self.cases) if len(c.lost) <= base + 1]
        with np.errstate(invalid='ignore'):
            return np.min(np.nan_to_num(self.max_payload_kg[idx], nan=-np.inf), axis=0)

    def volume(self, capacity: FloatArray, kg: float) -> float:
        """The volume [m^3] of the grid cells (a cube of side `step` per point) holding kg."""
        with np.errstate(invalid='ignore'):
            return float(np.count_nonzero(np.nan_to_num(capacity, nan=-np.inf) >= kg)) * self.step ** 3


def compute(capacity: Capacity, lower: Vector, upper: Vector, step: float,
            rpy: Vector, threads: int) -> CapacityMap:
    """The map of the box [lower, upper] [m] at `step` [m] and orientation `rpy` [rad]."""
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(lower, upper)]
    start = time.perf_counter()
    values, lp_cells = capacity.grid(axes, rpy, threads)
    return CapacityMap(capacity.cases, axes, np.asarray(rpy, dtype=float), values, float(step),
                       time.perf_counter() - start, lp_cells, capacity.margin)


def volumes(cmap: CapacityMap) -> dict[str, dict[str, float]]:
    """case name (and "fault_tolerant") -> {threshold: volume [m^3]}."""
    out = {c.name: {f'{kg:g}': cmap.volume(cmap.max_payload_kg[k], kg) for kg in THRESHOLDS_KG}
           for k, c in enumerate(cmap.cases)}
    out['fault_tolerant'] = {f'{kg:g}': cmap.volume(cmap.fault_tolerant, kg) for kg in THRESHOLDS_KG}
    return out


def markdown(cmap: CapacityMap, table: dict[str, dict[str, float]], box_volume: float) -> str:
    """The volume table: one row a case, one column a threshold."""
    head = ' | '.join(f'>= {kg:g} kg' for kg in THRESHOLDS_KG)
    lines = [f'Volume of the workspace box ({box_volume:.2f} m^3, {cmap.step:g} m grid, roll '
             f'{cmap.rpy[0]:g}, pitch {cmap.rpy[1]:g}, yaw {cmap.rpy[2]:g} rad) in which the '
             'actuators hold each payload statically [m^3, and % of the box], every corner of '
             'the disturbance box [' + ', '.join(f'{v:g}' for v in cmap.margin) +
             '] N, N m held too.', '',
             f'| case | {head} |', '| --- |' + ' ---: |' * len(THRESHOLDS_KG)]
    rows = [(c.name, table[c.name]) for c in cmap.cases]
    rows.append(('fault-tolerant (any single loss)', table['fault_tolerant']))
    for name, vols in rows:
        cells = ' | '.join(f'{vols[f"{kg:g}"]:.3f} ({100 * vols[f"{kg:g}"] / box_volume:.0f} %)'
                           for kg in THRESHOLDS_KG)
        lines.append(f'| {name} | {cells} |')
    return '\n'.join(lines) + '\n'


def write(cmap: CapacityMap, out: Path, path_xyz: FloatArray | None = None,
          payload_kg: float = 250.0, extra: dict | None = None) -> list[Path]:
    """capacity.npz, capacity.json, capacity.md and the heat maps into `out`; returns them."""
    out.mkdir(parents=True, exist_ok=True)
    names = [c.name for c in cmap.cases]
    np.savez_compressed(out / 'capacity.npz', x=cmap.axes[0], y=cmap.axes[1], z=cmap.axes[2],
                        rpy=cmap.rpy, cases=np.array(names), max_payload_kg=cmap.max_payload_kg)
    box = float(np.prod([a[-1] - a[0] + cmap.step for a in cmap.axes]))
    table = volumes(cmap)
    evaluations = cmap.max_payload_kg.size
    doc = {'cases': names, 'grid': [len(a) for a in cmap.axes], 'step_m': cmap.step,
           'lower': [float(a[0]) for a in cmap.axes], 'upper': [float(a[-1]) for a in cmap.axes],
           'rpy': cmap.rpy.tolist(), 'box_volume_m3': box, 'volumes_m3': table,
           'evaluations': evaluations, 'seconds': cmap.seconds,
           'evaluations_per_second': evaluations / max(cmap.seconds, 1e-9),
           'lp_cells': cmap.lp_cells, **(extra or {})}
    (out / 'capacity.json').write_text(json.dumps(doc, indent=1) + '\n')
    (out / 'capacity.md').write_text(markdown(cmap, table, box))
    return [out / 'capacity.npz', out / 'capacity.json', out / 'capacity.md',
            heat_maps(cmap, out / 'capacity.png', path_xyz, payload_kg)]


def heat_maps(cmap: CapacityMap, path: Path, path_xyz: FloatArray | None,
              payload_kg: float) -> Path:
    """Rows: nominal, the worst single fault, the fault-tolerant region for payload_kg; columns:
    z slices at the bottom, the middle and the top of the box (and the path's own depths)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    z = cmap.axes[2]
    picks = sorted({0, len(z) // 2, len(z) - 1})
    nominal = cmap.max_payload_kg[0]
    singles = cmap.singles
    worst = np.min(np.nan_to_num(singles, nan=-np.inf), axis=0) if len(singles) else nominal
    tolerant = cmap.fault_tolerant
    vmax = float(np.nanmax(np.where(np.isfinite(nominal), nominal, np.nan)))
    rows = [(f'{NOMINAL}', nominal), ('worst single fault', worst),
            (f'fault-tolerant for {payload_kg:g} kg', tolerant)]
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(4.2 * len(picks), 3.6 * len(rows)),
                             squeeze=False)
    extent = [cmap.axes[0][0], cmap.axes[0][-1], cmap.axes[1][0], cmap.axes[1][-1]]
    for r, (label, values) in enumerate(rows):
        for c, iz in enumerate(picks):
            ax = axes[r][c]
            field = np.where(np.isfinite(values[:, :, iz]), values[:, :, iz], np.nan).T
            if r == 2:
                image = ax.imshow(np.where(np.isnan(field), 0.0, field >= payload_kg), origin='lower',
                                  extent=extent, cmap='RdYlGn', vmin=0, vmax=1, aspect='equal')
            else:
                image = ax.imshow(field, origin='lower', extent=extent, cmap='viridis', vmin=0,
                                  vmax=vmax, aspect='equal')
                ax.contour(cmap.axes[0], cmap.axes[1], np.nan_to_num(field, nan=0.0),
                           levels=[15, 100, 250, 300], colors='w', linewidths=0.6)
            if path_xyz is not None and len(path_xyz):
                ax.plot(path_xyz[:, 0], path_xyz[:, 1], 'r-', lw=1.5, label='mission path')
                ax.plot(path_xyz[0, 0], path_xyz[0, 1], 'r^', ms=5)
            ax.set_title(f'{label}, z = {z[iz]:.2f} m', fontsize=9)
            ax.set_xlabel('x [m]')
            ax.set_ylabel('y [m]')
            fig.colorbar(image, ax=ax, shrink=0.8,
                         label='holds it' if r == 2 else 'max payload [kg]')
    fig.suptitle('Static payload capacity (mass in water at the gripper)')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path

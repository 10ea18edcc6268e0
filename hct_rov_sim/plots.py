"""PNG plots of a scenario, in the spirit of the paper's figures 9-14."""

from __future__ import annotations

from pathlib import Path

import numpy as np


#: One panel: its label, the (column, legend) series drawn in it, and the unit.
Panel = tuple[str, list[tuple[str, str]], str]


class Figures:
    """PNG figures of a time series, one file per figure, a panel per quantity."""

    def __init__(self, columns: list[str], rows: np.ndarray, out: Path, title: str) -> None:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt

        self.plt = plt
        self.c = {name: k for k, name in enumerate(columns)}
        self.rows, self.out, self.title = rows, out, title
        self.t = rows[:, self.c['t']]
        self.written: list[Path] = []
        out.mkdir(parents=True, exist_ok=True)

    def __call__(self, name: str, panels: list[Panel]) -> None:
        fig, axes = self.plt.subplots(len(panels), 1, figsize=(9, 2.6 * len(panels)),
                                      sharex=True)
        axes = np.atleast_1d(axes)
        for ax, (label, series, unit) in zip(axes, panels):
            for col, legend in series:
                if col in self.c:
                    ax.plot(self.t, self.rows[:, self.c[col]], label=legend, lw=1.2)
            ax.set_ylabel(f'{label} [{unit}]')
            ax.grid(alpha=0.3)
            ax.legend(loc='upper right', fontsize=7, ncol=4)
        axes[-1].set_xlabel('time [s]')
        fig.suptitle(f'{self.title}: {name}')
        fig.tight_layout()
        path = self.out / f'{name}.png'
        fig.savefig(path, dpi=90)
        self.plt.close(fig)
        self.written.append(path)


def write_plots(columns: list[str], rows: np.ndarray, out: Path, title: str) -> list[Path]:
    """Pose, velocity and acceleration profiles, thruster forces, cable tensions and tracking
    error, each in its own PNG under `out`; returns the paths."""
    figure = Figures(columns, rows, out, title)

    xyz = ('x', 'y', 'z')
    rpy = ('roll', 'pitch', 'yaw')
    figure('pose', [
        ('position', [(f'ref_{a}', f'{a} ref') for a in xyz] +
         [(f'true_{a}', f'{a}') for a in xyz], 'm'),
        ('orientation', [(f'ref_{a}', f'{a} ref') for a in rpy] +
         [(f'true_{a}', f'{a}') for a in rpy], 'rad')])
    figure('velocity_acceleration', [
        ('velocity', [(f'ref_v{a}', f'v{a} ref') for a in xyz] +
         [(f'true_v{a}', f'v{a}') for a in xyz], 'm/s'),
        ('acceleration', [(f'ref_a{a}', f'a{a} ref') for a in xyz], 'm/s^2')])
    thrusters = [n[len('thrust_'):] for n in columns if n.startswith('thrust_') and
                 not n.startswith('thrust_cmd_')]
    figure('thrusters', [('thrust', [(f'thrust_{n}', n) for n in thrusters], 'N')])
    cables = [n[len('tension_'):] for n in columns if n.startswith('tension_') and
              not n.startswith('tension_cmd_')]
    figure('tensions', [('tension', [(f'tension_{n}', n) for n in cables], 'N'),
                        ('payload', [('payload_kg', 'mass in water')], 'kg')])
    figure('tracking_error', [('position error', [('position_error', '|p_ref - p|')], 'm')])
    return figure.written

"""`hct-rov`: the command line of the suite.

Each sub-command imports what it needs when it runs, so `hct-rov model` never loads rclpy.
Errors the suite raises on purpose (`HctRovError`) end as one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hct_rov_control.exceptions import HctRovError

EXIT_USAGE = 2


class CliError(HctRovError):
    """Bad command-line input."""


def finite_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f'not finite: {text!r}')
    return x


def _add_config(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', type=Path, default=None,
                        help='ROS parameters file with the shared model '
                             '(default: the bundled config/lirmm_pool.yaml)')


def _rows(a: Any) -> list[list[float]]:
    return [[float(x) for x in row] for row in a]


# --------------------------------------------------------------------------------------------
# model


def model_report(config: Path | None, pose: Sequence[float] | None) -> dict[str, Any]:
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
# demo (the README's main job)


def cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = model_report(args.config, None)
    (out / 'model_at_home.json').write_text(json.dumps(report, indent=2) + '\n')
    print('HCT-ROV model at the home pose (LIRMM pool):')
    _print_model(report)
    print(f'\nwrote {out / "model_at_home.json"}')
    return 0


# --------------------------------------------------------------------------------------------


def _configure_model(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--pose', type=finite_float, nargs=6, metavar=('X', 'Y', 'Z', 'ROLL', 'PITCH', 'YAW'),
                   help='vehicle pose [m, rad] (default: mission.home)')
    p.add_argument('--json', action='store_true', help='print one JSON object')


def _configure_demo(p: argparse.ArgumentParser) -> None:
    _add_config(p)
    p.add_argument('--out', default='out/demo', help='output directory (default: out/demo)')


#: name -> (help, add the arguments, run).
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None],
                          Callable[[argparse.Namespace], int]]] = {
    'model': ('cable lengths, unit vectors, W_c and W_t at a pose', _configure_model, cmd_model),
    'demo': ('the main job: the model at home for now; the full mission as it lands',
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


if __name__ == '__main__':
    sys.exit(main())

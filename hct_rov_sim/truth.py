"""The simulated world where it differs from the controller's model (no rclpy).

The model (`HctRovModel`, the parameters file) is what the controller believes. `sim.truth.*`
changes only the plant, the actuators and the sensors, so a scenario can ask how the suite
copes with a world it does not know: an unknown payload, a vehicle out of trim, weak
thrusters, a biased load cell, a mis-surveyed anchor. Keys (absent: as the model):

    payload_kg              true mass in water at the gripper once attached [kg]
    mass, displaced_mass    dry mass and displaced water [kg] (trim)
    com, cob                centres of mass and buoyancy in base_link [m] (3,)
    thruster_efficiency     real thrust / commanded (scalar or one per thruster), in [0, 2]
    load_cell_bias          added to each reading [N] (scalar or one per cable)
    load_cell_scale         multiplies each reading (scalar or one per cable), > 0
    encoder_offset          added to each paid-out length read [m] (scalar or one per cable)
    cable_axial_stiffness   EA [N]
    anchor_offsets          true anchors minus the surveyed ones [m], flat x,y,z per cable
    attachment_offsets      true cable attachments minus the model's, in base_link [m],
                            flat x,y,z per cable
    disturbance             constant wrench, world axes about the body origin [N, N m] (6,)
    current                 water velocity, world [m/s] (3,)
    wave_amplitude          sinusoidal wrench amplitude [N, N m] (6,)

`hct-rov scenario --truth KEY=VALUE` sets `sim.truth.KEY`; VALUE is a YAML scalar or flow list.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import yaml

from hct_rov_control import yaml_numbers
from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import HctRovModel, model_from_parameters

FloatArray = np.ndarray
PREFIX = 'sim.truth.'


@dataclass(frozen=True)
class Truth:
    """The world's values that differ from the model; None: as the model."""

    payload_kg: float | None = None
    mass: float | None = None
    displaced_mass: float | None = None
    com: FloatArray | None = None
    cob: FloatArray | None = None
    thruster_efficiency: FloatArray | None = None
    load_cell_bias: FloatArray | None = None
    load_cell_scale: FloatArray | None = None
    encoder_offset: FloatArray | None = None
    cable_axial_stiffness: float | None = None
    anchor_offsets: FloatArray | None = None
    attachment_offsets: FloatArray | None = None
    disturbance: FloatArray | None = None
    current: FloatArray | None = None
    wave_amplitude: FloatArray | None = None

    @staticmethod
    def keys() -> tuple[str, ...]:
        return tuple(f.name for f in fields(Truth))

    @staticmethod
    def from_parameters(params: Mapping[str, Any], model: HctRovModel) -> 'Truth':
        """`sim.truth.*` from dotted parameters; '' or None is "as the model".

        Raises:
            ModelError: an unknown key, or a value of the wrong size, sign or type (named).
        """
        given = {k[len(PREFIX):]: v for k, v in params.items()
                 if k.startswith(PREFIX) and v not in ('', None)}
        unknown = sorted(set(given) - set(Truth.keys()))
        if unknown:
            raise ModelError(PREFIX + unknown[0], given[unknown[0]],
                             'unknown truth key; known: ' + ', '.join(Truth.keys()))
        m, p = model.m, model.p
        shapes: dict[str, tuple[tuple[int, ...], str]] = {
            'payload_kg': ((1,), 'nonnegative'), 'mass': ((1,), 'positive'),
            'displaced_mass': ((1,), 'nonnegative'), 'com': ((3,), ''), 'cob': ((3,), ''),
            'thruster_efficiency': ((1, p), 'efficiency'), 'load_cell_bias': ((1, m), ''),
            'load_cell_scale': ((1, m), 'positive'), 'encoder_offset': ((1, m), ''),
            'cable_axial_stiffness': ((1,), 'positive'), 'anchor_offsets': ((3 * m,), ''),
            'attachment_offsets': ((3 * m,), ''), 'disturbance': ((6,), ''),
            'current': ((3,), ''), 'wave_amplitude': ((6,), '')}
        values: dict[str, Any] = {}
        for key, value in given.items():
            sizes, rule = shapes[key]
            values[key] = _checked(PREFIX + key, value, sizes, rule)
        for key in ('payload_kg', 'mass', 'displaced_mass', 'cable_axial_stiffness'):
            if key in values:
                values[key] = float(values[key][0])
        return Truth(**values)

    def describe(self) -> dict[str, Any]:
        """What differs from the model, JSON-ready."""
        out = {}
        for key in self.keys():
            value = getattr(self, key)
            if value is not None:
                out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def world_parameters(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The parameters of the world: the model's with the truth's model and sim keys in."""
        out = dict(params)
        for key, name in (('mass', 'vehicle.mass'), ('displaced_mass', 'vehicle.displaced_mass'),
                          ('com', 'vehicle.com'), ('cob', 'vehicle.cob'),
                          ('cable_axial_stiffness', 'sim.cable_axial_stiffness'),
                          ('disturbance', 'sim.disturbance'), ('current', 'sim.current'),
                          ('wave_amplitude', 'sim.wave_amplitude')):
            value = getattr(self, key)
            if value is not None:
                out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        if 'vehicle.displaced_mass' not in params and self.mass is not None and \
                self.displaced_mass is None:
            out['vehicle.displaced_mass'] = params['vehicle.mass']  # trim: only mass changed
        for axis in ('linear', 'quadratic'):  # the plant's damping is the water's, not the model's
            if f'sim.damping_{axis}' in params:
                out[f'vehicle.damping_{axis}'] = params[f'sim.damping_{axis}']
        for key, name in (('anchor_offsets', 'cables.anchors'),
                          ('attachment_offsets', 'cables.attachments')):
            offsets = getattr(self, key)
            if offsets is not None:
                out[name] = (np.asarray(params[name], dtype=float) + offsets).tolist()
        return out

    def world_model(self, model: HctRovModel,
                    world: Mapping[str, Any] | None = None) -> HctRovModel:
        """The plant's model (from `world`, the world's parameters; default: the model's own
        through the truth): `model` itself when the world changes none of its keys."""
        world = self.world_parameters(model.parameters) if world is None else world
        if all(_same(world[k], model.parameters.get(k)) for k in world
               if not k.startswith('sim.')):
            return model
        return model_from_parameters(world)

    def per_item(self, key: str, count: int, default: float) -> FloatArray:
        """A per-cable or per-thruster value (count,), broadcast from a scalar."""
        value = getattr(self, key)
        return np.full(count, default) if value is None else np.broadcast_to(value, (count,)).copy()


def parse_assignment(text: str) -> tuple[str, Any]:
    """KEY=VALUE of `--truth` into ("sim.truth.KEY", value); VALUE is YAML ("[4,-3,0]", "250").

    Raises:
        ModelError: not KEY=VALUE, an unknown key, or VALUE not YAML.
    """
    key, sep, raw = text.partition('=')
    key = key.strip()
    if not sep or not key:
        raise ModelError('--truth', text, 'expected KEY=VALUE, e.g. payload_kg=260')
    if key not in Truth.keys():
        raise ModelError('--truth', text, 'unknown key; known: ' + ', '.join(Truth.keys()))
    try:
        value = yaml_numbers.load(raw)
    except yaml.YAMLError as exc:
        raise ModelError('--truth', text, f'VALUE is not YAML: {exc}') from None
    return PREFIX + key, value


def _checked(name: str, value: Any, sizes: tuple[int, ...], rule: str) -> FloatArray:
    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if not all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
               for v in items):
        raise ModelError(name, value, 'expected numbers')
    arr = np.asarray(items, dtype=float)
    if arr.size not in sizes:
        raise ModelError(name, value, 'expected ' + ' or '.join(str(s) for s in sizes)
                         + ' numbers')
    if not np.all(np.isfinite(arr)):
        raise ModelError(name, value, 'must be finite')
    if rule == 'positive' and np.any(arr <= 0):
        raise ModelError(name, value, 'must be > 0')
    if rule == 'nonnegative' and np.any(arr < 0):
        raise ModelError(name, value, 'must be >= 0')
    if rule == 'efficiency' and (np.any(arr < 0) or np.any(arr > 2)):
        raise ModelError(name, value, 'expected a thrust ratio in [0, 2]')
    return arr


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
    except (TypeError, ValueError):
        return a == b

"""The HCT-ROV model: cables, thrusters and vehicle, loaded from a ROS parameters file.

The parameter names below are a user contract (docs/configuration.md). The number of
cables m and thrusters p is whatever the file says.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from hct_rov_control import _native, yaml_numbers
from hct_rov_control.exceptions import ConfigFileError, ModelError
from hct_rov_control.parameter_ranges import RANGES, upper

FloatArray = np.ndarray


@dataclass(frozen=True)
class ParameterSpec:
    """One model parameter: its dotted name, meaning and unit."""

    name: str
    description: str
    optional: bool = False


#: The shared-model schema, in the order of docs/configuration.md.
MODEL_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('frame_id', 'World frame of anchors, poses and goals (REP-103, z up).'),
    ParameterSpec('cables.names', 'Cable names, one per winch; m = their count.'),
    ParameterSpec('cables.anchors', 'Anchor points A_i in the world frame, flat x,y,z per cable [m].'),
    ParameterSpec('cables.attachments', 'Attachment points B_i in base_link, flat x,y,z per cable [m].'),
    ParameterSpec('cables.tension_min', 'Minimum tension, scalar or one per cable [N]; > 0 keeps cables taut.'),
    ParameterSpec('cables.tension_max', 'Maximum tension, scalar or one per cable [N].'),
    ParameterSpec('cables.encoder_offsets', 'What each encoder reads beyond the paid-out '
                  'length, scalar or one per cable [m].', True),
    ParameterSpec('cables.load_cell_bias', 'What each load cell reads at no tension, scalar '
                  'or one per cable [N].', True),
    ParameterSpec('cables.load_cell_scale', 'Load-cell reading per newton of tension, scalar '
                  'or one per cable.', True),
    ParameterSpec('thrusters.names', 'Thruster names; p = their count.'),
    ParameterSpec('thrusters.positions', 'Thruster positions C_j in base_link, flat x,y,z per thruster [m].'),
    ParameterSpec('thrusters.directions', 'Unit thrust directions in base_link, flat x,y,z per thruster.'),
    ParameterSpec('thrusters.force_min', 'Minimum (most reverse) thrust, scalar or one per thruster [N].'),
    ParameterSpec('thrusters.force_max', 'Maximum thrust, scalar or one per thruster [N].'),
    ParameterSpec('vehicle.mass', 'Dry mass [kg].'),
    ParameterSpec('vehicle.inertia', 'Inertia about the COM in base_link, [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] [kg m^2].'),
    ParameterSpec('vehicle.gripper', 'Payload attachment point in base_link [m].'),
    ParameterSpec('vehicle.displaced_mass', 'Mass of displaced water [kg]; = mass for neutral buoyancy.', True),
    ParameterSpec('vehicle.com', 'Centre of mass in base_link [m].', True),
    ParameterSpec('vehicle.cob', 'Centre of buoyancy in base_link [m].', True),
    ParameterSpec('vehicle.added_mass', 'Added mass: 6 diagonal terms or a row-major 6x6 [kg, kg m^2].', True),
    ParameterSpec('vehicle.damping_linear', 'Linear damping per body axis [N s/m, N m s/rad].', True),
    ParameterSpec('vehicle.damping_quadratic', 'Quadratic damping per body axis [N s^2/m^2, N m s^2/rad^2].', True),
    ParameterSpec('imu.heading_offset', 'The heading the IMU reads when base_link\'s x is along '
                  'the world\'s x [rad].', True),
    ParameterSpec('environment.gravity', 'Gravitational acceleration [m/s^2].', True),
    ParameterSpec('environment.water_density', 'Density of the water [kg/m^3] (pressure to depth).', True),
    ParameterSpec('environment.surface_height', 'Height of the water surface in the world frame [m].', True),
    ParameterSpec('environment.surface_pressure', 'Absolute pressure at the water surface [Pa].', True),
    ParameterSpec('mission.home', 'Home pose [X, Y, Z, roll, pitch, yaw] in the world frame [m, rad].'),
)

_OPTIONAL_DEFAULTS: dict[str, Any] = {
    'cables.encoder_offsets': 0.0,
    'cables.load_cell_bias': 0.0,
    'cables.load_cell_scale': 1.0,
    'imu.heading_offset': 0.0,
    'vehicle.com': [0.0, 0.0, 0.0],
    'vehicle.cob': [0.0, 0.0, 0.0],
    'vehicle.added_mass': [0.0] * 6,
    'vehicle.damping_linear': [0.0] * 6,
    'vehicle.damping_quadratic': [0.0] * 6,
    'environment.gravity': 9.81,
    'environment.water_density': 1000.0,
    'environment.surface_height': 1.0,
    'environment.surface_pressure': 101325.0,
}

#: Below this relative error a direction counts as unit length; above it, it is normalised.
_UNIT_TOLERANCE = 1e-4


@dataclass(frozen=True)
class CableSet:
    """The m cables: anchors in the world frame, attachments in the body frame."""

    names: tuple[str, ...]
    anchors: FloatArray        #: (m, 3) A_i, world [m]
    attachments: FloatArray    #: (m, 3) B_i, body [m]
    tension_min: FloatArray    #: (m,) [N]
    tension_max: FloatArray    #: (m,) [N]
    #: (m,) what each encoder reads beyond the paid-out length [m]
    encoder_offsets: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: (m,) what each load cell reads at no tension [N], and per newton of tension
    load_cell_bias: FloatArray = field(default_factory=lambda: np.zeros(0))
    load_cell_scale: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def count(self) -> int:
        return len(self.names)

    def lengths_read(self, encoders: FloatArray) -> FloatArray:
        """The paid-out lengths [m] (m,) the encoders' readings [m] (m,) stand for."""
        offsets = self.encoder_offsets
        return np.asarray(encoders, dtype=float) - offsets if offsets.any() else encoders

    def tensions_read(self, cells: FloatArray) -> FloatArray:
        """The tensions [N] (m,) the load cells' readings [N] (m,) stand for."""
        if not (self.load_cell_bias.any() or (self.load_cell_scale != 1.0).any()):
            return cells  # (the common case, on the hot path: no copy)
        return (np.asarray(cells, dtype=float) - self.load_cell_bias) / self.load_cell_scale


@dataclass(frozen=True)
class ThrusterSet:
    """The p thrusters, in the body frame."""

    names: tuple[str, ...]
    positions: FloatArray      #: (p, 3) C_j, body [m]
    directions: FloatArray     #: (p, 3) unit v_j, body
    force_min: FloatArray      #: (p,) [N]
    force_max: FloatArray      #: (p,) [N]
    #: (6, p) columns [v_j ; c_j x v_j] in body axes; W_t is this rotated into the world.
    body_wrench: FloatArray = field(default_factory=lambda: np.zeros((6, 0)))

    @property
    def count(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body and hydrostatic parameters of the vehicle."""

    mass: float                 #: dry mass [kg]
    inertia: FloatArray         #: (3, 3) about the COM, body axes [kg m^2]
    gripper: FloatArray         #: (3,) payload point, body [m]
    displaced_mass: float       #: [kg]
    com: FloatArray             #: (3,) body [m]
    cob: FloatArray             #: (3,) body [m]
    added_mass: FloatArray      #: (6, 6) body axes
    damping_linear: FloatArray  #: (6,)
    damping_quadratic: FloatArray  #: (6,)


@dataclass(frozen=True)
class Water:
    """The pool's water, for a pressure sensor: p = surface_pressure + density g (surface - z)."""

    density: float              #: [kg/m^3]
    surface_height: float       #: [m], world frame
    surface_pressure: float     #: absolute [Pa]
    gravity: float              #: [m/s^2]

    def height(self, pressure: float) -> float:
        """Height in the world frame [m] of a point at absolute `pressure` [Pa]."""
        return self.surface_height - (pressure - self.surface_pressure) / (self.density * self.gravity)

    def pressure(self, height: float) -> float:
        """Absolute pressure [Pa] at `height` [m], the inverse of `height` (linear through the
        surface: the simulated sensor does not saturate above the water)."""
        return self.surface_pressure + self.density * self.gravity * (self.surface_height - height)


@dataclass(frozen=True)
class HctRovModel:
    """Everything the core needs to know about one vehicle in one pool."""

    frame_id: str
    cables: CableSet
    thrusters: ThrusterSet
    vehicle: Vehicle
    gravity: float              #: [m/s^2]
    water: 'Water'
    home: FloatArray            #: (6,) [X, Y, Z, roll, pitch, yaw] [m, rad]
    parameters: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)
    #: the heading the IMU reads when base_link's x is along the world's [rad]
    imu_heading_offset: float = 0.0

    def attitude_read(self, R: FloatArray) -> FloatArray:
        """The attitude oRb (3, 3) an IMU reading R (3, 3) stands for."""
        psi = self.imu_heading_offset
        if psi == 0.0:
            return R
        c, s = math.cos(psi), math.sin(psi)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R

    @property
    def m(self) -> int:
        """Number of cables."""
        return self.cables.count

    @property
    def p(self) -> int:
        """Number of thrusters."""
        return self.thrusters.count

    @cached_property
    def geometry(self) -> _native.Geometry:
        """The anchors, attachments and thruster columns in the compiled core's form, built
        once per model (the model is immutable)."""
        return _native.Geometry(self.cables.anchors, self.cables.attachments,
                                self.thrusters.body_wrench)


# --------------------------------------------------------------------------------------------
# Parameters files


def default_config_path() -> Path:
    """The bundled LIRMM configuration: in the source tree, or in the ament share directory."""
    here = Path(__file__).resolve().parent.parent / 'config' / 'lirmm_pool.yaml'
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('hct_rov')) / 'config' / 'lirmm_pool.yaml'
    except Exception:  # noqa: BLE001 - not installed through ament: fall back to the guess
        return here


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested YAML mappings to ROS-style dotted parameter names."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_parameters_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Read a ROS 2 parameters file and return the dotted parameters for one node.

    The ``/**`` block is read first, then the block of `node_name` (with or without a leading
    slash or namespace wildcard) overrides it, as rcl does.

    Raises:
        ConfigFileError: the file is missing, is not YAML, or has no ``ros__parameters``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigFileError('config', str(path), f'cannot read file: {exc.strerror}') from exc
    return parse_parameters(text, node_name, path)


def parse_parameters(text: str, node_name: str | None = None, path: str | Path = '<text>'
                     ) -> dict[str, Any]:
    """`read_parameters_file` on the file's text (`path` names it in errors)."""
    try:
        doc = yaml_numbers.load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise ConfigFileError('config', str(path), f'malformed YAML{where}') from exc
    if not isinstance(doc, Mapping):
        raise ConfigFileError('config', str(path), 'expected a mapping of node names to '
                              '{ros__parameters: ...}')
    params: dict[str, Any] = {}
    keys = ['/**']
    if node_name:
        bare = node_name.lstrip('/')
        keys += [bare, '/' + bare, '/**/' + bare]
    found = False
    for key in keys:
        block = doc.get(key)
        if block is None:
            continue
        if not isinstance(block, Mapping) or not isinstance(block.get('ros__parameters'), Mapping):
            raise ConfigFileError(f'{key}.ros__parameters', block,
                                  f'{path}: node block has no ros__parameters mapping')
        params.update(flatten(block['ros__parameters']))
        found = True
    check_blocks(doc, path)
    if not found:
        raise ConfigFileError('config', str(path),
                              f'no "/**" block{" or " + repr(node_name) if node_name else ""} '
                              'with ros__parameters')
    return params


def check_blocks(doc: Mapping[str, Any], path: str | Path) -> None:
    """Refuse a key of any block of a parameters file that is not a parameter: of the node a
    block names (one of the suite's), else of any node (`/**`, a wildcard, another node).

    Raises:
        ModelError: naming the key and the nearest known one (parameter_schema).
    """
    from hct_rov_control import parameter_schema

    for key, block in doc.items():
        if not isinstance(block, Mapping) or not isinstance(block.get('ros__parameters'),
                                                            Mapping):
            continue
        node = str(key).rsplit('/', 1)[-1]
        parameter_schema.check(flatten(block['ros__parameters']),
                               None if node == '**' else node, str(path))


def load_model(path: str | Path | None = None) -> HctRovModel:
    """Load and validate the shared model from a parameters file (default: LIRMM pool)."""
    return model_from_parameters(read_parameters_file(path or default_config_path()))


# --------------------------------------------------------------------------------------------
# Validation


def positive_parameter(params: Mapping[str, Any], name: str, default: float,
                       allow_zero: bool = False, maximum: float | None = None) -> float:
    """An optional setting `name` (`default` when absent) that must be a finite number > 0
    (>= 0 with `allow_zero`) and at most `maximum` (default: the high end of its range in
    `parameter_ranges`, the one the nodes declare).

    Raises:
        ModelError: naming the parameter and the value.
    """
    value = params.get(name, default)
    if maximum is None:
        maximum = upper(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (value == 0 and not allow_zero) or value > maximum:
        raise ModelError(name, value, 'expected a finite number ' + ('>= 0' if allow_zero else '> 0')
                         + (f' and <= {maximum:g}' if math.isfinite(maximum) else ''))
    return float(value)


def ranged_number(params: Mapping[str, Any], name: str, default: float,
                  integer: bool = False) -> float:
    """An optional number `name` (`default` when absent) within its declared range
    (`parameter_ranges`, the one the nodes declare; any finite number when it has none).

    Raises:
        ModelError: naming the parameter and the value.
    """
    value = params.get(name, default)
    low, high = RANGES.get(name, (-math.inf, math.inf))
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value) \
            or not low <= value <= high:
        raise ModelError(name, value, f'expected {"an integer" if integer else "a finite number"}'
                         f' in [{low:g}, {high:g}]')
    return value if integer else float(value)


def _number(params: Mapping[str, Any], name: str, *, positive: bool = False,
            nonnegative: bool = False) -> float:
    value = _get(params, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(name, value, 'expected a number')
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(name, value, 'must be finite')
    if positive and x <= 0:
        raise ModelError(name, value, 'must be > 0')
    if nonnegative and x < 0:
        raise ModelError(name, value, 'must be >= 0')
    return x


def _vector(params: Mapping[str, Any], name: str, length: int | None = None,
            what: str = '') -> FloatArray:
    value = _get(params, name)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ModelError(name, value, 'expected a list of numbers')
    items = list(value)
    for k, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, (int, float, np.floating, np.integer)):
            raise ModelError(name, value, f'element {k} is not a number: {item!r}')
    arr = np.asarray(items, dtype=float)
    if length is not None and arr.size != length:
        raise ModelError(name, value, f'expected {length} numbers{what}, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ModelError(name, value, f'element {bad} is not finite')
    return arr


def _names(params: Mapping[str, Any], name: str) -> tuple[str, ...]:
    value = _get(params, name)
    if isinstance(value, str) or not isinstance(value, Sequence) or \
            not all(isinstance(v, str) and v for v in value):
        raise ModelError(name, value, 'expected a list of non-empty names')
    if len(set(value)) != len(value):
        dup = next(v for v in value if list(value).count(v) > 1)
        raise ModelError(name, value, f'duplicate name {dup!r}')
    return tuple(value)


def _points(params: Mapping[str, Any], name: str, count: int, owner: str) -> FloatArray:
    return _vector(params, name, 3 * count,
                   f' (x,y,z for each of the {count} {owner})').reshape(count, 3)


def _per_cable(params: Mapping[str, Any], name: str, count: int) -> FloatArray:
    """A scalar or one value per cable (count), within its range (parameter_ranges)."""
    value = _get(params, name)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        values = np.full(count, _number(params, name))
    else:
        values = _vector(params, name, count, ' (a scalar or one per cable)')
    low, high = RANGES[name]
    outside = np.flatnonzero((values < low) | (values > high))
    if outside.size:
        raise ModelError(name, values.tolist(), f'cable {outside[0] + 1} is outside '
                         f'[{low:g}, {high:g}]')
    return values


def _imu_heading(params: Mapping[str, Any]) -> float:
    name = 'imu.heading_offset'
    value = _number(params, name)
    low, high = RANGES[name]
    if not low <= value <= high:
        raise ModelError(name, value, f'outside [{low:g}, {high:g}] rad')
    return value


def _limits(params: Mapping[str, Any], lo: str, hi: str, count: int,
            owner: str) -> tuple[FloatArray, FloatArray]:
    def one(name: str) -> FloatArray:
        value = _get(params, name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return np.full(count, _number(params, name))
        return _vector(params, name, count, f' (a scalar or one per {owner})')
    low, high = one(lo), one(hi)
    for k in range(count):
        if low[k] > high[k]:
            raise ModelError(lo, low.tolist(), f'min {low[k]} > max {high[k]} ({hi}) '
                             f'for {owner} {k + 1}')
    return low, high


def _get(params: Mapping[str, Any], name: str) -> Any:
    if name in params:
        return params[name]
    if name in _OPTIONAL_DEFAULTS:
        return _OPTIONAL_DEFAULTS[name]
    raise ModelError(name, None, 'missing')


def _inertia(params: Mapping[str, Any]) -> FloatArray:
    ixx, iyy, izz, ixy, ixz, iyz = _vector(params, 'vehicle.inertia', 6,
                                           ' [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]')
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 0:
        raise ModelError('vehicle.inertia', inertia.tolist(),
                         f'not positive definite (smallest eigenvalue {eig[0]:.4g})')
    # Principal moments of a real body obey the triangle inequality.
    if eig[2] > eig[0] + eig[1] + 1e-9 * eig[2]:
        raise ModelError('vehicle.inertia', inertia.tolist(),
                         'principal moments violate the triangle inequality')
    return inertia


def _added_mass(params: Mapping[str, Any]) -> FloatArray:
    value = _get(params, 'vehicle.added_mass')
    size = len(value) if isinstance(value, Sequence) else -1
    if size == 36:
        ma: np.ndarray = _vector(params, 'vehicle.added_mass', 36).reshape(6, 6)
    else:
        ma = np.diag(_vector(params, 'vehicle.added_mass', 6, ' (diagonal) or 36 (row-major 6x6)'))
    if not np.allclose(ma, ma.T, atol=1e-9):
        raise ModelError('vehicle.added_mass', value, 'must be symmetric')
    if np.linalg.eigvalsh(ma)[0] < -1e-9:
        raise ModelError('vehicle.added_mass', value, 'must be positive semi-definite')
    return ma


def _directions(params: Mapping[str, Any], count: int) -> FloatArray:
    name = 'thrusters.directions'
    dirs = _points(params, name, count, 'thrusters')
    norms = np.linalg.norm(dirs, axis=1)
    for j, n in enumerate(norms):
        if n < 1e-9:
            raise ModelError(name, dirs.tolist(), f'thruster {j + 1} has a zero direction')
        if abs(n - 1.0) > _UNIT_TOLERANCE:
            warnings.warn(f'{name}: thruster {j + 1} direction has norm {n:.6g}; normalised',
                          stacklevel=3)
    return dirs / norms[:, None]


def model_from_parameters(params: Mapping[str, Any]) -> HctRovModel:
    """Validate dotted parameters (as a node or `read_parameters_file` has them) into a model.

    Raises:
        ModelError: naming the first parameter that is missing, malformed or non-physical.
    """
    frame_id = _get(params, 'frame_id')
    if not isinstance(frame_id, str) or not frame_id:
        raise ModelError('frame_id', frame_id, 'expected a non-empty frame name')

    cable_names = _names(params, 'cables.names')
    m = len(cable_names)
    anchors = _points(params, 'cables.anchors', m, 'cables')
    attachments = _points(params, 'cables.attachments', m, 'cables')
    t_min, t_max = _limits(params, 'cables.tension_min', 'cables.tension_max', m, 'cable')
    if np.any(t_min < 0):
        raise ModelError('cables.tension_min', t_min.tolist(), 'a cable cannot push: must be >= 0')
    for i in range(m):
        for k in range(i):
            if np.linalg.norm(anchors[i] - anchors[k]) < 1e-6:
                raise ModelError('cables.anchors', anchors.tolist(),
                                 f'cables {k + 1} and {i + 1} share an anchor')

    if m >= 3:
        spread = anchors - anchors.mean(axis=0)
        if np.linalg.matrix_rank(spread, tol=1e-6) < 2:
            raise ModelError('cables.anchors', anchors.tolist(), 'the anchors are collinear: '
                             'the cables cannot hold the vehicle across that line')

    thruster_names = _names(params, 'thrusters.names')
    shared = sorted(set(cable_names) & set(thruster_names))
    if shared:
        raise ModelError('thrusters.names', list(thruster_names),
                         f'{", ".join(shared)} also names a cable: every actuator needs its own '
                         'name (masks, /diagnostics and the messages go by name)')
    p = len(thruster_names)
    if p == 0 and m == 0:
        raise ModelError('thrusters.names', [], 'the vehicle has neither cables nor thrusters')
    positions = _points(params, 'thrusters.positions', p, 'thrusters')
    directions = _directions(params, p)
    f_min, f_max = _limits(params, 'thrusters.force_min', 'thrusters.force_max', p, 'thruster')
    if np.any(f_min > 0) or np.any(f_max < 0):
        bad = 'thrusters.force_min' if np.any(f_min > 0) else 'thrusters.force_max'
        raise ModelError(bad, (f_min if bad.endswith('min') else f_max).tolist(),
                         'each thruster must be able to give 0 N (force_min <= 0 <= force_max): '
                         'the safe hold stops them')
    # The wrench map's rank does not depend on the pose, so check it in the body frame.
    wt = np.vstack([directions.T, np.cross(positions, directions).T]) if p else np.zeros((6, 0))
    rank = int(np.linalg.matrix_rank(wt, tol=1e-6))
    if rank < 6:
        raise ModelError('thrusters.directions', directions.tolist(),
                         f'the thrusters span only {rank} of the 6 wrench axes; the vehicle '
                         'must be fully actuated by thrusters alone (rov mode)')

    mass = _number(params, 'vehicle.mass', positive=True)
    vehicle = Vehicle(
        mass=mass,
        inertia=_inertia(params),
        gripper=_vector(params, 'vehicle.gripper', 3),
        displaced_mass=_number(params, 'vehicle.displaced_mass', nonnegative=True)
        if 'vehicle.displaced_mass' in params else mass,
        com=_vector(params, 'vehicle.com', 3),
        cob=_vector(params, 'vehicle.cob', 3),
        added_mass=_added_mass(params),
        damping_linear=_vector(params, 'vehicle.damping_linear', 6),
        damping_quadratic=_vector(params, 'vehicle.damping_quadratic', 6),
    )
    for name in ('vehicle.damping_linear', 'vehicle.damping_quadratic'):
        if np.any(_vector(params, name, 6) < 0):
            raise ModelError(name, params.get(name), 'damping must be >= 0 (it cannot add energy)')

    model = HctRovModel(
        frame_id=frame_id,
        cables=CableSet(cable_names, anchors, attachments, t_min, t_max,
                        _per_cable(params, 'cables.encoder_offsets', m),
                        _per_cable(params, 'cables.load_cell_bias', m),
                        _per_cable(params, 'cables.load_cell_scale', m)),
        thrusters=ThrusterSet(thruster_names, positions, directions, f_min, f_max, wt),
        vehicle=vehicle,
        gravity=_number(params, 'environment.gravity', nonnegative=True),
        water=Water(density=_number(params, 'environment.water_density', positive=True),
                    surface_height=_number(params, 'environment.surface_height'),
                    surface_pressure=_number(params, 'environment.surface_pressure',
                                             positive=True),
                    gravity=_number(params, 'environment.gravity', nonnegative=True)),
        home=_vector(params, 'mission.home', 6, ' [X, Y, Z, roll, pitch, yaw]'),
        parameters=dict(params),
        imu_heading_offset=_imu_heading(params),
    )
    home = model.home
    R = pin.rpy.rpyToMatrix(*home[3:])
    below = [cable_names[i] for i in range(m)
             if anchors[i, 2] <= (home[:3] + R @ attachments[i])[2]]
    if below:
        raise ModelError('cables.anchors', anchors.tolist(), f'the anchor of {", ".join(below)} '
                         'is not above its attachment at mission.home: a cable can only pull '
                         'the vehicle up toward its anchor')
    for arr in (anchors, attachments, positions, directions, t_min, t_max, f_min, f_max, wt):
        arr.setflags(write=False)
    return model

"""Static capacity: the payload a set of healthy actuators can hold at a pose.

The available wrench set of the healthy actuators at a pose is the zonotope

    A = { W_c t + W_t f :  t_min <= t <= t_max,  f_min <= f <= f_max }

(a lost cable leaves it, a lost thruster gives 0 N). A payload of mass in water m [kg] at the
gripper is held statically when the wrench the actuators must give,

    w(m) = w0 + m d,   d = g [z ; (R r_gripper) x z],

lies in A shrunk by the disturbance box D (every corner of D held too: A minus D, Minkowski).
w0 is the empty vehicle's weight and buoyancy (with the model's COM and COB), plus any extra
wrench the caller adds (a plan's accelerations). The set of such m is an interval
[min_payload_kg, max_payload_kg].

The method is hyperplane shifting in the compiled core (native/capacity.hpp): one QR per
5-column subset of [W_c W_t] and pose gives A's facets, and every fault case reuses them. An
LP (scipy's HiGHS, `lp_payload`) is the independent reference; it also answers the rare pose
at which the healthy columns do not span R^6 (the hyperplane form is then incomplete).

The capacity margin is CASPR's CapacityMarginMetric: the signed distance from w(payload) to
the nearest facet of A [N and N m taken alike], positive inside.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from hct_rov_control.arrays import Vector
from hct_rov_control import _native
from hct_rov_control.dynamics import NO_PAYLOAD, Payload, static_load
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import rotation
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray
_Z = np.array([0.0, 0.0, 1.0])
NOMINAL = 'nominal'


def actuator_names(model: HctRovModel) -> tuple[str, ...]:
    """Cables, then thrusters: the columns of [W_c W_t]."""
    return model.cables.names + model.thrusters.names


def check_actuators(model: HctRovModel, names: Iterable[str], field: str) -> tuple[str, ...]:
    """`names` as a tuple, each a cable or thruster of the model.

    Raises:
        ModelError: naming the field, the unknown name and the nearest known one.
    """
    known = actuator_names(model)
    out = []
    for name in names:
        if name not in known:
            near = difflib.get_close_matches(str(name), known, n=1)
            hint = f'did you mean {near[0]}? ' if near else ''
            raise ModelError(field, name, f'unknown actuator; {hint}known: {", ".join(known)}')
        if name not in out:
            out.append(name)
    return tuple(out)


@dataclass(frozen=True)
class FaultCase:
    """One set of lost actuators. `name` is "nominal" or the lost names joined by "+"."""

    lost: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return '+'.join(self.lost) if self.lost else NOMINAL

    @property
    def fault(self) -> str | None:
        """The case as the JSON outputs give it: None for nominal."""
        return self.name if self.lost else None


def fault_cases(model: HctRovModel, faults: str = 'single',
                disabled: Sequence[str] = ()) -> list[FaultCase]:
    """Nominal first, then (`faults`) "none", "single": each healthy actuator lost alone, or
    "pairs": also each pair. `disabled` actuators are lost in every case (a declared failure),
    and not counted among the faults."""
    if faults not in ('none', 'single', 'pairs'):
        raise ModelError('faults', faults, 'expected "none", "single" or "pairs"')
    disabled = check_actuators(model, disabled, 'disabled_actuators')
    healthy = [n for n in actuator_names(model) if n not in disabled]
    cases = [FaultCase(disabled)]
    if faults in ('single', 'pairs'):
        cases += [FaultCase(disabled + (n,)) for n in healthy]
    if faults == 'pairs':
        cases += [FaultCase(disabled + pair) for pair in itertools.combinations(healthy, 2)]
    return cases


@dataclass(frozen=True)
class Limit:
    """An actuator at a bound on the facet that limits the payload."""

    name: str
    bound: str      #: "max" or "min"
    value: float    #: the bound [N]


@dataclass(frozen=True)
class CaseCapacity:
    """The capacity of one fault case at one pose.

    Attributes:
        case: the lost actuators.
        max_payload_kg: the largest mass in water at the gripper held [kg]; None when no mass
            is (the vehicle cannot even hold itself, or the pose is out of reach).
        min_payload_kg: the smallest [kg] (negative: a buoyant object would do), or None.
        margin: the capacity margin at the asked payload [N, N m]; negative outside.
        limiting: the actuators at a bound when carrying max_payload_kg.
        method: "hyperplane shifting" or "lp".
    """

    case: FaultCase
    max_payload_kg: float | None
    min_payload_kg: float | None
    margin: float
    limiting: tuple[Limit, ...]
    method: str

    def holds(self, payload_kg: float) -> bool:
        """The payload [kg] lies in the interval (1e-9 relative slack for rounding)."""
        if self.max_payload_kg is None or self.min_payload_kg is None:
            return False
        slack = 1e-9 * max(1.0, abs(payload_kg))
        return self.min_payload_kg - slack <= payload_kg <= self.max_payload_kg + slack

    def to_json(self) -> dict:
        return {'fault': self.case.fault, 'lost': list(self.case.lost),
                'max_payload_kg': self.max_payload_kg, 'min_payload_kg': self.min_payload_kg,
                'margin': self.margin,
                'limiting': [{'name': x.name, 'bound': x.bound, 'value': x.value}
                             for x in self.limiting],
                'method': self.method}


def static_wrenches(model: HctRovModel, R: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(w0, d) at rotation R: the empty vehicle's static required wrench (weight at the COM,
    buoyancy at the COB) and that of each kilogram in water at the gripper, world axes about
    the body origin [N, N m] and [N/kg, N m/kg]: minus dynamics.static_load's wrench
    [F z; (R v) x z], empty and per kilogram."""
    force, lever = static_load(model, NO_PAYLOAD)
    heavier, lever_heavier = static_load(model, Payload(mass_in_water=1.0))
    w0 = -np.concatenate([force * _Z, np.cross(R @ lever, _Z)])
    d = -np.concatenate([(heavier - force) * _Z, np.cross(R @ (lever_heavier - lever), _Z)])
    return w0, d


def margin_box(values: Vector | None) -> FloatArray:
    """The disturbance box's half widths [FX, FY, FZ, MX, MY, MZ] [N, N m] (6,), each >= 0.

    Raises:
        ModelError: not six finite numbers >= 0.
    """
    r = np.zeros(6) if values is None else np.asarray(values, dtype=float).reshape(-1)
    if r.size != 6 or not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ModelError('margin', r.tolist(),
                         'expected 6 finite half widths >= 0 [N, N, N, N m, N m, N m]')
    return r


class Capacity:
    """The capacity model of one vehicle for a list of fault cases and a disturbance box.

    Args:
        model: the vehicle and pool (bounds, geometry, weight, buoyancy, gripper).
        cases: the fault cases (default: nominal alone).
        margin: the disturbance box's half widths [N, N m] (default: none).
    """

    def __init__(self, model: HctRovModel, cases: Sequence[FaultCase] | None = None,
                 margin: Vector | None = None) -> None:
        self.model = model
        self.cases = list(cases) if cases else [FaultCase()]
        self.margin = margin_box(margin)
        self.names = actuator_names(model)
        self.x_min = np.r_[model.cables.tension_min, model.thrusters.force_min]
        self.x_max = np.r_[model.cables.tension_max, model.thrusters.force_max]
        self.removed = [[self.names.index(n) for n in
                         check_actuators(model, c.lost, 'fault')] for c in self.cases]
        self.core = _native.CapacityCore(self.x_min, self.x_max, self.removed)

    # -- one pose -----------------------------------------------------------------------------

    def at_pose(self, pose: Vector, payload_kg: float = 0.0,
                extra_wrench: FloatArray | None = None) -> list[CaseCapacity]:
        """Every case's capacity at `pose` [m, rad] (6,), the margin at `payload_kg` [kg], with
        `extra_wrench` (6,) [N, N m] (e.g. a plan's inertial terms) added to the static one."""
        pose = np.asarray(pose, dtype=float)
        R = rotation(pose[3:6])
        w0, d = static_wrenches(self.model, R)
        if extra_wrench is not None:
            w0 = w0 + np.asarray(extra_wrench, dtype=float)
        hi, lo, hi_facet, _, full = self.core.evaluate(self.model.geometry, pose[:3], R, w0, d,
                                                       self.margin)
        out = []
        for k, case in enumerate(self.cases):
            margin, _ = self.core.margin(k, w0 + payload_kg * d)
            if full[k]:
                top, bottom = float(hi[k]), float(lo[k])
                limits = self.core.limits(k, int(hi_facet[k]))
                method = 'hyperplane shifting'
            else:
                top, bottom, x = lp_payload(self.model, pose, case.lost, self.margin, w0, d)
                limits = _at_bounds(x, self.x_min, self.x_max, self.removed[k])
                method = 'lp'
            held = math.isfinite(top) and math.isfinite(bottom) and bottom <= top
            limiting = tuple(Limit(self.names[j], 'max' if s > 0 else 'min',
                                   float(self.x_max[j] if s > 0 else self.x_min[j]))
                             for j, s in enumerate(limits) if s != 0) if held else ()
            out.append(CaseCapacity(case, top if held else None, bottom if held else None,
                                    float(margin), limiting, method))
        return out

    # -- a grid -------------------------------------------------------------------------------

    def grid(self, axes: Sequence[FloatArray], rpy: Vector, threads: int = 1
             ) -> tuple[FloatArray, int]:
        """max_payload_kg (cases, nx, ny, nz) [kg] over the grid of positions `axes` (x, y, z
        [m]) at the fixed orientation `rpy` [rad], NaN where no payload is held, and the count
        of cells the LP answered (healthy columns not spanning R^6)."""
        R = rotation(np.asarray(rpy, dtype=float))
        w0, d = static_wrenches(self.model, R)
        X, Y, Zs = np.meshgrid(*axes, indexing='ij')
        positions = np.ascontiguousarray(np.stack([X.ravel(), Y.ravel(), Zs.ravel()], axis=1))
        hi, lo, full = self.core.grid(self.model.geometry, R, positions, w0, d, self.margin,
                                      max(1, int(threads)))
        hi, lo = np.array(hi), np.array(lo)
        for k, i in zip(*np.nonzero(~np.asarray(full))):
            pose = np.r_[positions[i], rpy]
            hi[k, i], lo[k, i], _ = lp_payload(self.model, pose, self.cases[k].lost,
                                               self.margin, w0, d)
        out = np.where(np.isfinite(hi) & np.isfinite(lo) & (lo <= hi), hi, np.nan)
        shape = (len(self.cases), *(len(a) for a in axes))
        return out.reshape(shape), int(np.count_nonzero(~np.asarray(full)))


class LiveCapacity:
    """The capacity at the vehicle's pose for the actuators believed healthy, as a node asks it
    each time: the core is rebuilt only when the lost set changes."""

    def __init__(self, model: HctRovModel, margin: Vector | None = None) -> None:
        self.model = model
        self.margin = margin_box(margin)
        self._lost: tuple[str, ...] | None = None
        self._capacity: Capacity | None = None

    def at(self, pose: Vector, lost: Sequence[str], payload_kg: float) -> CaseCapacity:
        """The capacity at `pose` [m, rad] without the `lost` actuators, its margin at
        `payload_kg` [kg]."""
        lost = tuple(lost)
        if lost != self._lost or self._capacity is None:
            self._capacity = Capacity(self.model, [FaultCase(lost)], self.margin)
            self._lost = lost
        return self._capacity.at_pose(pose, payload_kg)[0]


def _at_bounds(x: FloatArray | None, x_min: FloatArray, x_max: FloatArray,
               removed: Sequence[int]) -> list[int]:
    if x is None:
        return [0] * len(x_min)
    tol = 1e-6 * (np.abs(x_max - x_min) + 1.0)
    return [0 if j in removed or x_min[j] == x_max[j] else
            (1 if x[j] >= x_max[j] - tol[j] else -1 if x[j] <= x_min[j] + tol[j] else 0)
            for j in range(len(x))]


def lp_payload(model: HctRovModel, pose: Vector, lost: Sequence[str],
               margin: Vector | None, w0: FloatArray | None = None,
               d: FloatArray | None = None) -> tuple[float, float, FloatArray | None]:
    """The payload interval by linear programming (scipy's HiGHS): the independent reference.

    Every corner of the disturbance box gets its own actuator vector, so the LP has
    2^(nonzero half widths) (m + p) + 1 variables. Returns (hi, lo, x at hi) with hi = -inf,
    lo = +inf (and x None) when no payload is held.
    """
    from scipy.optimize import linprog

    from hct_rov_control.kinematics import wrench_matrices

    pose = np.asarray(pose, dtype=float)
    if w0 is None or d is None:
        w0, d = static_wrenches(model, rotation(pose[3:6]))
    _, W_c, W_t = wrench_matrices(model, pose)
    W = np.hstack([W_c, W_t])
    names = actuator_names(model)
    x_min = np.r_[model.cables.tension_min, model.thrusters.force_min]
    x_max = np.r_[model.cables.tension_max, model.thrusters.force_max]
    for name in lost:
        x_min[names.index(name)] = x_max[names.index(name)] = 0.0
    r = margin_box(margin)
    axes = [i for i in range(6) if r[i] > 0]
    corners = [np.zeros(6)]
    if axes:
        corners = []
        for signs in itertools.product((-1.0, 1.0), repeat=len(axes)):
            c = np.zeros(6)
            c[axes] = np.asarray(signs) * r[axes]
            corners.append(c)
    n, K = W.shape[1], len(corners)
    A = np.zeros((6 * K, n * K + 1))
    b = np.zeros(6 * K)
    for k, c in enumerate(corners):
        A[6 * k:6 * k + 6, n * k:n * k + n] = W
        A[6 * k:6 * k + 6, -1] = -d
        b[6 * k:6 * k + 6] = w0 + c
    bounds = [(lo, hi) for _ in corners for lo, hi in zip(x_min, x_max)] + [(None, None)]
    result = []
    for sign in (-1.0, 1.0):  # maximise m, then minimise it
        cost = np.zeros(n * K + 1)
        cost[-1] = sign
        res = linprog(cost, A_eq=A, b_eq=b, bounds=bounds, method='highs')
        if res.status == 2:  # infeasible
            return -math.inf, math.inf, None
        if res.status != 0:
            raise ModelError('capacity', res.message, 'the LP did not solve')
        result.append(res)
    return float(result[0].x[-1]), float(result[1].x[-1]), result[0].x[:n]

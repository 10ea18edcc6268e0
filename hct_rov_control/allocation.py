"""Inverse kinetostatics: split a wanted wrench between cable tensions and thruster forces.

The bounded, weighted QP of the paper (eq. 11-13), with a wrench slack so that a wrench no
actuator set can make gives the closest achievable one instead of no answer. Over
z = [x; s], x = [t; f]:

    min  1/2 x'Hx + 1/2 rho |s|^2 + 1/2 lambda |x - x_prev|^2
    s.t. [W_c W_t] x - s = w,   x_min <= x <= x_max.

One proxsuite dense QP object is kept alive: the Hessian changes only with the weights, the mode
or the masks; each step updates the equality matrix (the pose), its right-hand side (the wrench)
and warm-starts from the previous solution. The step (kinematics, QP, projection into the box)
runs in the compiled core, native/allocation.hpp, on proxsuite's C++ API: around proxsuite's
~10 us solve, numpy and the bindings cost another ~40 us per step from Python.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.optimize import lsq_linear

from hct_rov_control.arrays import Vector
from hct_rov_control import _native
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.model import HctRovModel
from hct_rov_control.parameter_ranges import MAX_WEIGHT, upper
from hct_rov_control.records import fast_init

FloatArray = np.ndarray

#: Solver tolerance; proxsuite's default 1e-3 is far too lax for forces of hundreds of newtons.
EPS_ABS = 1e-9
#: Bounds on the slack, which is free in the formulation; proxsuite wants finite boxes.
_SLACK_BOX = 1e12
#: Feasible steps converge in 2-6 iterations (99 % of random ones within 10 x 15). A wrench
#: far out of reach makes the slack's multiplier rho*|s| ~ 1e11, which proxsuite's augmented
#: Lagrangian needs ~1e4 iterations (50 ms) to reach. Past these caps the step goes to a second QP whose slack weight is
#: `slack_weight_best_effort` (multipliers 1000x smaller: ~15 iterations), and to bounded
#: least squares on the original objective when that one says the wrench is nearly achievable.
MAX_ITER = 10
MAX_ITER_IN = 15
BEST_EFFORT_MAX_ITER = 200
BEST_EFFORT_MAX_ITER_IN = 50


class Mode(str, Enum):
    """Which actuators carry the wrench."""

    HCT = 'hct'  #: cables and thrusters
    ROV = 'rov'  #: thrusters only, cables commanded slack


class Status(str, Enum):
    OK = 'ok'
    SATURATED = 'saturated'                        #: an actuator sits at a capacity limit
    INFEASIBLE_BEST_EFFORT = 'infeasible_best_effort'  #: the wanted wrench is out of reach


class SolverError(HctRovError):
    """proxsuite did not solve the allocation QP (a numerical failure, not infeasibility)."""

    def __init__(self, status: str, iterations: int) -> None:
        self.status = status
        self.iterations = iterations
        super().__init__(f'allocation QP not solved: {status} after {iterations} iterations')

    def __reduce__(self):  # pickles, as every error of the tree does
        return type(self), (self.status, self.iterations)




@dataclass(frozen=True)
class AllocationSettings:
    """Weights and tolerances of the allocation QP.

    Attributes:
        cable_weight: H diagonal for each cable [1/N^2 scale] (m,).
        thruster_weight: H diagonal for each thruster (p,); well above the cables' so that the
            cables carry the load.
        slack_weight: rho, the price of wrench error; large.
        slack_weight_best_effort: rho of the second QP that answers wrenches out of reach; its
            closest wrench is within about |x'H| / rho_be of the exact one (~1 N at 1e5).
        smoothing_weight: lambda, pull toward the previous solution (0 disables it).
        wrench_tolerance: largest wrench error component for which the wanted wrench counts as
            achieved [N, N m]. The slack of a feasible solve is about (multiplier / rho), about
            1e-5 with the default rho: lower rho only together with a larger tolerance.
    """

    cable_weight: FloatArray
    thruster_weight: FloatArray
    slack_weight: float = 1e8
    slack_weight_best_effort: float = 1e5
    smoothing_weight: float = 0.0
    wrench_tolerance: float = 1e-3

    @staticmethod
    def from_parameters(model: HctRovModel, params: Mapping[str, Any]) -> 'AllocationSettings':
        """Read `allocation.*` parameters (scalars or per-actuator lists); defaults as in the paper."""
        def weights(name: str, count: int, default: float) -> FloatArray:
            value = params.get(name, default)
            try:
                arr = np.atleast_1d(np.asarray(value, dtype=float))
            except (TypeError, ValueError):
                raise ModelError(name, value, 'expected a scalar or a list of weights') from None
            if arr.size == 1:
                arr = np.full(count, arr[0])
            if arr.size != count:
                raise ModelError(name, value, f'expected a scalar or {count} weights, got {arr.size}')
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > MAX_WEIGHT):
                raise ModelError(name, value, f'weights must be in (0, {MAX_WEIGHT:g}]')
            return arr

        def scalar(name: str, default: float, lowest: float, top: float = MAX_WEIGHT) -> float:
            value = params.get(name, default)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not np.isfinite(value) or value < lowest or value > top:
                raise ModelError(name, value, f'expected a finite number in [{lowest:g}, {top:g}]')
            return float(value)

        return AllocationSettings(
            cable_weight=weights('allocation.cable_weight', model.m, 1.0),
            thruster_weight=weights('allocation.thruster_weight', model.p, 100.0),
            slack_weight=scalar('allocation.slack_weight', 1e8, 1.0),
            slack_weight_best_effort=scalar('allocation.slack_weight_best_effort', 1e5, 1.0),
            smoothing_weight=scalar('allocation.smoothing_weight', 0.0, 0.0),
            wrench_tolerance=scalar('allocation.wrench_tolerance', 1e-3, 0.0,
                                    upper('allocation.wrench_tolerance')),
        )


@fast_init
@dataclass(frozen=True)
class Allocation:
    """One allocation step.

    Attributes:
        tensions: cable tensions [N] (m,); 0 for disabled cables and in rov mode.
        thrusts: thruster forces [N] (p,); 0 for disabled thrusters.
        cable_lengths: cable lengths at the pose (inverse kinematics) [m] (m,).
        wrench_wanted, wrench_achieved, wrench_error: world axes, moment about the body origin
            [N, N m] (6,); error = wanted - achieved.
        status: ok, saturated or infeasible_best_effort.
        saturated: names of actuators at a capacity limit (t_max, f_min, f_max).
        disabled: names of disabled actuators (masks, or the cables in rov mode).
        solve_time: proxsuite solve wall time [s].
        iterations: proxsuite iterations.
        max_bound_violation: largest excursion of the raw solution beyond a bound [N], before
            it is projected back into the box.
        solver: 'proxsuite'; 'proxsuite_best_effort' when the wrench was out of reach and the
            second QP answered; 'bvls' when bounded least squares did.
    """

    mode: Mode
    tensions: FloatArray
    thrusts: FloatArray
    cable_lengths: FloatArray
    wrench_wanted: FloatArray
    wrench_achieved: FloatArray
    wrench_error: FloatArray
    status: Status
    saturated: tuple[str, ...]
    disabled: tuple[str, ...]
    solve_time: float
    iterations: int
    max_bound_violation: float
    solver: str = 'proxsuite'

    @property
    def forces(self) -> FloatArray:
        """x = [t; f] [N] (m + p,)."""
        return np.concatenate((self.tensions, self.thrusts))

    def as_dict(self) -> dict[str, Any]:
        return {
            'mode': self.mode.value, 'status': self.status.value,
            'tensions': self.tensions.tolist(), 'thrusts': self.thrusts.tolist(),
            'cable_lengths': self.cable_lengths.tolist(),
            'wanted_wrench': self.wrench_wanted.tolist(),
            'achieved_wrench': self.wrench_achieved.tolist(),
            'wrench_error': self.wrench_error.tolist(),
            'saturated': list(self.saturated), 'disabled': list(self.disabled),
            'solve_time_s': self.solve_time, 'iterations': self.iterations,
            'solver': self.solver,
        }


class Allocator:
    """The allocation QP for one model, kept alive across steps.

    Args:
        model: the vehicle and pool.
        settings: weights and tolerances (default: `AllocationSettings.from_parameters(model, {})`).
        mode: hct or rov.
    """

    def __init__(self, model: HctRovModel, settings: AllocationSettings | None = None,
                 mode: Mode | str = Mode.HCT) -> None:
        self.model = model
        self.settings = settings or AllocationSettings.from_parameters(model, {})
        self._m, self._p = model.m, model.p
        self._n = self._m + self._p
        self._names = model.cables.names + model.thrusters.names
        self._mode = Mode(mode)
        self._enabled: np.ndarray = np.ones(self._n, dtype=bool)
        self._limits: dict[str, tuple[float, float]] = {}
        self._x_min_model = np.r_[model.cables.tension_min, model.thrusters.force_min]
        self._x_max_model = np.r_[model.cables.tension_max, model.thrusters.force_max]
        self._core: _native.AllocationCore = None  # (built by _rebuild, below)
        self._x_prev: np.ndarray = np.zeros(self._n)
        self._rebuild()

    # -- configuration ------------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        return self._mode

    def set_mode(self, mode: Mode | str) -> None:
        self._mode = Mode(mode)
        self._rebuild()

    def set_settings(self, settings: AllocationSettings) -> None:
        self.settings = settings
        self._rebuild()

    def set_enabled(self, name: str, enabled: bool) -> None:
        """Enable or disable one actuator (a failed thruster, a broken cable) by name."""
        if name not in self._names:
            raise ModelError('actuator', name, f'unknown actuator; known: {", ".join(self._names)}')
        self._enabled[self._names.index(name)] = enabled
        self._rebuild()

    def set_disabled(self, names: Iterable[str],
                     limits: Mapping[str, tuple[float, float]] | None = None) -> None:
        """Disable exactly these actuators and enable all others; `limits` narrows the bounds
        of some enabled ones to (low, high) [N] inside their own (an actuator on trial)."""
        names, limits = list(names), dict(limits or {})
        unknown = [n for n in [*names, *limits] if n not in self._names]
        if unknown:
            raise ModelError('actuator', unknown, f'unknown actuator; known: {", ".join(self._names)}')
        enabled = np.array([n not in names for n in self._names])
        if np.array_equal(enabled, self._enabled) and limits == self._limits:
            return  # nothing changed: keep the QP (and its warm start)
        self._enabled, self._limits = enabled, limits
        self._rebuild()

    @property
    def disabled(self) -> tuple[str, ...]:
        active = self._active()
        return tuple(n for n, a in zip(self._names, active) if not a)

    def _active(self) -> np.ndarray:
        active = self._enabled.copy()
        if self._mode is Mode.ROV:
            active[: self._m] = False
        return active

    def _rebuild(self) -> None:
        """A fresh QP over the active actuators only (on mode, mask or weight changes).

        Disabled actuators leave the QP rather than getting equal bounds: proxsuite's box
        handling returns NaN for l == u.
        """
        s = self.settings
        active = self._active()
        self._cols = np.flatnonzero(active)
        k = len(self._cols)
        self._x_min = np.where(active, self._x_min_model, 0.0)
        self._x_max = np.where(active, self._x_max_model, 0.0)
        narrowed = np.zeros(self._n, dtype=bool)
        for name, (low, high) in self._limits.items():
            i = self._names.index(name)
            if active[i]:
                self._x_min[i] = np.clip(low, self._x_min_model[i], self._x_max_model[i])
                self._x_max[i] = np.clip(high, self._x_min[i], self._x_max_model[i])
                narrowed[i] = True
        self._box_min = np.r_[self._x_min[self._cols], np.full(6, -_SLACK_BOX)]
        self._box_max = np.r_[self._x_max[self._cols], np.full(6, _SLACK_BOX)]
        weights = np.r_[s.cable_weight, s.thruster_weight][self._cols] + s.smoothing_weight
        self._H = np.diag(np.r_[weights, np.full(6, s.slack_weight)])
        self._g = np.zeros(k + 6)
        self._disabled_names = tuple(n for n, a in zip(self._names, active) if not a)
        # The exact fallback's stacked least squares:
        # rho |A x - w|^2 + x'Hx = |[sqrt(rho) A; H^1/2] x - [sqrt(rho) w; 0]|^2.
        self._sqrt_h = np.sqrt(weights)
        # The best-effort QP's slack on an achievable wrench is at most about
        # (largest multiplier) / rho_be ~ max(H) max|x| / rho_be: below that, "out of reach"
        # is not established and the exact least squares decides.
        bound = np.max(np.abs(np.r_[self._x_min, self._x_max])) if k else 0.0
        self._best_effort_resolution = max(float(weights.max(initial=0.0)) * bound /
                                           s.slack_weight_best_effort, s.wrench_tolerance)
        self._core = _native.AllocationCore(
            self.model.geometry, self._cols.tolist(), self._x_min, self._x_max,
            near=1e-6 * np.maximum(self._x_max_model - self._x_min_model, 1.0),
            # A band narrowed on purpose is not the actuator's capacity.
            low_is_capacity=active & ~narrowed & (np.arange(self._n) >= self._m),  # thrusters
            high_is_capacity=active & ~narrowed, H_diag=np.diag(self._H),
            H_best_effort_diag=np.r_[weights, np.full(6, s.slack_weight_best_effort)],
            lb=self._box_min, ub=self._box_max, caps=[MAX_ITER, MAX_ITER_IN],
            best_effort_caps=[BEST_EFFORT_MAX_ITER, BEST_EFFORT_MAX_ITER_IN], eps_abs=EPS_ABS)
        self._x_prev = np.clip(self._x_prev, self._x_min, self._x_max)

    # -- solving ------------------------------------------------------------------------------

    def solve(self, pose: Vector | FloatArray | pin.SE3,
              wrench: Vector | FloatArray) -> Allocation:
        """Allocate `wrench` (world axes, moment about the body origin [N, N m]) at `pose`: (6,)
        [X, Y, Z, roll, pitch, yaw], or the placement oMb itself (no round trip through
        the angles)."""
        wrench = np.asarray(wrench, dtype=float)
        lam = self.settings.smoothing_weight
        if lam > 0.0:
            self._g[: len(self._cols)] = -lam * self._x_prev[self._cols]
        if isinstance(pose, pin.SE3):
            solved, iterations, solve_time, settled = self._core.step_at(
                pose.translation, pose.rotation, wrench, self._g)
        else:
            solved, iterations, solve_time, settled = self._core.step(pose, wrench, self._g)
        solver = 'proxsuite'
        if not solved:
            solver, settled, more, more_time = self._fallback(wrench)
            iterations += more
            solve_time += more_time
        packed, max_error, violation, at_capacity = settled
        n = self._n
        x = packed[:n]
        self._x_prev = x
        saturated = tuple([self._names[i] for i in at_capacity]) if at_capacity else ()
        if max_error > self.settings.wrench_tolerance:
            status = Status.INFEASIBLE_BEST_EFFORT
        elif saturated:
            status = Status.SATURATED
        else:
            status = Status.OK
        return Allocation(
            mode=self._mode, tensions=x[: self._m], thrusts=x[self._m:],
            cable_lengths=packed[n + 12:], wrench_wanted=wrench,
            wrench_achieved=packed[n:n + 6], wrench_error=packed[n + 6:n + 12], status=status,
            saturated=saturated, disabled=self._disabled_names, solve_time=solve_time,
            iterations=iterations, max_bound_violation=violation, solver=solver)

    def _fallback(self, wrench: FloatArray) -> tuple[str, tuple, int, float]:
        """The primary QP did not converge (a wrench out of reach), or nothing is active."""
        core = self._core
        k = len(self._cols)
        if k == 0:  # every actuator disabled or failed: nothing to allocate, all of it missing
            return 'none', core.settle(np.zeros(0), wrench), 0, 0.0
        solved, z, iterations, solve_time = core.best_effort(wrench, self._g)
        solver = 'proxsuite_best_effort'
        near = solved and np.max(np.abs(z[k:])) <= self._best_effort_resolution
        if not solved or near:
            # Nearly achievable (or no answer): the exact objective by least squares, so
            # that "achieved" is not misreported as "best effort".
            t0 = time.perf_counter()
            z = self._least_squares(core.W[:, self._cols], wrench)
            solve_time += time.perf_counter() - t0
            solver = 'bvls'
        return solver, core.settle(z[:k], wrench), iterations, solve_time

    def _least_squares(self, A_x: FloatArray, wrench: FloatArray) -> FloatArray:
        """The same objective with the slack eliminated, by bounded-variable least squares."""
        s = self.settings
        cols = self._cols
        root_rho = np.sqrt(s.slack_weight)
        M = np.vstack([root_rho * A_x, np.diag(self._sqrt_h)])
        rhs = np.r_[root_rho * wrench, np.zeros(len(cols))]
        if s.smoothing_weight > 0.0:
            rhs[6:] = s.smoothing_weight * self._x_prev[cols] / self._sqrt_h
        sol = lsq_linear(M, rhs, bounds=(self._x_min[cols], self._x_max[cols]), method='bvls',
                         tol=1e-12, max_iter=50 * len(cols))
        if not sol.success:
            raise SolverError(f'bvls: {sol.message}', int(sol.nit))
        return sol.x

    # -- the identical QP, for independent solvers --------------------------------------------

    def qp_matrices(self, W_c: FloatArray, W_t: FloatArray, wrench: FloatArray
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(H, g, A, b, lb, ub) of the QP that `solve` hands to proxsuite at these W_c, W_t, over
        z = [x_active; s]; `active_columns` maps z's first entries back to [t; f]."""
        A = np.hstack([np.hstack([W_c, W_t])[:, self._cols], -np.eye(6)])
        return (self._H.copy(), self._g.copy(), A, np.asarray(wrench, dtype=float).copy(),
                self._box_min.copy(), self._box_max.copy())

    @property
    def active_columns(self) -> FloatArray:
        """Indices into [t; f] of the actuators in the QP."""
        return self._cols.copy()

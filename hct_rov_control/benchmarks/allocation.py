"""`hct-rov bench allocation`: our allocator against the alternatives, on one problem set.

Every method gets the same (pose, wrench) sequence and its time includes the kinematics it
needs. The QP methods solve the identical QP (`Allocator.qp_matrices`); SLSQP minimises the same
objective; the pseudo-inverse baselines are what UUV Simulator / Plankton and auv_controllers do
(thrusters only, a constant allocation matrix, then clipping), plus the same idea applied to the
hybrid [W_c W_t].
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hct_rov_control.allocation import Allocator, Status
from hct_rov_control.dynamics import Payload, payload_wrench
from hct_rov_control.kinematics import rotation, wrench_matrices
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray


@dataclass(frozen=True)
class Problem:
    pose: FloatArray
    wrench: FloatArray
    kind: str  #: mission, random_feasible or random_infeasible


def _mission(model: HctRovModel, count: int) -> list[Problem]:
    """The paper's mission at 100 Hz-like spacing: down and up with 15 kg, then with 250 kg."""
    goal = model.home.copy()
    goal[2] -= 1.0
    legs = [(model.home, goal, 15.0), (goal, model.home, 15.0),
            (model.home, goal, 250.0), (goal, model.home, 250.0)]
    per_leg = count // len(legs)
    out = []
    for start, end, kg in legs:
        for k in range(per_leg):
            tau = k / (per_leg - 1)
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            pose = start + (end - start) * s
            out.append(Problem(pose, -payload_wrench(model, rotation(pose[3:]), Payload(kg)),
                               'mission'))
    return out


def problem_set(model: HctRovModel, size: int = 10_000, seed: int = 0) -> list[Problem]:
    """60 % along the paper's mission (15 and 250 kg), 30 % random feasible problems around the
    workspace, 10 % random infeasible ones; feasibility as our allocator judges it."""
    rng = np.random.default_rng(seed)
    problems = _mission(model, int(size * 0.6))
    judge = Allocator(model)
    want = {'random_feasible': int(size * 0.3), 'random_infeasible': size - len(problems) - int(size * 0.3)}
    have = {'random_feasible': 0, 'random_infeasible': 0}
    while any(have[k] < want[k] for k in want):
        pose = model.home.copy()
        pose[:3] += rng.uniform([-0.6, -0.9, -0.9], [0.6, 0.9, 0.0])
        pose[3:5] = rng.uniform(-0.1, 0.1, 2)
        pose[5] += rng.uniform(-0.4, 0.4)
        scale = 30.0 if have['random_feasible'] < want['random_feasible'] else 1500.0
        w = -payload_wrench(model, rotation(pose[3:]), Payload(rng.uniform(0, 150))) + \
            rng.normal(size=6) * np.r_[scale, scale, scale, scale / 5, scale / 5, scale / 5]
        kind = 'random_infeasible' if judge.solve(pose, w).status is \
            Status.INFEASIBLE_BEST_EFFORT else 'random_feasible'
        if have[kind] < want[kind]:
            problems.append(Problem(pose, w, kind))
            have[kind] += 1
    return problems


@dataclass
class MethodResult:
    times: list[float]
    x: list[FloatArray]


def _qp_data(model: HctRovModel, allocator: Allocator, pose: FloatArray, wrench: FloatArray):
    _, W_c, W_t = wrench_matrices(model, pose)
    return allocator.qp_matrices(W_c, W_t, wrench)


def methods(model: HctRovModel) -> dict[str, Callable[[Problem], FloatArray]]:
    """name -> one allocation step returning x = [t; f]; each keeps its own state."""
    import qpsolvers
    from scipy.optimize import minimize

    ours = Allocator(model)
    reference = Allocator(model)  # only to build the identical QP for the others
    n = model.m + model.p
    cols = reference.active_columns

    def hct_rov(pr: Problem) -> FloatArray:
        a = ours.solve(pr.pose, pr.wrench)
        return a.forces

    def qpsolvers_with(solver: str) -> Callable[[Problem], FloatArray]:
        def step(pr: Problem) -> FloatArray:
            H, g, A, b, lb, ub = _qp_data(model, reference, pr.pose, pr.wrench)
            z = qpsolvers.solve_qp(H, g, A=A, b=b, lb=lb, ub=ub, solver=solver)
            x = np.full(n, np.nan)
            if z is not None:
                x[cols] = z[:len(cols)]
            return x
        return step

    last = {'z': None}

    def scipy_slsqp(pr: Problem) -> FloatArray:
        H, g, A, b, lb, ub = _qp_data(model, reference, pr.pose, pr.wrench)
        z0 = last['z'] if last['z'] is not None else np.clip(np.zeros(len(g)), lb, ub)
        res = minimize(lambda z: 0.5 * z @ H @ z + g @ z, z0, jac=lambda z: H @ z + g,
                       method='SLSQP', bounds=list(zip(lb, np.minimum(ub, 1e6))),
                       constraints=[{'type': 'eq', 'fun': lambda z: A @ z - b,
                                     'jac': lambda z: A}],
                       options={'maxiter': 200, 'ftol': 1e-12})
        last['z'] = res.x
        return res.x[:n]

    # UUV Simulator / auv_controllers: a constant body-frame thruster allocation matrix, its
    # pseudo-inverse once, then per step the body wrench through it and a clip.
    T_pinv = np.linalg.pinv(model.thrusters.body_wrench)
    f_lo, f_hi = model.thrusters.force_min, model.thrusters.force_max

    def pinv_clip_thrusters(pr: Problem) -> FloatArray:
        R = rotation(pr.pose[3:])
        w_body = np.r_[R.T @ pr.wrench[:3], R.T @ pr.wrench[3:]]
        return np.r_[np.zeros(model.m), np.clip(T_pinv @ w_body, f_lo, f_hi)]

    x_lo = np.r_[model.cables.tension_min, f_lo]
    x_hi = np.r_[model.cables.tension_max, f_hi]
    weights = np.r_[np.ones(model.m), np.full(model.p, 10.0)]

    def pinv_clip_hybrid(pr: Problem) -> FloatArray:
        _, W_c, W_t = wrench_matrices(model, pr.pose)
        W = np.hstack([W_c, W_t]) / weights  # weighted pseudo-inverse
        return np.clip(np.linalg.pinv(W) @ pr.wrench / weights, x_lo, x_hi)

    return {
        'hct_rov': hct_rov,
        'qpsolvers_quadprog': qpsolvers_with('quadprog'),
        'qpsolvers_daqp': qpsolvers_with('daqp'),
        'scipy_slsqp': scipy_slsqp,
        'pinv_clip_thrusters': pinv_clip_thrusters,
        'pinv_clip_hybrid': pinv_clip_hybrid,
    }


def _time_steps(steps: dict[str, Callable[[Problem], FloatArray]], problems: list[Problem],
                slsqp_every: int, interleaved: bool) -> dict[str, MethodResult]:
    """Each method's step on every problem (SLSQP on every `slsqp_every`-th), timed one by one:
    interleaved problem by problem, or each method through the whole set on its own."""
    results = {name: MethodResult([], []) for name in steps}
    order = [[(i, name) for name in steps] for i in range(len(problems))] if interleaved else \
        [[(i, name) for i in range(len(problems))] for name in steps]
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # SLSQP's "clipping to bounds"
        for block in order:
            for i, name in block:
                if name == 'scipy_slsqp' and i % slsqp_every:
                    continue
                t0 = time.perf_counter()
                x = steps[name](problems[i])
                results[name].times.append(time.perf_counter() - t0)
                results[name].x.append(x)
    return results


def run(model: HctRovModel, size: int = 10_000, slsqp_every: int = 10) -> dict:
    """Run every method; SLSQP (milliseconds per solve) on every `slsqp_every`-th problem.

    The figures are from the interleaved run, so that machine noise hits every method alike;
    `median_us_alone` is each method's median when it runs through the set on its own, with
    its data kept in the caches between steps as in a tight loop.
    """
    problems = problem_set(model, size)
    feasible = np.array([p.kind != 'random_infeasible' for p in problems])
    kinds = np.array([p.kind for p in problems])
    x_lo = np.r_[model.cables.tension_min, model.thrusters.force_min]
    x_hi = np.r_[model.cables.tension_max, model.thrusters.force_max]
    # The thrusters-only baseline leaves the cables at 0, outside the hybrid box by design.
    thr_lo, thr_hi = np.r_[np.zeros(model.m), model.thrusters.force_min], \
        np.r_[np.zeros(model.m), model.thrusters.force_max]
    report: dict = {'problems': len(problems), 'feasible': int(feasible.sum()), 'methods': {}}
    # Each method keeps its own warm-start state across the sequence; fresh ones for each run.
    results = _time_steps(methods(model), problems, slsqp_every, interleaved=True)
    alone = _time_steps(methods(model), problems, slsqp_every, interleaved=False)
    for name, res in results.items():
        idx = list(range(0, len(problems), slsqp_every)) if name == 'scipy_slsqp' else \
            list(range(len(problems)))
        subset = [problems[i] for i in idx]
        X = np.array(res.x)
        errors: list[float] = []
        viol: list[float] = []
        for pr, x in zip(subset, X):
            _, W_c, W_t = wrench_matrices(model, pr.pose)
            errors.append(np.max(np.abs(np.hstack([W_c, W_t]) @ x - pr.wrench)))
            lo, hi = (x_lo, x_hi) if name != 'pinv_clip_thrusters' else (thr_lo, thr_hi)
            viol.append(max(np.max(lo - x), np.max(x - hi), 0.0))
        W_err = np.array(errors)
        feas = feasible[idx]
        t_us = np.array(res.times) * 1e6
        by_kind = {kind: float(np.median(t_us[kinds[idx] == kind])) for kind in
                   ('mission', 'random_feasible', 'random_infeasible')}
        report['methods'][name] = {
            'problems': len(subset),
            'median_us': float(np.median(t_us)),
            'p99_us': float(np.percentile(t_us, 99)),
            'max_wrench_error': float(np.nanmax(W_err[feas])) if feas.any() else None,
            'max_bound_violation': float(np.nanmax(viol)),
            'failures': int(np.isnan(X).any(axis=1).sum()),
            'peak_thrust_N': float(np.nanmax(np.abs(X[:, model.m:]))),
            'median_us_by_kind': by_kind,
            'median_us_alone': float(np.median(alone[name].times) * 1e6),
        }
    base = report['methods']['hct_rov']['median_us']
    base_alone = report['methods']['hct_rov']['median_us_alone']
    for entry in report['methods'].values():
        entry['median_ratio_to_hct_rov'] = entry['median_us'] / base
        entry['median_alone_ratio_to_hct_rov'] = entry['median_us_alone'] / base_alone
    return report


def format_table(report: dict) -> str:
    lines = [f'{report["problems"]} problems ({report["feasible"]} feasible), kinematics included',
             '',
             '| method | problems | median [us] | p99 [us] | median / hct_rov | mission / feasible / '
             'infeasible median [us] | alone: median [us], / hct_rov | max wrench error, feasible '
             '[N] | max bound violation [N] | peak thrust [N] |',
             '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    for name, e in report['methods'].items():
        err = e['max_wrench_error']
        lines.append(f'| {name} | {e["problems"]} | {e["median_us"]:.1f} | {e["p99_us"]:.1f} | '
                     f'{e["median_ratio_to_hct_rov"]:.2f} | '
                     + ' / '.join(f'{v:.0f}' for v in e['median_us_by_kind'].values()) + ' | '
                     f'{e["median_us_alone"]:.1f}, {e["median_alone_ratio_to_hct_rov"]:.2f} | '
                     f'{"-" if err is None else f"{err:.2e}"} | {e["max_bound_violation"]:.1e} | '
                     f'{e["peak_thrust_N"]:.1f} |')
    return '\n'.join(lines)

"""`hct-rov bench estimation`: our estimator against scipy.optimize.least_squares.

Both solve the identical weighted problem (`Estimator.residuals`) from the same initial guess:
ours with Levenberg-Marquardt and analytic Jacobians, scipy's "trf" with finite differences
and the same bounds on the tensions and thrusts (as MATLAB's lsqnonlin, the paper's solver,
does by default). Accuracy is against the true pose, with noise-free and noisy measurements.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from hct_rov_control.allocation import Allocator, Status
from hct_rov_control.dynamics import Payload, RigidBody, required_wrench
from hct_rov_control.estimation import Estimator, EstimatorSettings, Measurement
from hct_rov_control.kinematics import cable_geometry, pose_to_se3, se3_to_pose
from hct_rov_control.model import HctRovModel


def _problems(model: HctRovModel, count: int, seed: int):
    """(truth, measurement, initial guess, noisy) tuples; half noise-free, half noisy."""
    rng = np.random.default_rng(seed)
    settings = EstimatorSettings()
    out: list[tuple[Any, ...]] = []
    while len(out) < count:
        truth = model.home.copy()
        truth[:3] += rng.uniform([-0.5, -0.7, -0.9], [0.5, 0.7, 0.0])
        truth[3:5] = rng.uniform(-0.05, 0.05, 2)
        truth[5] += rng.uniform(-0.3, 0.3)
        kg = float(rng.choice([0.0, 15.0, 250.0]))
        tau = required_wrench(RigidBody(model, Payload(kg)), pose_to_se3(truth), np.zeros(6),
                              np.zeros(6))
        alloc = Allocator(model).solve(truth, tau)
        if alloc.status is Status.INFEASIBLE_BEST_EFFORT:
            continue
        noisy = len(out) >= count // 2
        lengths = cable_geometry(model, truth).lengths / (1 + alloc.tensions / settings.axial_stiffness)
        tensions, thrusts, rpy, depth = alloc.tensions, alloc.thrusts, truth[3:], truth[2]
        if noisy:
            lengths = lengths + rng.normal(0, settings.encoder_sigma, model.m)
            tensions = tensions + rng.normal(0, settings.load_cell_sigma, model.m)
            thrusts = thrusts + rng.normal(0, settings.thrust_sigma, model.p)
            rpy = se3_to_pose(pin.SE3(pin.rpy.rpyToMatrix(rpy) @ pin.exp3(
                rng.normal(0, settings.imu_sigma, 3)), np.zeros(3)))[3:]
            depth = depth + rng.normal(0, settings.depth_sigma)
        z = Measurement(lengths, tensions, thrusts, kg, imu_rpy=rpy, depth=depth)
        guess = truth + np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 0.02, 3)]
        out.append((truth, z, guess, noisy))
    return out


def _errors(pose, truth):
    a, b = pose_to_se3(pose), pose_to_se3(truth)
    return (float(np.linalg.norm(a.translation - b.translation)),
            float(np.linalg.norm(pin.log3(b.rotation.T @ a.rotation))))


def _scipy(est: Estimator, z: Measurement, guess):
    model = est.model
    m = model.m
    problem = est.prepare(z)
    oM0 = pose_to_se3(guess)
    x0 = np.r_[np.zeros(6), np.clip(z.tensions, 0, model.cables.tension_max), z.thrusts]
    lo = np.r_[np.full(6, -np.inf), np.zeros(m), model.thrusters.force_min]
    hi = np.r_[np.full(6, np.inf), model.cables.tension_max, model.thrusters.force_max]
    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)

    def fun(v):
        oMb = pin.SE3(pin.exp3(v[3:6]) @ oM0.rotation, oM0.translation + v[:3])
        return est.residuals(problem, oMb, v[6:])[0]

    sol = least_squares(fun, x0, bounds=(lo, hi), method='trf', x_scale='jac',
                        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=2000)
    v = sol.x
    return se3_to_pose(pin.SE3(pin.exp3(v[3:6]) @ oM0.rotation, oM0.translation + v[:3]))


def run(model: HctRovModel, count: int = 200, seed: int = 0) -> dict:
    problems = _problems(model, count, seed)
    ours = Estimator(model)
    reference = Estimator(model)  # its residuals, for scipy
    report: dict = {'problems': len(problems), 'methods': {}}
    results: dict[str, list[tuple[float, ...]]] = {'hct_rov': [], 'scipy_least_squares': []}
    for truth, z, guess, noisy in problems:
        ours.reset(guess)
        t0 = time.perf_counter()
        pose = ours.estimate(z).pose
        results['hct_rov'].append((time.perf_counter() - t0, *_errors(pose, truth), noisy))
        t0 = time.perf_counter()
        pose = _scipy(reference, z, guess)
        results['scipy_least_squares'].append((time.perf_counter() - t0, *_errors(pose, truth),
                                               noisy))
    for name, rows in results.items():
        a = np.array(rows)
        entry: dict[str, Any] = {'median_us': float(np.median(a[:, 0]) * 1e6),
                 'p99_us': float(np.percentile(a[:, 0], 99) * 1e6),
                 'max_position_error_m': float(a[:, 1].max()),
                 'max_angle_error_rad': float(a[:, 2].max())}
        for label, mask in (('noise_free', a[:, 3] == 0), ('noisy', a[:, 3] == 1)):
            entry[label] = {'max_position_error_m': float(a[mask, 1].max()),
                            'max_angle_error_rad': float(a[mask, 2].max()),
                            'rms_position_error_m': float(np.sqrt(np.mean(a[mask, 1] ** 2)))}
        report['methods'][name] = entry
    base = report['methods']['hct_rov']['median_us']
    for entry in report['methods'].values():
        entry['median_ratio_to_hct_rov'] = entry['median_us'] / base
    return report


def format_table(report: dict) -> str:
    lines = [f'{report["problems"]} problems (half noise-free, half with the default sensor '
             'noise), same initial guess (2 cm, 0.02 rad off)', '',
             '| method | median [us] | p99 [us] | median / hct_rov | max error, noise-free [m, rad] '
             '| RMS / max position error, noisy [m] |',
             '| --- | ---: | ---: | ---: | ---: | ---: |']
    for name, e in report['methods'].items():
        nf, ny = e['noise_free'], e['noisy']
        lines.append(f'| {name} | {e["median_us"]:.0f} | {e["p99_us"]:.0f} | '
                     f'{e["median_ratio_to_hct_rov"]:.1f} | {nf["max_position_error_m"]:.1e}, '
                     f'{nf["max_angle_error_rad"]:.1e} | {ny["rms_position_error_m"]:.1e} / '
                     f'{ny["max_position_error_m"]:.1e} |')
    return '\n'.join(lines)

"""Calibrating the rig from a recorded flight (no rclpy): the anchors, the attachments, the
encoders' zero-offsets and the load cells' bias and scale, from every sensor a flight holds.

Geometry. The K poses of the flight are unknowns beside the geometry, and every sample of the
encoders, the IMU and the depth sensor is a residual (a maximum a posteriori estimate, the
survey as a wide prior):

    encoder i:  L_ki = |A_i - p_k - R_k B_i| / (1 + T_ki / EA) + e_i    (taut cables only)
    IMU:        R_imu_k = R_k exp(n_k),  n_k ~ N(0, imu_sigma^2)
    depth:      z_k = p_k,z

4 cables, 3 attitudes and a depth over 6 pose unknowns leave 2 redundant equations per pose:
enough poses, turned and moved enough, fix the 7 m geometry values. The gauge is explicit,
the frame the anchors define: anchor 1's surveyed x and y, and the surveyed bearing from
anchor 1 to anchor 2 (what a survey measures from, exact by definition). The IMU then gives
the vertical, and its heading in that frame is identified (`imu.heading_offset`); the depth
gives the height. One more thing no sensor sees is fixed by the vehicle's drawing: the
attachments' mean height in base_link (raising them and every anchor together changes no
length and no depth). A truth is compared in that gauge (`in_gauge`).

Load cells. In the still samples (the calibrated poses at rest), the tensions the equilibrium
asks for, W_c T + W_t f + w = 0 with the ESC-reported thrusts and the model's weight and
buoyancy, are what the cells read through T_i = (c_i - bias_i) / scale_i: linear in
g_i = 1 / scale_i and h_i = bias_i / scale_i. The bias needs only the equilibrium; the scale
needs each cable's tension to vary across the holds.

A value is written only when the flight determines it: its posterior standard deviation at
most `REQUIRED`; the others keep their input values, and the report says which and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from hct_rov_control.dynamics import Payload, hydrostatic_wrench, payload_wrench
from hct_rov_control.exceptions import HctRovError
from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray

#: What can be calibrated (`hct-rov calibrate --what`).
WHAT = ('anchors', 'attachments', 'encoders', 'load_cells')
#: The prior's standard deviation: five times what a tape-and-level survey leaves, so the
#: flight, not the survey, decides what it determines [m, m, m, N, -].
PRIOR_SD = {'anchors': 0.05, 'attachments': 0.025, 'encoders': 0.025, 'heading': 0.05,
            'load_cell_bias': 25.0, 'load_cell_scale': 0.15}
#: A value the flight determines, and the calibration writes, has a posterior standard
#: deviation of at most this share of its prior's: the flight, not the survey, gave 99 % of
#: what is known of it.
DETERMINED = 0.1
REQUIRED = {key: DETERMINED * sd for key, sd in PRIOR_SD.items()}
#: How tightly the gauge of the attachments' mean height holds [m].
GAUGE_SD = 1e-6
#: Gauss-Newton iterations at most (from the survey, 3 to 6 converge).
MAX_ITERATIONS = 30
#: Fewer usable samples than this determine nothing.
MIN_SAMPLES = 30
#: Fewer still samples than this do not weigh the load cells.
MIN_STILL = 10
#: At rest: below these speeds [m/s, rad/s] between the calibrated poses of the half-windows
#: before and after a sample, STILL_WINDOW [s] in all.
STILL_SPEED, STILL_RATE, STILL_WINDOW = 0.005, 0.01, 0.2


class CalibrationRefused(HctRovError):
    """The flight cannot determine what was asked; `missing` names what it lacks."""

    def __init__(self, missing: list[str]) -> None:
        self.missing = missing
        super().__init__('calibration refused: ' + '; '.join(missing))


@dataclass(frozen=True)
class FlightSamples:
    """A flight's sensor samples, one row per instant (NaN: not read)."""

    t: FloatArray          #: (K,) [s]
    encoders: FloatArray   #: (K, m) paid-out lengths read [m]
    load_cells: FloatArray  #: (K, m) tensions read [N]
    rotations: FloatArray  #: (K, 3, 3) IMU oRb
    depth: FloatArray      #: (K,) height of the body origin [m]
    thrusts: FloatArray    #: (K, p) the ESC-reported (else commanded) thrusts [N]
    #: (K,) the known mass in water at the gripper [kg] (NaN: unknown, not weighed by)
    payload: FloatArray | None = None


@dataclass(frozen=True)
class Sigmas:
    """The sensors' standard deviations the residuals are weighed by."""

    encoder: float = 1.2e-4   #: [m] (noise and quantisation)
    imu: float = 1.75e-3      #: [rad]
    depth: float = 2e-3       #: [m]
    load_cell: float = 2.0    #: [N]
    thrust: float = 1.0       #: [N]
    slack_tension: float = 0.5  #: below this reading a cable is slack [N]
    axial_stiffness: float = 1.2e6  #: EA [N]


@dataclass
class Calibration:
    """What a flight determined: every value (the input's where not determined), its
    posterior standard deviation, and how well the residuals were explained."""

    anchors: FloatArray          #: (m, 3) [m]
    attachments: FloatArray      #: (m, 3) [m]
    encoder_offsets: FloatArray  #: (m,) [m]
    load_cell_bias: FloatArray   #: (m,) [N]
    load_cell_scale: FloatArray  #: (m,)
    imu_heading_offset: FloatArray  #: (1,) [rad]
    sd: dict[str, FloatArray]    #: per key above, the same shape
    #: per key above, per cable: written (determined) or kept at the input
    determined: dict[str, FloatArray]
    #: (key, cable, why) of every asked value left at the input
    undetermined: list[tuple[str, str, str]] = field(default_factory=list)
    residuals_before: dict[str, float] = field(default_factory=dict)  #: RMS per sensor
    residuals_after: dict[str, float] = field(default_factory=dict)
    condition: float = math.nan   #: of the Jacobi-scaled geometry problem
    samples: int = 0
    still_samples: int = 0


#: Calibration attribute -> the model parameter it writes.
PARAMETER_OF = {'anchors': 'cables.anchors', 'attachments': 'cables.attachments',
                'encoder_offsets': 'cables.encoder_offsets',
                'load_cell_bias': 'cables.load_cell_bias',
                'load_cell_scale': 'cables.load_cell_scale',
                'imu_heading_offset': 'imu.heading_offset'}


def calibrate(model: HctRovModel, samples: FlightSamples, what: tuple[str, ...] = WHAT,
              sigmas: Sigmas | None = None) -> Calibration:
    """Identify `what` (of WHAT) from a flight. The load cells are weighed by the still
    samples whose payload is known (none, or a weight of known mass in water).

    Raises:
        CalibrationRefused: too few usable samples, or nothing asked is determined (names
            what is missing).
    """
    sigmas = sigmas or Sigmas()
    unknown = [w for w in what if w not in WHAT]
    if unknown or not what:
        raise ValueError(f'--what: {",".join(unknown) or "nothing"}; expected some of '
                         f'{", ".join(WHAT)}')
    usable = np.isfinite(samples.depth) & np.isfinite(samples.rotations).all(axis=(1, 2)) & \
        np.isfinite(samples.encoders).all(axis=1) & np.isfinite(samples.load_cells).all(axis=1)
    # Three taut cables at least: with fewer the lengths do not fix the position.
    taut = np.sum(np.nan_to_num(samples.load_cells) > sigmas.slack_tension, axis=1) >= 3
    usable &= taut
    K = int(usable.sum())
    if K < MIN_SAMPLES:
        raise CalibrationRefused([f'only {K} samples read the encoders, the load cells, the IMU '
                                  f'and the depth together with three cables taut; at least '
                                  f'{MIN_SAMPLES}'])
    s = _subset(samples, usable)
    cables = model.cables
    asked_geometry = tuple(w for w in what if w != 'load_cells')
    tensions = cables.tensions_read(s.load_cells)
    for _ in range(2):  # the second pass stretches the cables by the weighed tensions
        out = _blank(model, K)
        geometry = _Geometry(model, s, sigmas, asked_geometry, tensions)
        x = geometry.solve()
        if asked_geometry:
            _keep_geometry(out, geometry, x, asked_geometry, cables.names)
        if 'load_cells' not in what:
            break
        # The cells are weighed on the geometry as written, and on the poses it gives: the
        # values not determined drift along what the flight does not see (centimetres on the
        # paper's mission), and their levers and directions would bias the weigh.
        written = _Geometry(_with_geometry(model, out), s, sigmas, (), tensions)
        _weigh_cells(model, s, written.poses(written.solve()), out.anchors, out.attachments,
                     sigmas, out)
        if not asked_geometry:
            break
        tensions = (s.load_cells - out.load_cell_bias) / out.load_cell_scale
    if not any(out.determined[k].any() for k in out.determined):
        raise CalibrationRefused([f'{key} of {name}: {why}' for key, name, why in
                                  out.undetermined])
    return out


def _with_geometry(model: HctRovModel, out: Calibration) -> HctRovModel:
    """The model with the geometry and the IMU heading `out` has (written or kept)."""
    cables = replace(model.cables, anchors=out.anchors.copy(),
                     attachments=out.attachments.copy(),
                     encoder_offsets=out.encoder_offsets.copy())
    return replace(model, cables=cables, imu_heading_offset=float(out.imu_heading_offset[0]))


def _blank(model: HctRovModel, K: int) -> Calibration:
    """The input's values, nothing determined yet."""
    cables, m = model.cables, model.m
    return Calibration(
        anchors=cables.anchors.copy(), attachments=cables.attachments.copy(),
        encoder_offsets=cables.encoder_offsets.copy(), load_cell_bias=cables.load_cell_bias.copy(),
        load_cell_scale=cables.load_cell_scale.copy(),
        imu_heading_offset=np.array([model.imu_heading_offset]),
        sd={'anchors': np.zeros((m, 3)), 'attachments': np.zeros((m, 3)),
            'encoder_offsets': np.zeros(m), 'load_cell_bias': np.zeros(m),
            'load_cell_scale': np.zeros(m), 'imu_heading_offset': np.zeros(1)},
        determined={k: np.zeros(1 if k == 'imu_heading_offset' else m, dtype=bool)
                    for k in PARAMETER_OF}, samples=K)


def _keep_geometry(out: Calibration, geometry: '_Geometry', x: FloatArray,
                   what: tuple[str, ...], names: tuple[str, ...]) -> None:
    """Write into `out` the geometry values the solution x determines (posterior sd at most
    REQUIRED), the residuals and the condition; note the others as undetermined."""
    out.residuals_before, out.residuals_after = geometry.rms(geometry.x0), geometry.rms(x)
    sd, out.condition = geometry.posterior(x)
    A, B, e, heading = geometry.unpack(x)
    for key, asked, values in (('anchors', 'anchors', A), ('attachments', 'attachments', B),
                               ('encoder_offsets', 'encoders', e)):
        if asked not in what:
            continue
        for i, name in enumerate(names):
            worst = float(np.max(sd[key][i]))
            if worst <= REQUIRED[asked]:
                getattr(out, key)[i] = values[i]
                out.sd[key][i] = sd[key][i]
                out.determined[key][i] = True
            else:
                out.undetermined.append((key, name, (
                    f'sd {1e3 * worst:.2f} mm > {1e3 * REQUIRED[asked]:.2f} mm: the flight '
                    f'{_lacking(key)}')))
    if 'anchors' in what:  # the IMU's heading in the anchors' frame goes with them
        if sd['imu_heading'][0] <= REQUIRED['heading']:
            out.imu_heading_offset[0] = heading
            out.sd['imu_heading_offset'][0] = sd['imu_heading'][0]
            out.determined['imu_heading_offset'][0] = True
        else:
            out.undetermined.append(('imu_heading_offset', 'imu', (
                f'sd {1e3 * sd["imu_heading"][0]:.2f} mrad > {1e3 * REQUIRED["heading"]:g} '
                'mrad: the flight does not turn the vehicle enough in yaw')))


def _lacking(key: str) -> str:
    return {'anchors': 'does not move the vehicle enough around the workspace',
            'attachments': 'does not turn the vehicle enough (roll, pitch and yaw)',
            'encoder_offsets': 'does not vary the cable lengths enough'}[key]


def _subset(s: FlightSamples, keep: FloatArray) -> FlightSamples:
    payload = np.zeros(len(s.t)) if s.payload is None else s.payload
    return FlightSamples(s.t[keep], s.encoders[keep], s.load_cells[keep], s.rotations[keep],
                         s.depth[keep], s.thrusts[keep], payload[keep])


class _Geometry:
    """The joint problem of the K poses and the free geometry values."""

    def __init__(self, model: HctRovModel, s: FlightSamples, sigmas: Sigmas,
                 what: tuple[str, ...], tensions: FloatArray) -> None:
        m, K = model.m, len(s.t)
        self.m, self.K, self.s, self.sig = m, K, s, sigmas
        c = model.cables
        #: [A (m, 3), B (m, 3), e (m), psi]: psi is the IMU's heading in the frame the
        #: anchors define (the IMU reads Rz(psi) R)
        self.g0 = np.concatenate([c.anchors.reshape(-1), c.attachments.reshape(-1),
                                  c.encoder_offsets, [model.imu_heading_offset]])
        prior = np.concatenate([np.full(3 * m, PRIOR_SD['anchors']),
                                np.full(3 * m, PRIOR_SD['attachments']),
                                np.full(m, PRIOR_SD['encoders']), [PRIOR_SD['heading']]])
        free = np.zeros(7 * m + 1, dtype=bool)
        gauge = np.zeros((2, 7 * m + 1))
        if 'anchors' in what:
            # The frame the anchors define: anchor 1's surveyed x and y, and the surveyed
            # bearing from anchor 1 to anchor 2 (anchor 2 moves only along it). The IMU's
            # heading in that frame is then an unknown like the others.
            free[:3 * m] = free[-1] = True
            free[[0, 1]] = False
            bearing = c.anchors[1, :2] - c.anchors[0, :2]
            gauge[0, [3, 4]] = np.array([-bearing[1], bearing[0]]) / np.linalg.norm(bearing)
        if 'attachments' in what:
            free[3 * m:6 * m] = True
            # The attachments' mean height in base_link: shifting them and every anchor up
            # together changes no length and no depth (the body origin, where the depth is
            # read, stays), so the vehicle's drawing fixes it, not the flight.
            gauge[1, 3 * m + 2:6 * m:3] = 1.0 / m
        if 'encoders' in what:
            free[6 * m:7 * m] = True
        self.free = np.flatnonzero(free)
        self.prior = prior[self.free]
        self.gauge = gauge[:, self.free]
        #: the cable each free value belongs to (-1: every cable's)
        self.cable_of = np.concatenate([np.repeat(np.arange(m), 3), np.repeat(np.arange(m), 3),
                                        np.arange(m), [-1]])[self.free]
        # A slack cable's length is not the distance to its anchor: its reading is left out.
        # Slack is judged on the readings, as the samples were chosen (three taut at least).
        self.taut = (s.load_cells > sigmas.slack_tension).astype(float)
        # The stretch, from the tensions [N] (K, m) the cells stand for: 3 % of 250 N is
        # 2e-5 m of it.
        self.stretch = 1.0 + np.maximum(tensions, 0.0) / sigmas.axial_stiffness
        self.x0 = np.concatenate([self._initial_poses(model), self.g0[self.free]])

    def _initial_poses(self, model: HctRovModel) -> FloatArray:
        """Each sample's position from its lengths and depth on the surveyed geometry, at the
        IMU's attitude (Gauss-Newton, every sample at once from home), as (K, 6) [p, 0]: the
        joint solve's start."""
        s = self.s
        A, B, e = model.cables.anchors, model.cables.attachments, model.cables.encoder_offsets
        R = np.array([model.attitude_read(Rk) for Rk in s.rotations])
        RB = np.einsum('kij,mj->kmi', R, B)                            # (K, m, 3)
        p = np.tile(model.home[:3], (self.K, 1))
        # the depth, as a fourth equation weighed like a length
        depth_row = np.broadcast_to([0.0, 0.0, 1.0], (self.K, 1, 3))
        for _ in range(12):
            d = A[None] - p[:, None, :] - RB
            L = np.linalg.norm(d, axis=2)
            r = (L / self.stretch + e - s.encoders) * self.taut
            J = -d / (L * self.stretch)[:, :, None] * self.taut[:, :, None]
            J = np.concatenate([J, depth_row], axis=1)                 # (K, m + 1, 3)
            r = np.concatenate([r, (p[:, 2] - s.depth)[:, None]], axis=1)
            JT = np.transpose(J, (0, 2, 1))
            step = np.linalg.solve(JT @ J + 1e-12 * np.eye(3), -(JT @ r[:, :, None]))[:, :, 0]
            p = p + step
            if np.max(np.abs(step)) < 1e-10:
                break
        return np.hstack([p, np.zeros((self.K, 3))]).reshape(-1)

    def unpack(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """A (m, 3), B (m, 3), e (m,) and the IMU's heading psi [rad] of x."""
        m = self.m
        g = self.g0.copy()
        g[self.free] = x[6 * self.K:]
        return (g[:3 * m].reshape(m, 3), g[3 * m:6 * m].reshape(m, 3), g[6 * m:7 * m],
                float(g[-1]))

    def _pose_parts(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        P = x[:6 * self.K].reshape(self.K, 6)
        psi = self.unpack(x)[3]
        heading = Rotation.from_rotvec([0.0, 0.0, -psi]).as_matrix()
        R = heading @ self.s.rotations @ Rotation.from_rotvec(P[:, 3:]).as_matrix()
        return P[:, :3], P[:, 3:], R

    def poses(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:  # noqa: D102
        """The calibrated positions (K, 3) [m] and rotations (K, 3, 3)."""
        p, _, R = self._pose_parts(x)
        return p, R

    def rms(self, x: FloatArray) -> dict[str, float]:
        """RMS residual per sensor, in its own unit [m, rad, m] (the encoders' over the taut
        cables)."""
        r, sig, m = self._blocks(x)[2], self.sig, self.m
        taut = max(float(self.taut.sum()), 1.0)
        return {'encoders_m': float(np.sqrt(np.sum((r[:, :m] * sig.encoder) ** 2) / taut)),
                'imu_rad': float(np.sqrt(np.mean((r[:, m:m + 3] * sig.imu) ** 2))),
                'depth_m': float(np.sqrt(np.mean((r[:, m + 3] * sig.depth) ** 2)))}

    def _blocks(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                              FloatArray]:
        """The residuals and their Jacobian, pose by pose: each pose's m encoder, 3 IMU and 1
        depth rows read its own 6 values (Jp (K, m + 4, 6)) and the free geometry values
        (Jg (K, m + 4, n)), with residuals r (K, m + 4); the prior's and the gauge's rows read
        the geometry alone (J0 (n + 2, n), r0)."""
        s, sig, K, m = self.s, self.sig, self.K, self.m
        p, delta, R = self._pose_parts(x)
        A, B, e, _ = self.unpack(x)
        RB = np.einsum('kij,mj->kmi', R, B)                                  # (K, m, 3)
        d = A[None] - p[:, None, :] - RB
        norm = np.linalg.norm(d, axis=2)
        u = d / norm[:, :, None]
        w = self.taut / (self.stretch * sig.encoder)                         # (K, m)
        r_enc = (norm / self.stretch + e - s.encoders) * self.taut / sig.encoder
        uw = u * w[:, :, None]
        Jp = np.zeros((K, m + 4, 6))
        Jp[:, :m, :3] = -uw
        # R Exp(eps) B: d moves by R [B]x eps, so |d| by (u^T R) [B]x eps = ((R^T u) x B) eps
        Ru = np.einsum('kji,kmj->kmi', R, uw)                                # R^T u w
        Jp[:, :m, 3:] = np.cross(B[None], Ru) * -1.0
        Jp[:, m:m + 3, 3:] = np.eye(3) / sig.imu
        Jp[:, m + 3, 2] = 1.0 / sig.depth
        full = np.zeros((K, m + 4, 7 * m + 1))
        idx = np.arange(m)
        for a in range(3):
            full[:, idx, 3 * idx + a] = uw[:, :, a]                           # anchors
            full[:, idx, 3 * m + 3 * idx + a] = -Ru[:, :, a]                  # attachments
        full[:, idx, 6 * m + idx] = self.taut / sig.encoder                  # offsets
        # Rz(-psi) turns everything the IMU gives: d moves by z x (R B)
        full[:, :m, -1] = np.einsum('kmi,kmi->km', uw, np.cross([0.0, 0.0, 1.0], RB))
        Jg = full[:, :, self.free]
        r = np.concatenate([r_enc, delta / sig.imu, ((p[:, 2] - s.depth) / sig.depth)[:, None]],
                           axis=1)
        dg = x[6 * K:] - self.g0[self.free]
        J0 = np.vstack([np.diag(1.0 / self.prior), self.gauge / GAUGE_SD])
        r0 = np.concatenate([dg / self.prior, self.gauge @ dg / GAUGE_SD])
        return Jp, Jg, r, J0, r0

    def _normal(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                              FloatArray, float]:
        """The normal equations with the poses eliminated (their Schur complement)."""
        Jp, Jg, r, J0, r0 = self._blocks(x)
        U = np.einsum('kri,krj->kij', Jp, Jp)
        W = np.einsum('kri,krj->kij', Jp, Jg)
        V = np.einsum('kri,krj->ij', Jg, Jg) + J0.T @ J0
        gp = np.einsum('kri,kr->ki', Jp, r)
        gg = np.einsum('kri,kr->i', Jg, r) + J0.T @ r0
        cost = float(np.sum(r * r) + r0 @ r0)
        return U, W, V, gp, gg, cost

    def solve(self) -> FloatArray:
        """Gauss-Newton on the Schur complement (as bundle adjustment does), damped when a
        step would raise the cost."""
        x, K = self.x0.copy(), self.K
        lam = 1e-6
        U, W, V, gp, gg, cost = self._normal(x)
        for _ in range(MAX_ITERATIONS):
            Ud = U + lam * np.einsum('kii->ki', U)[:, :, None] * np.eye(6)
            Vd = V + lam * np.diag(np.diag(V))
            Uinv = np.linalg.inv(Ud)
            S = Vd - np.einsum('kia,kij,kjb->ab', W, Uinv, W)
            b = gg - np.einsum('kia,kij,kj->a', W, Uinv, gp)
            step_g = -np.linalg.solve(S, b)
            step_p = -np.einsum('kij,kj->ki', Uinv, gp + np.einsum('kia,a->ki', W, step_g))
            trial = x + np.concatenate([step_p.reshape(-1), step_g])
            normal = self._normal(trial)
            if normal[-1] <= cost:
                x, (U, W, V, gp, gg, cost), lam = trial, normal, max(lam / 10, 1e-9)
                if np.max(np.abs(step_g), initial=0.0) < 1e-9 and np.max(np.abs(step_p)) < 1e-9:
                    break
            else:
                lam *= 10
        self._normal_at = (U, W, V)
        self._cost, self._rows = cost, K * (self.m + 4) + len(self.free) + 2
        return x

    def posterior(self, x: FloatArray) -> tuple[dict[str, FloatArray], float]:
        """The free values' posterior sds (the poses eliminated by their Schur complement),
        scaled up by the reduced chi-square when the residuals exceed the sensors' sigmas;
        and the condition number of the Jacobi-scaled problem."""
        m = self.m
        U, W, V = self._normal_at
        S = V - np.einsum('kia,kij,kjb->ab', W, np.linalg.inv(U), W)
        if not (np.all(np.isfinite(S)) and np.all(np.diag(S) > 0.0)):
            raise CalibrationRefused(['the geometry problem of this flight is singular: its '
                                      'poses do not fix the values asked'])
        cov = np.linalg.inv(S)
        dof = max(self._rows - len(x), 1)
        cov *= max(self._cost / dof, 1.0)
        scale = 1.0 / np.sqrt(np.diag(S))
        eig = np.linalg.eigvalsh(S * np.outer(scale, scale))
        condition = float(math.sqrt(eig[-1] / max(float(eig[0]), 1e-300)))
        full = np.zeros(7 * m + 1)
        full[self.free] = np.sqrt(np.diag(cov))
        sd = {'anchors': full[:3 * m].reshape(m, 3),
              'attachments': full[3 * m:6 * m].reshape(m, 3),
              'encoder_offsets': full[6 * m:7 * m], 'imu_heading': full[-1:]}
        return sd, condition


def still(t: FloatArray, p: FloatArray, R: FloatArray) -> FloatArray:
    """The samples at rest: the mean pose of the STILL_WINDOW [s] before each differs from the
    mean pose of the one after by less than STILL_SPEED and STILL_RATE would move it in the
    window (means, so the sensors' noise does not make a hold look moving)."""
    half = 0.5 * STILL_WINDOW
    before0 = np.searchsorted(t, t - half, side='left')
    after1 = np.searchsorted(t, t + half, side='right')
    k = np.arange(len(t))
    cp = np.vstack([np.zeros((1, 3)), np.cumsum(p, axis=0)])
    cr = np.vstack([np.zeros((1, 3)), np.cumsum(Rotation.from_matrix(R).as_rotvec(), axis=0)])
    out = np.zeros(len(t), dtype=bool)
    full = (t[np.minimum(after1 - 1, len(t) - 1)] - t[before0] >= 0.9 * STILL_WINDOW) & \
        (k - before0 >= 2) & (after1 - k >= 2)
    for cum, limit, into in ((cp, STILL_SPEED, 'p'), (cr, STILL_RATE, 'r')):
        early = (cum[k] - cum[before0]) / np.maximum(k - before0, 1)[:, None]
        late = (cum[after1] - cum[k]) / np.maximum(after1 - k, 1)[:, None]
        slow = np.linalg.norm(late - early, axis=1) < limit * half
        out = slow if into == 'p' else out & slow
    return out & full


def _weigh_cells(model: HctRovModel, s: FlightSamples, poses: tuple[FloatArray, FloatArray],
                 A: FloatArray, B: FloatArray, sigmas: Sigmas, out: Calibration) -> None:
    """The load cells' bias and scale from the still samples' equilibria (module text),
    with their known payloads."""
    p, R = poses
    payload = np.zeros(len(s.t)) if s.payload is None else s.payload
    at_rest = still(s.t, p, R) & np.isfinite(payload) & np.isfinite(s.thrusts).all(axis=1)
    out.still_samples = n = int(at_rest.sum())
    names = model.cables.names
    if n < MIN_STILL:
        for name in names:
            out.undetermined.append(('load_cell_bias', name, f'the flight holds still with a '
                                     f'known payload in {n} samples, at least {MIN_STILL}'))
            out.undetermined.append(('load_cell_scale', name, 'no still samples to weigh by'))
        return
    m = model.m
    rows, rhs, weights = [], [], []
    sigma_f = math.sqrt(m * sigmas.load_cell ** 2 + model.p * sigmas.thrust ** 2)
    sigma_m = sigma_f * 0.5  # [N m]: the same over the attachments' lever
    Wt_body = model.thrusters.body_wrench
    for k in np.flatnonzero(at_rest):
        Rk = R[k]
        d = A - p[k] - (Rk @ B.T).T
        u = d / np.linalg.norm(d, axis=1)[:, None]
        Wc = np.vstack([u.T, np.cross((Rk @ B.T).T, u).T])           # (6, m)
        Wt = np.vstack([Rk @ Wt_body[:3], Rk @ Wt_body[3:]])          # (6, p)
        c = s.load_cells[k]
        rows.append(np.hstack([Wc * c[None, :], -Wc]))                # [g | h]
        rhs.append(-(Wt @ s.thrusts[k]) - hydrostatic_wrench(model, Rk)
                   - payload_wrench(model, Rk, Payload(mass_in_water=float(payload[k]))))
        weights.append(np.array([1 / sigma_f] * 3 + [1 / sigma_m] * 3))
    M = np.vstack(rows) * np.concatenate(weights)[:, None]
    y = np.concatenate(rhs) * np.concatenate(weights)
    cells = model.cables
    g0, h0 = 1.0 / cells.load_cell_scale, cells.load_cell_bias / cells.load_cell_scale
    prior = np.concatenate([np.full(m, PRIOR_SD['load_cell_scale']),
                            np.full(m, PRIOR_SD['load_cell_bias'])])
    M = np.vstack([M, np.diag(1.0 / prior)])
    y = np.concatenate([y, np.concatenate([g0, h0]) / prior])
    sol, *_ = np.linalg.lstsq(M, y, rcond=None)
    r = M @ sol - y
    cov = np.linalg.inv(M.T @ M) * max(float(r @ r) / max(len(y) - 2 * m, 1), 1.0)
    g, h = sol[:m], sol[m:]
    var_g, var_h, cov_gh = np.diag(cov)[:m], np.diag(cov)[m:], np.diag(cov[:m, m:])
    scale, bias = 1.0 / g, h / g
    sd_scale = np.sqrt(var_g) / g ** 2
    sd_bias = np.sqrt(np.maximum(var_h / g ** 2 + h ** 2 * var_g / g ** 4
                                 - 2 * h * cov_gh / g ** 3, 0.0))
    spread = np.ptp(s.load_cells[at_rest], axis=0)
    for i, name in enumerate(names):
        for key, value, sd, limit, why in (
                ('load_cell_bias', bias[i], sd_bias[i], REQUIRED['load_cell_bias'],
                 f'sd {sd_bias[i]:.2f} N > {REQUIRED["load_cell_bias"]:g} N: the holds do not '
                 f'tell its zero from its scale (a weight of known mass held, or more poses, '
                 f'would)'),
                ('load_cell_scale', scale[i], sd_scale[i], REQUIRED['load_cell_scale'],
                 f'sd {100 * sd_scale[i]:.2f} % > {100 * REQUIRED["load_cell_scale"]:g} %: '
                 f'its tension spans only {spread[i]:.0f} N across the holds (a weight of '
                 f'known mass held would widen it)')):
            if sd <= limit:
                getattr(out, key)[i] = value
                out.sd[key][i] = sd
                out.determined[key][i] = True
            else:
                out.undetermined.append((key, name, why))


def in_gauge(model: HctRovModel, anchor_offsets: FloatArray, attachment_offsets: FloatArray
             ) -> tuple[FloatArray, FloatArray, float]:
    """A world's true anchors and attachments, and its IMU's heading, as the calibration's
    gauge sees them (the module's text): the rig moved in x and y and turned about the
    vertical until anchor 1's x, y and the bearing to anchor 2 are as surveyed, and every
    anchor and attachment raised by the attachments' mean height error.

    Args:
        anchor_offsets: true anchors minus the surveyed ones [m] (m, 3) or flat.
        attachment_offsets: true attachments minus the model's, base_link [m] (m, 3) or flat.

    Returns:
        The anchors (m, 3) and attachments (m, 3) [m], and the heading the world's IMU reads
        in that frame [rad].
    """
    m, c = model.m, model.cables
    A = c.anchors + np.asarray(anchor_offsets, dtype=float).reshape(m, 3)
    B = c.attachments + np.asarray(attachment_offsets, dtype=float).reshape(m, 3)
    surveyed, true = c.anchors[1, :2] - c.anchors[0, :2], A[1, :2] - A[0, :2]
    theta = math.atan2(true[1], true[0]) - math.atan2(surveyed[1], surveyed[0])
    cos, sin = math.cos(-theta), math.sin(-theta)
    turn = np.array([[cos, -sin], [sin, cos]])
    gauge = A.copy()
    gauge[:, :2] = (A[:, :2] - A[0, :2]) @ turn.T + c.anchors[0, :2]
    height = float(np.mean(B[:, 2] - c.attachments[:, 2]))
    gauge[:, 2] -= height
    B = B.copy()
    B[:, 2] -= height
    return gauge, B, theta


def report(calibration: Calibration, model: HctRovModel, source: str) -> str:
    """The calibration's report (markdown): what was determined, to what standard deviation,
    what was kept and why, the residuals before and after, and the problem's condition."""
    c, names = calibration, model.cables.names
    lines = [f'# Calibration from {source}', '',
             f'{c.samples} samples ({c.still_samples} still); condition number of the '
             f'geometry problem (Jacobi-scaled): {c.condition:.3g}.', '',
             '| residual RMS | before | after |', '| --- | --- | --- |']
    for key, unit, factor in (('encoders_m', 'mm', 1e3), ('imu_rad', 'mrad', 1e3),
                              ('depth_m', 'mm', 1e3)) if c.residuals_after else ():
        lines.append(f'| {key.split("_")[0]} [{unit}] | {factor * c.residuals_before[key]:.3f} '
                     f'| {factor * c.residuals_after[key]:.3f} |')
    lines += ['', '| parameter | item | value | sd | written |', '| --- | --- | --- | --- | --- |']
    for attribute, name in PARAMETER_OF.items():
        values = getattr(c, attribute)
        items = ['imu'] if attribute == 'imu_heading_offset' else names
        for i, item in enumerate(items):
            value = np.atleast_1d(values[i])
            sd = np.atleast_1d(c.sd[attribute][i])
            written = bool(c.determined[attribute][i])
            lines.append(f'| `{name}` | {item} | {", ".join(f"{v:.5g}" for v in value)} | '
                         f'{", ".join(f"{v:.2g}" for v in sd) if written else "-"} | '
                         f'{"yes" if written else "no (kept)"} |')
    if c.undetermined:
        lines += ['', 'Not determined (kept at the input):', '']
        lines += [f'- `{PARAMETER_OF[key]}` of {item}: {why}' for key, item, why in
                  c.undetermined]
    return '\n'.join(lines) + '\n'

"""Sensor models: winch encoders, load cells, IMU, depth. Seeded, so runs repeat.

Noise figures (standard deviations) come from `sim.noise.*`; the defaults are ours, chosen for
the hardware class (marked assumed in config/lirmm_pool.yaml): a 4096-count encoder on a
0.1 m drum (0.15 mm per count), a 1 kN load cell at 0.2 % of full scale, a MEMS AHRS at 0.1
degree and a Bar30-class depth sensor at 2 mm.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.model import ranged_number

FloatArray = np.ndarray


@dataclass(frozen=True)
class NoiseSettings:
    encoder_resolution: float = 1.5e-4   #: [m] per count
    encoder_noise: float = 1e-4          #: [m]
    load_cell_noise: float = 2.0         #: [N]
    load_cell_bias: float = 0.0          #: [N], the same on every cell
    imu_angle_noise: float = 1.75e-3     #: [rad] (0.1 deg)
    imu_rate_noise: float = 2e-3         #: [rad/s]
    depth_noise: float = 2e-3            #: [m]
    seed: int = 1

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'NoiseSettings':
        d = NoiseSettings()
        values = {name: ranged_number(params, f'sim.noise.{name}', getattr(d, name))
                  for name in ('encoder_resolution', 'encoder_noise', 'load_cell_noise',
                               'load_cell_bias', 'imu_angle_noise', 'imu_rate_noise',
                               'depth_noise')}
        seed = int(ranged_number(params, 'sim.noise.seed', d.seed, integer=True))
        return NoiseSettings(**values, seed=seed)

    @staticmethod
    def noiseless() -> 'NoiseSettings':
        return NoiseSettings(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class Sensors:
    """Turns the true state into measurements."""

    def __init__(self, settings: NoiseSettings) -> None:
        self.s = settings
        self.rng = np.random.default_rng(settings.seed)
        self._normals: np.ndarray = np.empty(0)
        self._next = 0

    def standard_normals(self, n: int) -> FloatArray:
        """The next n standard normals of the seeded stream (a view into the block: read it,
        do not keep it). numpy's Generator draws each normal from the bit stream on its own,
        so the draws are taken a block at a time (one numpy call per 4096, not one per
        sensor) and are the numbers of one call per sensor."""
        if self._next + n > len(self._normals):
            self._normals = np.concatenate([self._normals[self._next:],
                                            self.rng.standard_normal(NORMALS_BLOCK)])
            self._next = 0
        z = self._normals[self._next:self._next + n]
        self._next += n
        return z

    def _noise(self, scale: float, n: int) -> FloatArray:
        """`rng.normal(0, scale, n)`, the same numbers: normal(0, s) is s times the standard
        one."""
        return scale * self.standard_normals(n)

    def encoders(self, paid_out: FloatArray) -> FloatArray:
        """Paid-out cable lengths [m], quantised to the encoder resolution, with noise."""
        noisy = paid_out + self._noise(self.s.encoder_noise, len(paid_out)) \
            if self.s.encoder_noise else paid_out.copy()
        res = self.s.encoder_resolution
        return np.rint(noisy / res) * res if res else noisy  # np.round's own kernel, direct

    def load_cells(self, tensions: FloatArray) -> FloatArray:
        """Tensions [N] with bias and noise."""
        noise = self._noise(self.s.load_cell_noise, len(tensions)) \
            if self.s.load_cell_noise else 0.0
        return tensions + self.s.load_cell_bias + noise

    def imu(self, oMb: pin.SE3, omega_body: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Orientation (a rotation matrix, perturbed by a small random rotation) and body rate."""
        R = oMb.rotation
        if self.s.imu_angle_noise:
            R = R.dot(pin.exp3(self._noise(self.s.imu_angle_noise, 3)))  # `@`, bit for bit
        rate = omega_body + (self._noise(self.s.imu_rate_noise, 3)
                             if self.s.imu_rate_noise else 0.0)
        return R, rate

    def depth(self, z: float) -> float:
        """Height of the body origin [m] from a pressure sensor."""
        return z + (float(self._noise(self.s.depth_noise, 1)[0]) if self.s.depth_noise else 0.0)


#: Standard normals drawn at once (32 kB; about 180 samples of every sensor).
NORMALS_BLOCK = 4096

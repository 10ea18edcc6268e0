"""Thrust to ESC pulse width for T200 drivers: a replaceable lookup table from YAML.

The suite commands forces [N]; a real ESC driver turns them into PWM pulse widths [us] with
this table (`esc.force_N`, `esc.pwm_us` in the parameters file). The bundled table is a
placeholder, not T200 data: a straight line through the paper's -70..60 N range with a
+-25 us deadband around 1500 us. Replace it with Blue Robotics' published T200 curve for your
supply voltage.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hct_rov_control.exceptions import ModelError

FloatArray = np.ndarray

#: The placeholder table (assumed): force [N] -> pulse width [us].
#: The parameters a real driver reads from the suite's parameters file (no node declares
#: them).
PARAMETERS = ('esc.force_N', 'esc.pwm_us')
PLACEHOLDER_FORCE_N = (-70.0, 0.0, 0.0, 60.0)
PLACEHOLDER_PWM_US = (1100.0, 1475.0, 1525.0, 1900.0)


class ForceToPwm:
    """Monotone piecewise-linear map from force [N] to pulse width [us], clamped at the ends."""

    def __init__(self, force_n, pwm_us) -> None:
        force = np.asarray(force_n, dtype=float)
        pwm = np.asarray(pwm_us, dtype=float)
        if force.ndim != 1 or force.size < 2 or force.size != pwm.size:
            raise ModelError('esc.force_N', list(force_n),
                             f'expected as many forces as pulse widths (>= 2), got {force.size} '
                             f'and {pwm.size}')
        if not (np.all(np.isfinite(force)) and np.all(np.isfinite(pwm))):
            raise ModelError('esc.force_N', list(force_n), 'table entries must be finite')
        if np.any(np.diff(force) < 0) or np.any(np.diff(pwm) <= 0):
            raise ModelError('esc.pwm_us', list(pwm_us), 'forces must not decrease and pulse '
                             'widths must increase along the table')
        self.force = force
        self.pwm = pwm

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'ForceToPwm':
        return ForceToPwm(params.get('esc.force_N', PLACEHOLDER_FORCE_N),
                          params.get('esc.pwm_us', PLACEHOLDER_PWM_US))

    def __call__(self, force: FloatArray) -> FloatArray:
        """Pulse widths [us] for forces [N]; zero force gives the neutral (deadband centre)."""
        f = np.asarray(force, dtype=float)
        zero = np.flatnonzero(self.force == 0.0)
        neutral = float(self.pwm[zero].mean()) if zero.size else float(np.interp(0.0, self.force, self.pwm))
        out = np.interp(f, self.force, self.pwm)
        return np.where(f == 0.0, neutral, out)

"""Actuator health: a cable or a thruster that does not do what it is told is declared failed.

The monitor compares each command with what the hardware reports (load cells for the cables,
ESC telemetry for the thrusters) and declares an actuator failed when they disagree for
`detection_time` in a row; a failed actuator stays failed (the allocator leaves it out) until
`reset()`. A broken cable reads near zero under a commanded pull; a dead thruster gives no
force under a command. No rclpy here: allocator_node and the in-process loop share it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import HctRovModel, positive_parameter

FloatArray = np.ndarray


@dataclass(frozen=True)
class HealthSettings:
    detection_time: float = 0.1        #: disagreement that long declares a failure [s]
    cable_min_command: float = 20.0    #: below this commanded tension a cable is not judged [N]
    cable_loss_fraction: float = 0.2   #: measured under this fraction of the command: lost
    thrust_tolerance: float = 1.5      #: thrust disagreement tolerated, plus ... [N]
    thrust_tolerance_fraction: float = 0.2  #: ... this fraction of the command
    thrust_settle_time: float = 0.1    #: extra wait before a thruster is judged [s]
    thruster_time_constant: float = 0.05  #: spin-up lag the reported force follows [s]
    abort_time: float = 0.5            #: degraded and short of the wrench this long: safe hold [s]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'HealthSettings':
        d = HealthSettings()
        out = {}
        for name in d.__dataclass_fields__:
            out[name] = positive_parameter(params, f'health.{name}', getattr(d, name))
        if out['cable_loss_fraction'] >= 1.0:
            raise ModelError('health.cable_loss_fraction', out['cable_loss_fraction'],
                             'expected a fraction in (0, 1)')
        return HealthSettings(**out)


@dataclass(frozen=True)
class ActuatorFailure:
    """An actuator declared failed: which, when [s], and the evidence."""

    name: str
    t: float
    reason: str


class ActuatorMonitor:
    """Declares cables and thrusters failed from commands against measurements."""

    def __init__(self, model: HctRovModel, settings: HealthSettings | None = None) -> None:
        self.model = model
        self.settings = settings or HealthSettings()
        self.names = list(model.cables.names) + list(model.thrusters.names)
        self._since = np.full(model.m + model.p, np.nan)  # start of the current disagreement
        # The force a healthy thruster reports: the command through its spin-up lag, so that
        # a fast-changing command is not mistaken for a failure.
        self._expected = np.zeros(model.p)
        self._last_t: float | None = None
        self.failures: dict[str, ActuatorFailure] = {}

    @property
    def failed(self) -> list[str]:
        return list(self.failures)

    def reset(self) -> None:
        self._since[:] = np.nan
        self._expected[:] = 0.0
        self._last_t = None
        self.failures.clear()

    def update(self, t: float, tension_cmd: FloatArray, tension: FloatArray,
               thrust_cmd: FloatArray, thrust: FloatArray | None) -> list[ActuatorFailure]:
        """One sample at time t [s]: commanded and measured tensions [N] and thrusts [N]
        (`thrust` None: no ESC telemetry, thrusters not judged). Returns the new failures.

        A non-finite measurement is not evidence either way (the sensor watchdog owns it)."""
        s = self.settings
        m = self.model.m
        tc, tm = np.asarray(tension_cmd, dtype=float), np.asarray(tension, dtype=float)
        with np.errstate(invalid='ignore'):
            bad = np.zeros(m + self.model.p, dtype=bool)
            bad[:m] = (tc >= s.cable_min_command) & (tm < s.cable_loss_fraction * tc)
            fc = np.asarray(thrust_cmd, dtype=float)
            dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
            self._last_t = t
            self._expected += (fc - self._expected) * (1.0 - math.exp(-dt / s.thruster_time_constant))
            if thrust is not None:
                fm, fe = np.asarray(thrust, dtype=float), self._expected
                bad[m:] = np.abs(fm - fe) > s.thrust_tolerance + s.thrust_tolerance_fraction * np.abs(fe)
        finite = np.r_[np.isfinite(tm), np.isfinite(thrust) if thrust is not None
                       else np.ones(self.model.p, dtype=bool)]
        self._since = np.where(bad & finite, np.where(np.isnan(self._since), t, self._since),
                               np.where(finite, np.nan, self._since))
        new = []
        for k, start in enumerate(self._since):
            name = self.names[k]
            if name in self.failures or np.isnan(start):
                continue
            wait = s.detection_time + (s.thrust_settle_time if k >= m else 0.0)
            if t - start >= wait - 1e-9:
                if k < m:
                    reason = (f'load cell reads {tm[k]:.1f} N under a commanded {tc[k]:.1f} N '
                              f'for {t - start:.2f} s: cable broken or slipped')
                else:
                    j = k - m
                    reason = (f'ESC reports {thrust[j]:.1f} N where the command gives '
                              f'{self._expected[j]:.1f} N, for {t - start:.2f} s: thruster failed')
                failure = ActuatorFailure(name, float(t), reason)
                self.failures[name] = failure
                new.append(failure)
        return new

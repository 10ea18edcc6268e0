"""Actuator health: a cable or a thruster that does not do what it is told is declared failed.

The monitor compares each command with what the hardware reports (load cells for the cables,
ESC telemetry for the thrusters) and declares an actuator failed when they disagree for
`detection_time` in a row; a failed actuator stays failed (the allocator leaves it out) until
`reset()`. A broken cable reads near zero under a commanded pull; a dead thruster gives no
force under a command. No rclpy here: allocator_node and the in-process loop share it.
"""

from __future__ import annotations

import math
from collections import deque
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
    arming_time: float = 1.0           #: after a safe hold, no judging for this long [s]
    telemetry_latency: float = 0.1     #: a measurement may reflect any command this old [s]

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
        # The recent [tension command; expected thrust] with their times: over a busy network
        # a measurement answers a command up to `telemetry_latency` old, not the latest one.
        self._recent: deque[tuple[float, FloatArray]] = deque()
        self._judge_from = -math.inf  # no judging before this time [s] (see `hold`)
        self.failures: dict[str, ActuatorFailure] = {}

    @property
    def failed(self) -> list[str]:
        return list(self.failures)

    def reset(self) -> None:
        self._since[:] = np.nan
        self._expected[:] = 0.0
        self._last_t = None
        self._recent.clear()
        self._judge_from = -math.inf
        self.failures.clear()

    def hold(self, t: float) -> None:
        """The actuators are in the safe hold at time t [s] (no commands, or the allocator just
        started): judge nothing until `arming_time` after the last such call.

        Out of a hold the cables are slack where the (buoyant) vehicle drifted and the
        thrusters spin up from rest: for a few tenths of a second a healthy cable reads 0 N
        under its command, which the check would take for a broken one (measured: two cables
        declared failed after an allocator respawn mid-move).
        """
        self._judge_from = t + self.settings.arming_time

    def armed(self, t: float) -> bool:
        """Whether evidence at t [s] counts: not within `arming_time` of a hold."""
        return t >= self._judge_from - 1e-9

    def update(self, t: float, tension_cmd: FloatArray, tension: FloatArray,
               thrust_cmd: FloatArray, thrust: FloatArray | None) -> list[ActuatorFailure]:
        """One sample at time t [s]: commanded and measured tensions [N] and thrusts [N]
        (`thrust` None: no ESC telemetry, thrusters not judged). Returns the new failures.

        A non-finite measurement is not evidence either way (the sensor watchdog owns it)."""
        s = self.settings
        m = self.model.m
        tc, tm = np.asarray(tension_cmd, dtype=float), np.asarray(tension, dtype=float)
        fc = np.asarray(thrust_cmd, dtype=float)
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        self._expected += (fc - self._expected) * (1.0 - math.exp(-dt / s.thruster_time_constant))
        self._recent.append((t, np.r_[tc, self._expected]))
        while t - self._recent[0][0] > s.telemetry_latency + 1e-9:
            self._recent.popleft()
        recent = np.array([v for _, v in self._recent])
        low, high = recent.min(axis=0), recent.max(axis=0)
        with np.errstate(invalid='ignore'):
            bad = np.zeros(m + self.model.p, dtype=bool)
            # Lost: under a fraction of every recent command, each of them one worth judging.
            bad[:m] = (low[:m] >= s.cable_min_command) & (tm < s.cable_loss_fraction * low[:m])
            if thrust is not None:
                # Failed: outside the band the recent expected forces span, plus the tolerance.
                fm = np.asarray(thrust, dtype=float)
                lo, hi = low[m:], high[m:]
                tolerance = lambda f: s.thrust_tolerance + s.thrust_tolerance_fraction * np.abs(f)  # noqa: E731
                bad[m:] = (fm < lo - tolerance(lo)) | (fm > hi + tolerance(hi))
        finite = np.r_[np.isfinite(tm), np.isfinite(thrust) if thrust is not None
                       else np.ones(self.model.p, dtype=bool)]
        self._since = np.where(bad & finite, np.where(np.isnan(self._since), t, self._since),
                               np.where(finite, np.nan, self._since))
        if t < self._judge_from - 1e-9:
            self._since[:] = np.nan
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


def abandon_reason(failed: list[str], wrench_error: FloatArray, abort_time: float) -> str:
    """Why a mission is abandoned, in the words the loop, the node and the bag share: the
    failed actuators (none: beyond capacity), the largest wrench error component and the
    missing wrench [fx, fy, fz, mx, my, mz] [N, N m] after abort_time [s]."""
    missing = ', '.join(f'{v:.0f}' for v in np.asarray(wrench_error, dtype=float))
    who = f'with {", ".join(failed)} out' if failed else 'beyond capacity:'
    return (f'{who} the actuators miss up to {float(np.max(np.abs(wrench_error))):.0f} N of '
            f'the wanted wrench for {abort_time:g} s (missing [{missing}] N, N m)')


# What allocator_node says on /diagnostics when the monitor acts, and how a bag reader gets the
# reason back out: one wording, written and parsed here.
_FAILED = ('{name} failed: ', '; left out of the allocation')
_ABANDONED = ('mission abandoned: ', '; holding this pose, every actuator inside its limits '
              '(restart the node to resume)')


def failure_message(failure: ActuatorFailure) -> str:
    return _FAILED[0].format(name=failure.name) + failure.reason + _FAILED[1]


def abandon_message(reason: str) -> str:
    return _ABANDONED[0] + reason + _ABANDONED[1]


def reason_in_message(text: str) -> tuple[str, str] | None:
    """(actuator name, or "abandoned"; reason) from a `failure_message` or `abandon_message`,
    None from any other text."""
    if text.startswith(_ABANDONED[0]) and text.endswith(_ABANDONED[1]):
        return 'abandoned', text[len(_ABANDONED[0]):-len(_ABANDONED[1])]
    name, sep, rest = text.partition(_FAILED[0].format(name=''))
    if sep and name and ' ' not in name and rest.endswith(_FAILED[1]):
        return name, rest[:-len(_FAILED[1])]
    return None

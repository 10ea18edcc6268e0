"""Actuator health: a cable or a thruster that does not do what it is told is declared failed,
tested again later, and taken back when it does.

The monitor judges each measurement (load cells for the cables, ESC telemetry for the
thrusters) once, against the commands that were in force around its own stamp: a sample
stamped s answers a command sent at most `telemetry_latency` before s, not the latest one the
controller happens to hold when it reads the sample. A disagreement that lasts
`detection_time` of sample stamps, with no gap in the evidence, declares a failure. A broken
cable reads near zero under a commanded pull; a dead thruster gives no force under a command.

What is not evidence: a sample older than `sample_timeout` when it is judged; samples after a
gap in either stream (consecutive stamps more than `max_gap` apart: a stalled process or a
driver restart, when the hardware may be executing commands late) until `telemetry_latency`
after the stream resumes (`arming_time` after an outage longer than `sample_timeout`);
anything within `arming_time` of a safe hold; a cable coming out of slack until it first reads
taut (or `take_up_time` has passed); NaN readings.

A failed actuator is left out of the allocation. A failed thruster is probed `retest_time`
later (doubling with each failure, at most 16 times): back in the allocation, held within a
small band around a probe force. Consistent evidence under the probe for `recovery_time` takes
it back; a disagreement declares it failed again. A failed cable is not probed: it is
commanded slack, and a cable on trial would put its length back into the pose estimate while
nothing vouches for it (measured: a slipped winch on trial, its drum free-spooled, made the
estimate diverge and stalled the graph). It comes back with `clear()`, the operator's call,
which takes every actuator back.
No rclpy here: allocator_node and the in-process loop share it.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hct_rov_control.model import HctRovModel, positive_parameter

FloatArray = np.ndarray

SLACK = 3  #: hct_rov_msgs/WinchCommand.MODE_SLACK

#: The physical range of each setting: (default, largest accepted).
_SETTINGS = {
    'detection_time': (0.1, 10.0),          # disagreement that long declares a failure [s]
    'cable_min_command': (20.0, 1e4),       # below this commanded tension a cable is not judged [N]
    'cable_loss_fraction': (0.2, 0.99),     # measured under this fraction of the command: lost
    'thrust_tolerance': (1.5, 100.0),       # thrust disagreement tolerated, plus ... [N]
    'thrust_tolerance_fraction': (0.2, 1.0),  # ... this fraction of the command
    'thrust_settle_time': (0.1, 10.0),      # extra wait before a thruster is judged [s]
    'thruster_time_constant': (0.05, 5.0),  # spin-up lag the reported force follows [s]
    'abort_time': (0.5, 60.0),              # degraded and short of the wrench this long [s]
    'arming_time': (1.0, 60.0),             # after a safe hold or an outage, no judging [s]
    'telemetry_latency': (0.25, 2.0),       # a measurement may answer a command this old [s]
    'max_gap': (0.05, 2.0),                 # stamps further apart than this: a gap [s]
    'sample_timeout': (0.3, 10.0),          # a sample older than this is no evidence [s]
    'take_up_time': (2.0, 60.0),            # a cable out of slack is judged after this at the latest [s]
    'retest_time': (5.0, 3600.0),           # a failed actuator is probed after this (doubling) [s]
    'recovery_time': (1.0, 60.0),           # consistent that long under the probe: recovered [s]
    'thruster_probe_force': (4.0, 100.0),   # a probed thruster is held near this force [N]
}


@dataclass(frozen=True)
class HealthSettings:
    """The monitor's settings (`health.*`); each one's default, range and meaning: `_SETTINGS`."""

    detection_time: float = _SETTINGS['detection_time'][0]
    cable_min_command: float = _SETTINGS['cable_min_command'][0]
    cable_loss_fraction: float = _SETTINGS['cable_loss_fraction'][0]
    thrust_tolerance: float = _SETTINGS['thrust_tolerance'][0]
    thrust_tolerance_fraction: float = _SETTINGS['thrust_tolerance_fraction'][0]
    thrust_settle_time: float = _SETTINGS['thrust_settle_time'][0]
    thruster_time_constant: float = _SETTINGS['thruster_time_constant'][0]
    abort_time: float = _SETTINGS['abort_time'][0]
    arming_time: float = _SETTINGS['arming_time'][0]
    telemetry_latency: float = _SETTINGS['telemetry_latency'][0]
    max_gap: float = _SETTINGS['max_gap'][0]
    sample_timeout: float = _SETTINGS['sample_timeout'][0]
    take_up_time: float = _SETTINGS['take_up_time'][0]
    retest_time: float = _SETTINGS['retest_time'][0]
    recovery_time: float = _SETTINGS['recovery_time'][0]
    thruster_probe_force: float = _SETTINGS['thruster_probe_force'][0]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'HealthSettings':
        out = {name: positive_parameter(params, f'health.{name}', default, maximum=top)
               for name, (default, top) in _SETTINGS.items()}
        return HealthSettings(**out)

    @staticmethod
    def description(name: str) -> str:
        """What the setting means, with its unit and range (the node's parameter text)."""
        default, top = _SETTINGS[name]
        return f'Actuator monitor: {name} (default {default:g}, at most {top:g}; README "Faults").'


@dataclass(frozen=True)
class ActuatorFailure:
    """An actuator declared failed: which, when [s], and the evidence."""

    name: str
    t: float
    reason: str


@dataclass(frozen=True)
class MonitorEvent:
    """What the monitor did: kind "failure", "probe" (a failed actuator back on trial),
    "recovered", or "load_lost" (every judged cable slack at once: name "cables"); the
    actuator; the sample stamp or time [s]; why."""

    kind: str
    name: str
    t: float
    reason: str


class _Commands:
    """The commands sent, by stamp, and what a healthy thruster reports between them.

    Entry k: stamp c_k [s], tensions (m,), thrusts (p,), and e_k, the force a healthy thruster
    reports at c_k (the earlier commands through the spin-up lag); `modes`: the last winch
    modes. The entries are rows of one buffer (a window is a slice of it, not a stack of
    arrays: this runs on every sample)."""

    def __init__(self, m: int, p: int, time_constant: float) -> None:
        self.m, self.p, self.T = m, p, time_constant
        self.stamps: list[float] = []
        self.modes: FloatArray | None = None
        self._rows = np.empty((64, m + 2 * p))  # [tensions; thrusts; e at the stamp]
        self._first = 0  # the row of stamps[0]

    def add(self, stamp: float, tensions: FloatArray, thrusts: FloatArray,
            modes: FloatArray) -> None:
        m, p = self.m, self.p
        n = len(self.stamps)
        if n:
            c, v = self.stamps[-1], self._rows[self._first + n - 1]
            f, e = v[m:m + p], v[m + p:]
            e_now = f + (e - f) * math.exp(-max(stamp - c, 0.0) / self.T)
        else:
            e_now = np.zeros(p)
        if self._first + n == len(self._rows):  # full: slide down, or grow
            rows = self._rows if 2 * n <= len(self._rows) else np.empty((2 * len(self._rows),
                                                                         m + 2 * p))
            rows[:n] = self._rows[self._first:self._first + n]
            self._rows, self._first = rows, 0
        row = self._rows[self._first + n]
        row[:m], row[m:m + p], row[m + p:] = tensions, thrusts, e_now
        self.stamps.append(stamp)
        self.modes = modes

    def forget_before(self, t: float) -> None:
        """Drop what no sample stamped after t [s] can need (the entry in force at t stays)."""
        k = bisect.bisect_right(self.stamps, t) - 1
        if k > 0:
            del self.stamps[:k]
            self._first += k

    def expected(self, k: int, tau: float) -> FloatArray:
        m, p = self.m, self.p
        v = self._rows[self._first + k]
        f, e = v[m:m + p], v[m + p:]
        return f + (e - f) * math.exp(-max(tau - self.stamps[k], 0.0) / self.T)

    def window(self, start: float, end: float) -> tuple[FloatArray, FloatArray, FloatArray,
                                                         FloatArray] | None:
        """Over [start, end] [s]: the lowest and highest commanded tension (m,) and the lowest
        and highest force a healthy thruster reports (p,); None when no command was in force
        at `start`. Between two commands the lagged force is monotone, so its extremes are
        at the window's ends and at the commands' stamps."""
        k0 = bisect.bisect_right(self.stamps, start + 1e-9) - 1
        if k0 < 0:
            return None
        k1 = bisect.bisect_right(self.stamps, end + 1e-9) - 1
        m, p = self.m, self.p
        rows = self._rows[self._first + k0:self._first + k1 + 1]
        e0, e1 = self.expected(k0, start), self.expected(k1, end)
        f_low, f_high = np.minimum(e0, e1), np.maximum(e0, e1)
        if k1 > k0:
            lagged = rows[1:, m + p:]
            f_low, f_high = np.minimum(lagged.min(axis=0), f_low), np.maximum(lagged.max(axis=0), f_high)
        tensions = rows[:, :m]
        return tensions.min(axis=0), tensions.max(axis=0), f_low, f_high


class ActuatorMonitor:
    """Judges cables and thrusters from the commands sent against the measurements."""

    def __init__(self, model: HctRovModel, settings: HealthSettings | None = None) -> None:
        self.model = model
        self.settings = settings or HealthSettings()
        self.names = list(model.cables.names) + list(model.thrusters.names)
        self.failures: dict[str, ActuatorFailure] = {}
        self.reset()

    # -- state --------------------------------------------------------------------------------

    def reset(self) -> None:
        m, n = self.model.m, self.model.m + self.model.p
        self._commands = _Commands(m, self.model.p, self.settings.thruster_time_constant)
        self._samples: list[tuple[float, int, FloatArray]] = []  # (stamp, stream, values)
        self._since = np.full(n, np.nan)   # first stamp of the current disagreement
        self._agree = np.full(n, np.nan)   # first stamp of consistent evidence under a probe
        self._last_stamp = [-math.inf, -math.inf]  # per stream: cells 0, ESC 1
        self._stream_from = [-math.inf, -math.inf]  # per stream: judge samples from this stamp
        self._commands_from = -math.inf    # after a gap in the commands
        self._judge_from = -math.inf       # after a safe hold
        self._taking_up = np.zeros(m, dtype=bool)  # cables out of slack, not yet taut
        self._common_cause = True  # every judged cable slack at once may be a load lost
        self._take_up_until = np.zeros(m)
        self._failed_count = dict.fromkeys(self.names, 0)
        self._retest_at: dict[str, float] = {}
        self.probing: dict[str, float] = {}  # actuator on trial -> since [s]
        self.failures.clear()

    @property
    def failed(self) -> list[str]:
        """Declared failed and not recovered (on trial included)."""
        return list(self.failures)

    @property
    def out_of_service(self) -> list[str]:
        """Failed and not on trial: what the allocation leaves out."""
        return [n for n in self.failures if n not in self.probing]

    def probe_limits(self) -> dict[str, tuple[float, float]]:
        """The band [N] each thruster on trial is held in: around the probe force, so that a
        dead one costs the allocation little and a healthy one gives evidence."""
        f = self.settings.thruster_probe_force
        return {name: (0.9 * f, 1.1 * f) for name in self.probing}

    def hold(self, t: float) -> None:
        """The actuators are in the safe hold at time t [s] (no commands, or the allocator just
        started): judge nothing until `arming_time` after the last such call.

        Out of a hold the cables are slack where the (buoyant) vehicle drifted and the
        thrusters spin up from rest: for a few tenths of a second a healthy cable reads 0 N
        under its command, which the check would take for a broken one (measured: two cables
        declared failed after an allocator respawn mid-move).
        """
        self._judge_from = t + self.settings.arming_time
        self._samples.clear()
        self._since[:] = np.nan
        self._agree[:] = np.nan

    def armed(self, t: float) -> bool:
        """Whether evidence at t [s] counts: not within `arming_time` of a hold."""
        return t >= self._judge_from - 1e-9

    def clear(self) -> list[str]:
        """Take every failed actuator back (the operator's call); returns their names."""
        names = list(self.failures)
        self.failures.clear()
        self.probing.clear()
        self._retest_at.clear()
        self._failed_count = dict.fromkeys(self.names, 0)
        self._since[:] = np.nan
        self._agree[:] = np.nan
        return names

    # -- inputs -------------------------------------------------------------------------------

    def command(self, stamp: float, tensions: FloatArray, thrusts: FloatArray,
                modes: FloatArray) -> None:
        """The commands sent at `stamp` [s]: tensions [N] (m,), thrusts [N] (p,), winch modes."""
        s = self.settings
        history = self._commands
        modes = np.asarray(modes)
        if history.stamps:
            if stamp <= history.stamps[-1]:
                return  # already known (a replay passes the same commands again)
            if stamp - history.stamps[-1] > s.max_gap + 1e-9:
                self._commands_from = stamp + s.telemetry_latency
                self._since[:] = np.nan
            out_of_slack = (history.modes == SLACK) & (modes != SLACK)
            self._taking_up |= out_of_slack
            self._take_up_until = np.where(out_of_slack, stamp + s.take_up_time,
                                           self._take_up_until)
        history.add(stamp, np.asarray(tensions, dtype=float), np.asarray(thrusts, dtype=float),
                    modes)

    def cells(self, stamp: float, tensions: FloatArray) -> None:
        """A load-cell sample [N] (m,) stamped `stamp` [s]; judged at the next `update`."""
        self._samples.append((stamp, 0, np.asarray(tensions, dtype=float)))

    def esc(self, stamp: float, thrusts: FloatArray) -> None:
        """An ESC telemetry sample [N] (p,) stamped `stamp` [s]; judged at the next `update`."""
        self._samples.append((stamp, 1, np.asarray(thrusts, dtype=float)))

    # -- judging ------------------------------------------------------------------------------

    def update(self, now: float) -> list[MonitorEvent]:
        """Judge the samples received since the last call, in stamp order, and start the trials
        that are due at `now` [s]. Returns what happened."""
        events: list[MonitorEvent] = []
        for name, due in list(self._retest_at.items()):
            if now >= due - 1e-9:
                del self._retest_at[name]
                self.probing[name] = now
                k = self.names.index(name)
                self._agree[k] = self._since[k] = np.nan
                events.append(MonitorEvent('probe', name, now, 'back in the allocation on '
                                           'trial, held near the probe force'))
        samples, self._samples = sorted(self._samples, key=lambda x: (x[0], x[1])), []
        for stamp, stream, values in samples:
            events += self._judge(now, stamp, stream, values)
        oldest = now - self.settings.sample_timeout - self.settings.telemetry_latency
        self._commands.forget_before(oldest)
        return events

    def _judge(self, now: float, stamp: float, stream: int, values: FloatArray
               ) -> list[MonitorEvent]:
        s = self.settings
        m, p = self.model.m, self.model.p
        idx = slice(0, m) if stream == 0 else slice(m, m + p)
        last = self._last_stamp[stream]
        if not stamp > last:
            return []  # a repeat, or stamped in the past: no new evidence
        self._last_stamp[stream] = stamp
        if math.isfinite(last) and stamp - last > s.max_gap + 1e-9:
            # A gap: the hardware may be working through late commands (after an outage
            # longer than a timeout, a restarted driver, from rest).
            wait = s.arming_time if stamp - last > s.sample_timeout else s.telemetry_latency
            self._stream_from[stream] = stamp + wait
        window = self._commands.window(stamp - s.telemetry_latency, stamp)
        if window is None or now - stamp > s.sample_timeout + 1e-9 or \
                stamp < max(self._stream_from[stream], self._commands_from,
                            self._judge_from) - 1e-9:
            self._since[idx] = np.nan
            self._agree[idx] = np.nan
            return []
        t_low, t_high, f_low, f_high = window
        finite = np.isfinite(values)
        if stream == 0:
            judged = t_low >= s.cable_min_command
            bad = judged & (values < s.cable_loss_fraction * t_low)
            # Out of slack: judged from the first taut reading, or after the take-up time.
            self._taking_up &= ~((judged & ~bad & finite) | (stamp >= self._take_up_until))
            judged &= ~self._taking_up
            bad &= judged
        else:
            def tolerance(f: FloatArray) -> FloatArray:
                return s.thrust_tolerance + s.thrust_tolerance_fraction * np.abs(f)
            bad = (values < f_low - tolerance(f_low)) | (values > f_high + tolerance(f_high))
            # Evidence of health needs a force a dead thruster could not fake.
            judged = np.minimum(np.abs(f_low), np.abs(f_high)) * (np.sign(f_low) == np.sign(f_high)) \
                >= 0.5 * s.thruster_probe_force
            judged = judged | bad
        bad &= finite
        if stream == 0 and self._common_cause and np.count_nonzero(bad) >= 2 and \
                np.array_equal(bad, judged & finite):
            return self._load_lost(stamp, values, t_low, bad)
        good = finite & ~bad & judged
        if stream == 0 and np.any(good):
            self._common_cause = True  # taut again: the next all-slack is a new event
        since, agree = self._since[idx], self._agree[idx]
        since[:] = np.where(bad, np.where(np.isnan(since), stamp, since), np.nan)
        agree[:] = np.where(good, np.where(np.isnan(agree), stamp, agree), np.nan)
        events = []
        wait = s.detection_time + (s.thrust_settle_time if stream == 1 else 0.0)
        if not self.probing and not np.any(stamp - since >= wait - 1e-9):
            return events  # nothing due (NaN: no disagreement) and nobody on trial
        for j in range(len(values)):
            k = idx.start + j
            name = self.names[k]
            on_trial = name in self.probing
            if name in self.failures and not on_trial:
                continue
            if not np.isnan(since[j]) and stamp - since[j] >= wait - 1e-9:
                if stream == 0:
                    reason = (f'load cell reads {values[j]:.1f} N under a commanded '
                              f'{t_low[j]:.1f} N for {stamp - since[j]:.2f} s: cable broken '
                              f'or slipped')
                else:
                    gives = f_low[j] if values[j] < f_low[j] else f_high[j]
                    reason = (f'ESC reports {values[j]:.1f} N where the command gives '
                              f'{gives:.1f} N, for {stamp - since[j]:.2f} s: thruster failed')
                events.append(self._declare(name, stamp, reason))
                since[j] = np.nan
            elif on_trial and not np.isnan(agree[j]) and \
                    stamp - agree[j] >= s.recovery_time - 1e-9:
                del self.probing[name], self.failures[name]
                what = 'load cell' if stream == 0 else 'ESC'
                events.append(MonitorEvent('recovered', name, stamp, (
                    f'{what} agrees with the command for {stamp - agree[j]:.2f} s under the '
                    f'probe')))
                agree[j] = np.nan
        return events

    def _load_lost(self, stamp: float, values: FloatArray, commanded: FloatArray,
                   lost: FloatArray) -> list[MonitorEvent]:
        """Every cable judged reads slack at once: not that many breaks at one instant, but the
        vehicle freed of its load (a dropped payload) and moving toward the anchors faster
        than the drums reel in. The cables are taken up (judged again once taut, or after
        `take_up_time`, as out of MODE_SLACK); said once, until a cable reads taut again:
        cables still slack after the take-up are failures."""
        s = self.settings
        idx = slice(0, self.model.m)
        # Once: cables still slack after the take-up are judged as they come (failures).
        self._common_cause = False
        self._taking_up |= lost
        self._take_up_until = np.where(lost, stamp + s.take_up_time, self._take_up_until)
        self._since[idx] = np.nan
        self._agree[idx] = np.nan
        names = [n for n, k in zip(self.model.cables.names, lost) if k]
        reason = (f'{", ".join(names)} read {", ".join(f"{v:.1f}" for v in values[lost])} N '
                  f'under commanded {", ".join(f"{v:.0f}" for v in commanded[lost])} N at '
                  f'once: the vehicle was freed of its load (a dropped payload?), not '
                  f'{len(names)} broken cables')
        return [MonitorEvent('load_lost', 'cables', float(stamp), reason)]

    def _declare(self, name: str, stamp: float, reason: str) -> MonitorEvent:
        self.probing.pop(name, None)
        self._failed_count[name] += 1
        n = self._failed_count[name]
        if self.names.index(name) >= self.model.m:  # thrusters only (see the module's text)
            self._retest_at[name] = stamp + self.settings.retest_time * min(2 ** (n - 1), 16)
        self.failures[name] = ActuatorFailure(name, float(stamp), reason)
        return MonitorEvent('failure', name, float(stamp), reason)


def abandon_reason(failed: list[str], wrench_error: FloatArray, abort_time: float) -> str:
    """Why a mission is abandoned, in the words the loop, the node and the bag share: the
    failed actuators (none: beyond capacity), the largest wrench error component and the
    missing wrench [fx, fy, fz, mx, my, mz] [N, N m] after abort_time [s]."""
    missing = ', '.join(f'{v:.0f}' for v in np.asarray(wrench_error, dtype=float))
    who = f'with {", ".join(failed)} out' if failed else 'beyond capacity:'
    return (f'{who} the actuators miss up to {float(np.max(np.abs(wrench_error))):.0f} N of '
            f'the wanted wrench for {abort_time:g} s (missing [{missing}] N, N m)')


# What allocator_node says on /diagnostics when the monitor acts, and how a bag reader gets the
# event back out: one wording, written and parsed here.
_WORDING = {'failure': (' failed: ', '; left out of the allocation'),
            'probe': (' on trial: ', ''),
            'recovered': (' recovered: ', '; back in the allocation'),
            'load_lost': (' lost their load: ', '; the payload is taken as gone and the cables '
                          'are taken up')}
_ABANDONED = ('mission abandoned: ', '; holding this pose, every actuator inside its limits '
              '(the clear_failures service resumes)')


def monitor_message(event: MonitorEvent) -> str:
    head, tail = _WORDING[event.kind]
    return event.name + head + event.reason + tail


def failure_message(failure: ActuatorFailure) -> str:
    return monitor_message(MonitorEvent('failure', failure.name, failure.t, failure.reason))


def abandon_message(reason: str) -> str:
    return _ABANDONED[0] + reason + _ABANDONED[1]


def event_in_message(text: str) -> tuple[str, str, str] | None:
    """(kind, actuator name, reason) from a `monitor_message` or ("abandon", '', reason)
    from an `abandon_message`; None from any other text."""
    if text.startswith(_ABANDONED[0]) and text.endswith(_ABANDONED[1]):
        return 'abandon', '', text[len(_ABANDONED[0]):-len(_ABANDONED[1])]
    for kind, (head, tail) in _WORDING.items():
        name, sep, rest = text.partition(head)
        if sep and name and ' ' not in name and rest.endswith(tail):
            return kind, name, rest[:len(rest) - len(tail)]
    return None

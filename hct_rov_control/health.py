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
taut (or `take_up_time` has passed); NaN readings. Every judged cable slack at once is not
four breaks but a load let go of (`load_lost`); within 0.3 s of drums locking for a weigh it
must last `detection_time` first (drums that lock under a moving vehicle ring, every cable
slack for tens of milliseconds).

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

import dataclasses
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hct_rov_control import _native
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.parameter_ranges import upper

FloatArray = np.ndarray

#: A take-up goes on while the vehicle springs on its cables, up to this many take-up times
#: after the load was let go of (`ActuatorMonitor.prolong_take_up`).
TAKE_UP_PROLONGATION = 4.0
#: A sample's (stamp, stream): the order it is judged in.
_STAMP_AND_STREAM = operator.itemgetter(0, 1)
#: MonitorCore.judge's verdicts, as the ints it returns.
_NOTHING, _LOAD_LOST = int(_native.Verdict.NOTHING), int(_native.Verdict.LOAD_LOST)

_DEFAULTS = {
    'detection_time': 0.1,           # disagreement that long declares a failure [s]
    'cable_min_command': 20.0,       # below this commanded tension a cable is not judged [N]
    'cable_loss_fraction': 0.2,      # measured under this fraction of the command: lost
    'thrust_tolerance': 1.5,         # thrust disagreement tolerated, plus ... [N]
    'thrust_tolerance_fraction': 0.2,# ... this fraction of the command
    'thrust_settle_time': 0.1,       # extra wait before a thruster is judged [s]
    'thruster_time_constant': 0.05,  # spin-up lag the reported force follows [s]
    'abort_time': 0.5,               # degraded and short of the wrench this long [s]
    'abort_force_tolerance': 5.0,    # short only by more than this on a force axis [N]
    'abort_moment_tolerance': 1.0,   # ... or on a moment axis [N m]
    'abort_position_error': 0.05,    # ... or by any amount this far off track [m]
    'arming_time': 1.0,              # after a safe hold or an outage, no judging [s]
    'telemetry_latency': 0.25,       # a measurement may answer a command this old [s]
    'max_gap': 0.05,                 # stamps further apart than this: a gap [s]
    'sample_timeout': 0.3,           # a sample older than this is no evidence [s]
    'take_up_time': 2.0,             # a cable out of slack is judged after this at the latest [s]
    'retest_time': 5.0,              # a failed actuator is probed after this (doubling) [s]
    'recovery_time': 1.0,            # consistent that long under the probe: recovered [s]
    'thruster_probe_force': 4.0,     # a probed thruster is held near this force [N]
}


@dataclass(frozen=True)
class HealthSettings:
    """The monitor's settings (`health.*`); each one's default and meaning: `_DEFAULTS`; its
    range: `parameter_ranges`."""

    detection_time: float = _DEFAULTS['detection_time']
    cable_min_command: float = _DEFAULTS['cable_min_command']
    cable_loss_fraction: float = _DEFAULTS['cable_loss_fraction']
    thrust_tolerance: float = _DEFAULTS['thrust_tolerance']
    thrust_tolerance_fraction: float = _DEFAULTS['thrust_tolerance_fraction']
    thrust_settle_time: float = _DEFAULTS['thrust_settle_time']
    thruster_time_constant: float = _DEFAULTS['thruster_time_constant']
    abort_time: float = _DEFAULTS['abort_time']
    abort_force_tolerance: float = _DEFAULTS['abort_force_tolerance']
    abort_moment_tolerance: float = _DEFAULTS['abort_moment_tolerance']
    abort_position_error: float = _DEFAULTS['abort_position_error']
    arming_time: float = _DEFAULTS['arming_time']
    telemetry_latency: float = _DEFAULTS['telemetry_latency']
    max_gap: float = _DEFAULTS['max_gap']
    sample_timeout: float = _DEFAULTS['sample_timeout']
    take_up_time: float = _DEFAULTS['take_up_time']
    retest_time: float = _DEFAULTS['retest_time']
    recovery_time: float = _DEFAULTS['recovery_time']
    thruster_probe_force: float = _DEFAULTS['thruster_probe_force']

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'HealthSettings':
        return HealthSettings(**{name: positive_parameter(params, f'health.{name}', default)
                                 for name, default in _DEFAULTS.items()})

    @staticmethod
    def description(name: str) -> str:
        """What the setting means, with its unit and range (the node's parameter text)."""
        return (f'Actuator monitor: {name} (default {_DEFAULTS[name]:g}, at most '
                f'{upper("health." + name):g}; docs/faults.md).')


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
        # The commands in force around each sample's stamp, the evidence and its clocks are
        # the compiled core's (native/health.hpp); the failures, trials and words are here.
        self._core = _native.MonitorCore(self.model.m, self.model.p,
                                         dataclasses.asdict(self.settings))
        self._samples: list[tuple[float, int, FloatArray]] = []  # (stamp, stream, values)
        self._failed_count = dict.fromkeys(self.names, 0)
        self._retest_at: dict[str, float] = {}
        self.probing: dict[str, float] = {}  # actuator on trial -> since [s]
        self.failures.clear()
        self._let_go_at = -np.inf  #: when the last load was let go of (a take-up began) [s]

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
        self._core.hold(t)
        self._samples.clear()

    def load_released(self, t: float) -> None:
        """The gripper let go of its load at t [s] (or a weigh lost a cable): a hold, and no
        cable judged for `take_up_time`.

        The vehicle, freed of the object's weight, springs toward the anchors faster than the
        drums reel in, and bounces on its cables as they are taken up: they read slack for
        longer than `arming_time`, and a taut reading in a bounce says nothing of the next
        (measured: healthy cables declared broken 1.1 and 1.2 s after a half-lifted 250 kg
        object was let go, and the vehicle, left on two cables, fell to the floor).
        """
        self.hold(t)
        self._core.take_up(t)
        self._let_go_at = t

    def prolong_take_up(self, t: float) -> bool:
        """The vehicle still springs on its cables at t [s] (the caller's judgement: it moves
        faster than it is ever commanded to): the take-up goes on, `take_up_time` from t, for
        at most TAKE_UP_PROLONGATION take-up times after the load was let go. Returns whether
        it did.

        A cable the vehicle runs toward faster than its drum reels in reads slack under its
        command, and a bounce's taut reading says nothing of the next (measured on the wall
        clock under CPU load: after a cable broke under 250 kg and the object was released,
        the vehicle bounced at the surface at up to 0.7 m/s, and two healthy cables read 0 N
        under 600 N once the 2 s take-up was over; declared broken, they left the vehicle on
        one cable, and it fell to the floor)."""
        s = self.settings
        if not self._core.in_take_up(t) or \
                t - self._let_go_at >= TAKE_UP_PROLONGATION * s.take_up_time:
            return False
        self._core.take_up(t)
        return True

    def armed(self, t: float) -> bool:
        """Whether evidence at t [s] counts: not within `arming_time` of a hold."""
        return self._core.armed(t)

    def in_take_up(self, t: float) -> bool:
        """Whether the cables are still being taken up at t [s]: within `take_up_time` of a
        load let go of (`load_released`, or a `load_lost` the monitor found). Their tensions
        are then not what was commanded."""
        return self._core.in_take_up(t)

    def clear(self) -> list[str]:
        """Take every failed actuator back (the operator's call); returns their names."""
        names = list(self.failures)
        self.failures.clear()
        self.probing.clear()
        self._retest_at.clear()
        self._failed_count = dict.fromkeys(self.names, 0)
        self._core.forget_evidence()
        return names

    # -- inputs -------------------------------------------------------------------------------

    def command(self, stamp: float, tensions: FloatArray, thrusts: FloatArray,
                modes: FloatArray) -> None:
        """The commands sent at `stamp` [s]: tensions [N] (m,), thrusts [N] (p,), winch modes.

        Already known (a replay passes the same commands again): ignored. After a gap longer
        than `max_gap` nothing is judged for `telemetry_latency`; a cable out of MODE_SLACK is
        judged from its first taut reading, or `take_up_time` later."""
        self._core.command(stamp, np.asarray(tensions, dtype=float),
                           np.asarray(thrusts, dtype=float), np.asarray(modes, dtype=np.int64))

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
        for name, due in list(self._retest_at.items()) if self._retest_at else ():
            if now >= due - 1e-9:
                del self._retest_at[name]
                self.probing[name] = now
                k = self.names.index(name)
                self._core.agree[k] = self._core.since[k] = np.nan
                events.append(MonitorEvent('probe', name, now, 'back in the allocation on '
                                           'trial, held near the probe force'))
        samples, self._samples = sorted(self._samples, key=_STAMP_AND_STREAM), []
        for stamp, stream, values in samples:
            events += self._judge(now, stamp, stream, values)
        self._core.forget_commands_before(
            now - self.settings.sample_timeout - self.settings.telemetry_latency)
        return events

    def _judge(self, now: float, stamp: float, stream: int, values: FloatArray
               ) -> list[MonitorEvent]:
        """One sample (stream 0: load cells, 1: ESC telemetry): the core weighs the evidence
        and runs the clocks; what it finds due is declared here."""
        core = self._core
        verdict = core.judge(now, stamp, stream, values, bool(self.probing))
        if verdict == _NOTHING:
            return []
        if verdict == _LOAD_LOST:
            self._let_go_at = stamp
            return [self._load_lost(stamp, values, core.t_low, core.lost)]
        s = self.settings
        first = 0 if stream == 0 else self.model.m
        since, agree = core.since[first:first + len(values)], core.agree[first:first + len(values)]
        t_low, f_low, f_high = core.t_low, core.f_low, core.f_high
        wait = s.detection_time + (s.thrust_settle_time if stream == 1 else 0.0)
        events = []
        for j in range(len(values)):
            name = self.names[first + j]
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
                   lost: FloatArray) -> MonitorEvent:
        """Every cable judged reads slack at once: not that many breaks at one instant, but the
        vehicle freed of its load (a dropped payload) and moving toward the anchors faster
        than the drums reel in. The core judges no cable for `take_up_time`, as after
        `load_released` (the vehicle bounces on them meanwhile), and says it once, until a
        cable reads taut again: cables still slack after the take-up are failures."""
        names = [n for n, k in zip(self.model.cables.names, lost) if k]
        reason = (f'{", ".join(names)} read {", ".join(f"{v:.1f}" for v in values[lost])} N '
                  f'under commanded {", ".join(f"{v:.0f}" for v in commanded[lost])} N at '
                  f'once: the vehicle was freed of its load (a dropped payload?), not '
                  f'{len(names)} broken cables')
        return MonitorEvent('load_lost', 'cables', float(stamp), reason)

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
            'load_lost': (' lost their load: ', '; any payload held is taken as gone, the cables '
                          'are taken up'),
            # The supervisor's decisions (name "gripper") and the monitor's lost evidence
            # (name the channel, e.g. "load_cell:cable3").
            'grasp_refused': (' grasp refused: ', '; the gripper opens, the mission flies on '
                              'empty'),
            'release': (' released the object: ', '; its weight leaves the feedforward, the '
                        'mission flies on empty'),
            'dropped': (' lost the object: ', '; its weight leaves the feedforward, the '
                        'mission flies on empty'),
            'input_lost': (' lost to the monitor: ', ''),
            'input_restored': (' back to the monitor: ', '')}
_ABANDONED = ('mission abandoned: ', '; holding this pose, every actuator inside its limits '
              '(the clear_failures service resumes)')


def monitor_message(event: MonitorEvent) -> str:
    return event_message(event.kind, event.name, event.reason)


def event_message(kind: str, name: str, reason: str) -> str:
    """What allocator_node says on /diagnostics of an event of `kind` (a key of the wording)
    on `name` (an actuator, "gripper" or a sensor channel), parsed back by `event_in_message`."""
    head, tail = _WORDING[kind]
    return name + head + reason + tail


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

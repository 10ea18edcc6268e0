"""The actuator monitor's judging written out in numpy: the specification the compiled core
(`hct_rov_control/native/health.hpp`, `_native.MonitorCore`) is held to in
`test_monitor_core.py`. It is the Python judging the monitor ran before the core replaced it, with the core's
interface: `command`, `judge` (a verdict: 0 nothing due,
1 every judged cable slack at once, 2 a clock may have run out), `hold`, `armed`, the clocks
`since` and `agree`, and the last window."""

from __future__ import annotations

import bisect
import math

import numpy as np

HOLD, SLACK = 2, 3  #: hct_rov_msgs/WinchCommand.MODE_HOLD, MODE_SLACK
LOCK_RINGING = 0.3  #: after a drum locks, how long all-slack waits detection_time [s]
NOTHING, LOAD_LOST, DUE = 0, 1, 2


class CommandHistory:
    """The commands sent, by stamp, and e_k, the force a healthy thruster reports at stamp c_k
    (the earlier commands through the spin-up lag of time constant T [s])."""

    def __init__(self, m: int, p: int, T: float) -> None:
        self.m, self.p, self.T = m, p, T
        self.stamps: list[float] = []
        self.rows: list[np.ndarray] = []  # [tensions (m); thrusts (p); e at the stamp (p)]

    def add(self, stamp: float, tensions: np.ndarray, thrusts: np.ndarray) -> None:
        e_now = self.expected(len(self.stamps) - 1, stamp) if self.stamps else np.zeros(self.p)
        self.stamps.append(stamp)
        self.rows.append(np.concatenate([tensions, thrusts, e_now]))

    def forget_before(self, t: float) -> None:
        k = bisect.bisect_right(self.stamps, t) - 1
        if k > 0:
            del self.stamps[:k], self.rows[:k]

    def expected(self, k: int, tau: float) -> np.ndarray:
        m, p = self.m, self.p
        f, e = self.rows[k][m:m + p], self.rows[k][m + p:]
        return f + (e - f) * math.exp(-max(tau - self.stamps[k], 0.0) / self.T)

    def window(self, start: float, end: float):
        """(t_low, t_high, f_low, f_high) over [start, end] [s]; None before any command."""
        k0 = bisect.bisect_right(self.stamps, start + 1e-9) - 1
        if k0 < 0:
            return None
        k1 = bisect.bisect_right(self.stamps, end + 1e-9) - 1
        m, p = self.m, self.p
        rows = np.array(self.rows[k0:k1 + 1])
        e0, e1 = self.expected(k0, start), self.expected(k1, end)
        f_low, f_high = np.minimum(e0, e1), np.maximum(e0, e1)
        if k1 > k0:
            lagged = rows[1:, m + p:]
            f_low = np.minimum(lagged.min(axis=0), f_low)
            f_high = np.maximum(lagged.max(axis=0), f_high)
        return rows[:, :m].min(axis=0), rows[:, :m].max(axis=0), f_low, f_high


class ReferenceCore:
    """`_native.MonitorCore` in numpy: m cables, p thrusters, `s` the HealthSettings."""

    def __init__(self, m: int, p: int, s) -> None:
        self.m, self.p, self.s = m, p, s
        self.history = CommandHistory(m, p, s.thruster_time_constant)
        self.modes: np.ndarray | None = None
        self.since = np.full(m + p, np.nan)
        self.agree = np.full(m + p, np.nan)
        self.last_stamp = [-math.inf, -math.inf]
        self.stream_from = [-math.inf, -math.inf]
        self.commands_from = -math.inf
        self.judge_from = -math.inf
        self.cables_from = -math.inf
        self.taking_up = np.zeros(m, dtype=bool)
        self.take_up_until = np.zeros(m)
        self.common_cause = True
        self.lost = np.zeros(m, dtype=bool)
        self.slack_since = math.nan  #: every judged cable slack on ringing drums since
        self.locked_at = np.full(m, -math.inf)  #: the stamp of the command that locked it
        self.t_low = self.f_low = self.f_high = None

    def hold(self, t: float) -> None:
        self.judge_from = t + self.s.arming_time
        self.forget_evidence()

    def armed(self, t: float) -> bool:
        return t >= self.judge_from - 1e-9

    def in_take_up(self, t: float) -> bool:
        return t < self.cables_from - 1e-9

    def take_up(self, t: float) -> None:
        self.cables_from = t + self.s.take_up_time
        self.slack_since = math.nan
        self.since[:self.m] = np.nan
        self.agree[:self.m] = np.nan

    def forget_evidence(self) -> None:
        self.since[:] = np.nan
        self.agree[:] = np.nan
        self.slack_since = math.nan

    def forget_commands_before(self, t: float) -> None:
        self.history.forget_before(t)

    def command(self, stamp: float, tensions, thrusts, modes) -> bool:
        s, h = self.s, self.history
        modes = np.asarray(modes)
        if h.stamps:
            if stamp <= h.stamps[-1]:
                return False
            if stamp - h.stamps[-1] > s.max_gap + 1e-9:
                self.commands_from = stamp + s.telemetry_latency
                self.since[:] = np.nan
            out_of_slack = (self.modes == SLACK) & (modes != SLACK)
            self.taking_up |= out_of_slack
            self.take_up_until = np.where(out_of_slack, stamp + s.take_up_time,
                                          self.take_up_until)
            self.locked_at = np.where((self.modes != HOLD) & (modes == HOLD), stamp,
                                      self.locked_at)
        else:
            self.locked_at = np.where(modes == HOLD, stamp, self.locked_at)
        h.add(stamp, np.asarray(tensions, dtype=float), np.asarray(thrusts, dtype=float))
        self.modes = modes
        return True

    def judge(self, now: float, stamp: float, stream: int, values, probing: bool) -> int:
        s, m, p = self.s, self.m, self.p
        values = np.asarray(values, dtype=float)
        idx = slice(0, m) if stream == 0 else slice(m, m + p)
        last = self.last_stamp[stream]
        if not stamp > last:
            return NOTHING
        self.last_stamp[stream] = stamp
        if math.isfinite(last) and stamp - last > s.max_gap + 1e-9:
            wait = s.arming_time if stamp - last > s.sample_timeout else s.telemetry_latency
            self.stream_from[stream] = stamp + wait
        window = self.history.window(stamp - s.telemetry_latency, stamp)
        if window is None or now - stamp > s.sample_timeout + 1e-9 or \
                stamp < max(self.stream_from[stream], self.commands_from,
                            self.judge_from) - 1e-9:
            self.since[idx] = np.nan
            self.agree[idx] = np.nan
            return NOTHING
        t_low, _, f_low, f_high = window
        self.t_low, self.f_low, self.f_high = t_low, f_low, f_high
        finite = np.isfinite(values)
        if stream == 0:
            judged = t_low >= s.cable_min_command
            bad = judged & (values < s.cable_loss_fraction * t_low)
            self.taking_up &= ~((judged & ~bad & finite) | (stamp >= self.take_up_until))
            judged &= ~self.taking_up & (stamp >= self.cables_from - 1e-9)
            bad &= judged
        else:
            def tolerance(f):
                return s.thrust_tolerance + s.thrust_tolerance_fraction * np.abs(f)
            bad = (values < f_low - tolerance(f_low)) | (values > f_high + tolerance(f_high))
            judged = np.minimum(np.abs(f_low), np.abs(f_high)) * \
                (np.sign(f_low) == np.sign(f_high)) >= 0.5 * s.thruster_probe_force
            judged = judged | bad
        bad &= finite
        if stream == 0 and self.common_cause and np.count_nonzero(bad) >= 2 and \
                np.array_equal(bad, judged & finite):
            if np.all((self.modes[bad] == HOLD) & (stamp - self.locked_at[bad] < LOCK_RINGING)):
                # drums ringing after they locked: lasting detection_time
                if math.isnan(self.slack_since):
                    self.slack_since = stamp
                if stamp - self.slack_since < s.detection_time - 1e-9:
                    return NOTHING
            self.common_cause = False
            self.lost = bad.copy()
            self.take_up(stamp)
            return LOAD_LOST
        if stream == 0:
            self.slack_since = math.nan
        good = finite & ~bad & judged
        if stream == 0 and np.any(good):
            self.common_cause = True
        since, agree = self.since[idx], self.agree[idx]
        since[:] = np.where(bad, np.where(np.isnan(since), stamp, since), np.nan)
        agree[:] = np.where(good, np.where(np.isnan(agree), stamp, agree), np.nan)
        wait = s.detection_time + (s.thrust_settle_time if stream == 1 else 0.0)
        return DUE if probing or np.any(stamp - since >= wait - 1e-9) else NOTHING

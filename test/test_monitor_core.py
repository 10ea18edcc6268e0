"""The compiled judging of the actuator monitor (`_native.MonitorCore`) against its numpy
specification (`helpers/monitor_reference.py`), on the same random streams: commands with
winch-mode changes, samples late by up to 50 ms, gaps of up to 3 s (a stalled process, a
restarted driver), NaN readings, broken cables, dead thrusters, holds, loads let go of. Every verdict, every
clock and every window agree exactly, from t = 0 (lockstep) and from an epoch-sized wall
clock (1.8e9 s, where a float loses its low bits)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hct_rov_control import _native
from hct_rov_control.health import HealthSettings
from helpers.monitor_reference import DUE, LOAD_LOST, NOTHING, ReferenceCore

VERDICT = {int(_native.Verdict.NOTHING): NOTHING, int(_native.Verdict.LOAD_LOST): LOAD_LOST,
           int(_native.Verdict.DUE): DUE}
STEPS = 3000


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


@pytest.mark.parametrize('t0', [0.0, 1.8e9])
@pytest.mark.parametrize('seed', range(4))
def test_the_compiled_judging_agrees_exactly_with_its_numpy_specification(lirmm, seed, t0):
    m, p = lirmm.m, lirmm.p
    settings = HealthSettings()
    ref = ReferenceCore(m, p, settings)
    core = _native.MonitorCore(m, p, dataclasses.asdict(settings))
    rng = np.random.default_rng(seed)
    t, modes = t0, np.zeros(m, dtype=np.int64)
    tensions, thrusts = np.full(m, 200.0), rng.normal(0.0, 20.0, p)
    verdicts = {NOTHING: 0, LOAD_LOST: 0, DUE: 0}
    broken, dead, fault_until = 0, 0, -1  # a cable reading 0 N, a thruster giving 0 N, until
    for k in range(STEPS):
        t += 0.01 if rng.random() > 0.01 else rng.uniform(0.05, 3.0)
        if rng.random() < 0.02:
            modes = rng.choice([0, 2, 3], m).astype(np.int64)
        if rng.random() < 0.1:
            tensions, thrusts = rng.uniform(0.0, 400.0, m), rng.normal(0.0, 20.0, p)
        assert ref.command(t, tensions, thrusts, modes) == \
            core.command(t, tensions, thrusts, modes)
        if rng.random() < 0.005:
            ref.hold(t)
            core.hold(t)
        if rng.random() < 0.003:  # a load let go of
            ref.take_up(t)
            core.take_up(t)
        lag = rng.uniform(0.0, 0.05)
        cells = tensions * rng.uniform(0.0, 1.2, m) if rng.random() < 0.2 else \
            tensions + rng.normal(0.0, 1.0, m)
        if rng.random() < 0.01:
            cells[rng.integers(m)] = np.nan
        if rng.random() < 0.02:  # every cable slack at once: a load lost
            cells = rng.uniform(0.0, 2.0, m)
        esc = thrusts + rng.normal(0.0, 0.5, p) if rng.random() > 0.05 else np.zeros(p)
        if fault_until < k and rng.random() < 0.01:
            broken, dead, fault_until = rng.integers(m), rng.integers(p), k + rng.integers(20, 80)
        if k <= fault_until:
            cells[broken], esc[dead] = 0.0, 0.0
        now = t + rng.uniform(0.0, 0.02)
        probing = rng.random() < 0.05
        for stream, values in ((0, cells), (1, esc)) if rng.random() > 0.02 else ():
            expected = ref.judge(now, t - lag, stream, values, probing)
            got = VERDICT[core.judge(now, t - lag, stream, values, probing)]
            assert got == expected, (seed, k, stream)
            verdicts[got] += 1
            if got != NOTHING:
                assert _same(core.t_low, ref.t_low) and _same(core.f_low, ref.f_low) and \
                    _same(core.f_high, ref.f_high), (seed, k)
            if got == LOAD_LOST:
                assert _same(core.lost, ref.lost), (seed, k)
            if got == DUE:  # as the monitor does once it has declared: the clock restarts
                first = 0 if stream == 0 else m
                due = first + np.flatnonzero(t - lag - ref.since[first:first + len(values)]
                                             >= 0.1)
                ref.since[due] = np.nan
                core.since[due] = np.nan
        assert _same(core.since, ref.since) and _same(core.agree, ref.agree), (seed, k)
        assert core.armed(now) == ref.armed(now)
        assert core.in_take_up(now) == ref.in_take_up(now)
        ref.forget_commands_before(now - 0.55)
        core.forget_commands_before(now - 0.55)
    # The streams reached every verdict: the comparison covered each branch.
    assert min(verdicts.values()) > 0, verdicts

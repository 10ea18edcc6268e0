"""The real-hardware contract as numbers: what `hct-rov check-driver` measures a driver against
(docs/hardware.md), and how it says so. No rclpy here.

A stream is what arrived on one topic: per message its arrival time, its header stamp, its
names and the length of each value array. From it come the rate, the largest gap between
stamps, whether the stamps only go forward, and how old the samples are when they arrive.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

#: The rates a driver's topics must keep at least [Hz] (None: optional topic).
MIN_RATE = {'winches/encoders': 50.0, 'winches/load_cells': 50.0, 'thrusters/state': 50.0,
            'imu': 50.0, 'pressure': 10.0}
#: The topics that say a driver is there (check-driver waits for them).
DISCOVERY = ('winches/encoders', 'winches/load_cells')
#: Topics a driver set must publish: the estimator fuses the IMU and the depth with the
#: cables, and without them runs degraded for as long as they are missing. The others are
#: checked when present.
REQUIRED = (*DISCOVERY, 'imu', 'pressure')
#: What a missing optional topic costs.
OPTIONAL_COST = {'thrusters/state': 'without it a dead thruster is not detected, only '
                                    'declared (disabled_actuators)'}
#: A sample may be at most this old on arrival [s] (clock sync plus transport), judged at the
#: AGE_PERCENTILE-th percentile of a stream's ages: a clock offset or a driver that sends its
#: samples in bursts moves most of them, while a stall of the checking process itself (a
#: loaded machine: 140 ms once in CI, the mock's p99 then 139 ms against its usual 3 ms)
#: moves only the few that arrive during it.
MAX_AGE = 0.05
AGE_PERCENTILE = 90
#: A sample may arrive at most this long before its own stamp [s], judged at the
#: (100 - AGE_PERCENTILE)-th percentile: more means the driver's clock runs ahead of the
#: suite's (the nodes drop a sample stamped 0.1 s ahead; in between, every estimate and
#: watchdog would be judged on a skewed clock).
MAX_AHEAD = 0.01
#: The watchdog: no command for WATCHDOG_TIMEOUT and the driver holds and stops; the check
#: allows a sample period, transport and the thrusters' spin-down (a T200 takes about 0.1 s
#: from 4 N to under 0.5 N) [s].
WATCHDOG_TIMEOUT = 0.5
WATCHDOG_ALLOWANCE = 0.15
#: A held drum moves less than this [m]; a slack cable reads under this [N].
HOLD_TOLERANCE = 2e-3
SLACK_TENSION = 3.0
#: Tension tracking: within this plus a fraction of the command [N].
TENSION_TOLERANCE, TENSION_FRACTION = 10.0, 0.2
#: ESC telemetry against the command: within this plus a fraction [N].
THRUST_TOLERANCE, THRUST_FRACTION = 1.5, 0.2


@dataclass
class Stream:
    """What arrived on one topic (arrival [s], stamp [s], names, value-array lengths)."""

    topic: str
    arrivals: list[float] = field(default_factory=list)
    stamps: list[float] = field(default_factory=list)
    names: list[tuple[str, ...]] = field(default_factory=list)
    sizes: list[tuple[int, ...]] = field(default_factory=list)

    def add(self, arrival: float, stamp: float, names: Sequence[str] = (),
            sizes: Sequence[int] = ()) -> None:
        self.arrivals.append(arrival)
        self.stamps.append(stamp)
        self.names.append(tuple(names))
        self.sizes.append(tuple(sizes))

    @property
    def rate(self) -> float:
        """Messages per second between the first and the last arrival [Hz]."""
        if len(self.arrivals) < 2:
            return 0.0
        return (len(self.arrivals) - 1) / max(self.arrivals[-1] - self.arrivals[0], 1e-9)

    @property
    def largest_gap(self) -> float:
        """The largest step between consecutive stamps [s]."""
        return float(np.max(np.diff(self.stamps))) if len(self.stamps) > 1 else 0.0

    @property
    def unstamped(self) -> int:
        return sum(1 for s in self.stamps if s <= 0.0)

    @property
    def backwards(self) -> int:
        """Stamps that do not go forward (repeats included)."""
        return int(np.sum(np.diff(self.stamps) <= 0.0)) if len(self.stamps) > 1 else 0

    def age(self, percentile: float) -> float:
        """The `percentile`-th percentile of arrival - stamp [s] (NaN with no message)."""
        ages = np.asarray(self.arrivals) - np.asarray(self.stamps)
        return float(np.percentile(ages, percentile)) if len(ages) else float('nan')


@dataclass(frozen=True)
class Check:
    """One line of the table: what was checked, the verdict ("pass", "FAIL", "warn" for an
    optional feature a driver may leave out), what was measured and what the contract asks."""

    name: str
    verdict: str
    measured: str
    required: str

    @property
    def failed(self) -> bool:
        return self.verdict == 'FAIL'


def verdict(ok: bool, optional: bool = False) -> str:
    return 'pass' if ok else ('warn' if optional else 'FAIL')


def stream_checks(stream: Stream, expected_names: Sequence[str] | None) -> list[Check]:
    """Rate, stamps, age and names of one topic's stream."""
    topic, out = stream.topic, []
    need = MIN_RATE.get(topic)
    if need is not None:
        out.append(Check(f'{topic}: rate', verdict(stream.rate >= need),
                         f'{stream.rate:.1f} Hz', f'>= {need:g} Hz'))
    out.append(Check(f'{topic}: stamps', verdict(stream.unstamped == 0 and stream.backwards == 0),
                     f'{stream.unstamped} unstamped, {stream.backwards} not increasing, '
                     f'largest gap {1e3 * stream.largest_gap:.0f} ms',
                     'every message stamped with its sample time, increasing'))
    if stream.unstamped == 0:
        low = 100 - AGE_PERCENTILE
        early, p50, judged, p99 = (stream.age(q) for q in (low, 50, AGE_PERCENTILE, 99))
        out.append(Check(f'{topic}: sample age', verdict(-MAX_AHEAD <= early and
                                                         judged <= MAX_AGE),
                         f'p{low} {1e3 * early:.1f} ms, p50 {1e3 * p50:.1f} ms, '
                         f'p{AGE_PERCENTILE} {1e3 * judged:.1f} ms, p99 {1e3 * p99:.1f} ms',
                         f'p{low} >= {-1e3 * MAX_AHEAD:.0f} ms and p{AGE_PERCENTILE} <= '
                         f'{1e3 * MAX_AGE:.0f} ms (clocks in sync, stamped at sampling)'))
    if expected_names is not None:
        wrong = [n for n in stream.names if sorted(n) != sorted(expected_names)]
        sizes = [s for s, n in zip(stream.sizes, stream.names) if any(k != len(n) for k in s)]
        out.append(Check(f'{topic}: names', verdict(not wrong and not sizes),
                         f'{len(wrong)} with other names' + (f' (e.g. {list(wrong[0])})'
                                                             if wrong else '')
                         + f', {len(sizes)} with arrays not matching their names',
                         f'names = {list(expected_names)} (any order)'))
    return out


def table(checks: Sequence[Check]) -> str:
    """The checks as a Markdown table, and the verdict line."""
    rows = ['| check | result | measured | contract |', '| --- | --- | --- | --- |']
    rows += [f'| {c.name} | {c.verdict} | {c.measured} | {c.required} |' for c in checks]
    failed = [c for c in checks if c.failed]
    rows.append('')
    rows.append(f'{len(failed)} of {len(checks)} checks failed' if failed
                else f'all {len(checks)} checks passed')
    return '\n'.join(rows)

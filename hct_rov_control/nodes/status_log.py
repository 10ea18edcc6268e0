"""Which of a node's statuses go to its console log; /diagnostics gets them all.

At rest, a cable that the allocation holds at its tension floor (5 N) reads below the slack
threshold (0.5 N) in about one load-cell sample in a hundred, because the cells have 2 N of
noise. The estimator's status then flips to slack_cable_excluded for a sample and back. When
every change was logged (at most once a second), an operator saw a warning and an "ok" every
second or two for as long as the vehicle hung there: 16 lines in 20 s at rest.

The rule now is that a worse status is logged at once, and a better one (or another of the same
level) only once the status last logged has not been seen for a while. A flickering cable gives
one warning. A cable that is taut again for good is reported "ok" after that while (5 s in
estimator_node: 2 lines in 60 s at rest, where a 2 s while gave 10 in 30 s), and a
status that went away for good ("starting") is followed by what replaced it, flicker or not.
"""

from __future__ import annotations

import math


class SettledStatus:
    """Decides which statuses go to a node's log. A status is logged when it differs from the
    last one logged and either ranks above it (a warning after "ok", an error after a warning)
    or the last one logged has not been seen for `settle` [s]. At most one line is logged every
    `min_interval` [s]."""

    def __init__(self, settle: float, min_interval: float = 1.0) -> None:
        for name, value in (('settle', settle), ('min_interval', min_interval)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0 [s], got {value!r}')
        self.settle = settle
        self.min_interval = min_interval
        self._logged: tuple[str, int] | None = None
        self._logged_seen = -math.inf   # when the status last logged was last seen [s]
        self._last_log = -math.inf

    def says(self, status: str, rank: int, now: float) -> bool:
        """Whether to log `status`, of severity `rank` (0 ok, 1 warning, 2 error), seen at
        `now` [s]. If it is logged, it counts as the last status logged. (The estimator's
        status names the cables left out, so a new set of slack cables is a new status.)"""
        if self._logged is not None and status == self._logged[0]:
            self._logged_seen = now
            return False
        if now - self._last_log < self.min_interval:
            return False
        worse = self._logged is None or rank > self._logged[1]
        if not worse and now - self._logged_seen < self.settle:
            return False
        self._logged, self._logged_seen, self._last_log = (status, rank), now, now
        return True

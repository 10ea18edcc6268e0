"""SettledStatus: which of a node's statuses its log says (plain pytest, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hct_rov_control.nodes.status_log import SettledStatus

OK, WARN, ERROR = 0, 1, 2


def said(log: SettledStatus, statuses) -> list[tuple[float, str]]:
    """The (time [s], status) lines that `log` lets through, for (time, status, rank) inputs."""
    return [(t, s) for t, s, r in statuses if log.says(s, r, t)]


def test_a_flicker_to_slack_and_back_is_one_warning():
    """One load-cell sample in ten reads slack, at 100 Hz for 20 s: the log says "ok", then
    the warning once, and no "ok" again, since the cable is never taut for the 2 s hold."""
    rng = np.random.default_rng(3)
    steps = [(k * 0.01, 'slack_cable_excluded', WARN) if k > 50 and rng.random() < 0.1
             else (k * 0.01, 'ok', OK) for k in range(2000)]
    assert sum(s == 'slack_cable_excluded' for _, s, _ in steps) > 150
    lines = said(SettledStatus(settle=2.0), steps)
    assert [s for _, s in lines] == ['ok', 'slack_cable_excluded']
    assert lines[0][0] == 0.0


def test_a_better_status_is_said_once_the_worse_one_is_gone_and_a_worse_one_at_once():
    log = SettledStatus(settle=2.0)
    steps = [(0.0, 'ok', OK), (5.0, 'slack_cable_excluded', WARN),
             (6.0, 'ok', OK), (6.5, 'slack_cable_excluded', WARN), (8.4, 'ok', OK),
             (8.5, 'ok', OK), (9.6, 'diverged', ERROR), (10.0, 'slack_cable_excluded', WARN),
             (11.5, 'slack_cable_excluded', WARN), (11.7, 'slack_cable_excluded', WARN)]
    assert said(log, steps) == [(0.0, 'ok'), (5.0, 'slack_cable_excluded'), (8.5, 'ok'),
                                (9.6, 'diverged'), (11.7, 'slack_cable_excluded')]


def test_another_status_of_the_same_level_waits_for_the_last_one_to_go():
    log = SettledStatus(settle=2.0)
    steps = [(0.0, 'slack_cable_excluded', WARN), (1.0, 'sensor_excluded', WARN),
             (1.5, 'slack_cable_excluded', WARN), (2.5, 'sensor_excluded', WARN),
             (3.4, 'sensor_excluded', WARN), (3.5, 'sensor_excluded', WARN)]
    assert said(log, steps) == [(0.0, 'slack_cable_excluded'), (3.5, 'sensor_excluded')]


def test_a_status_gone_for_good_is_followed_by_the_flicker_that_replaced_it():
    """"starting" (a warning) and then a cable flickering slack: the log does not stay on
    "starting"; it says what the status is 2 s after "starting" was last seen, then the
    warning (worse than "ok") once."""
    rng = np.random.default_rng(5)
    steps = [(0.0, 'starting', WARN)] + [
        (0.5 + k * 0.01, 'slack_cable_excluded', WARN) if rng.random() < 0.1
        else (0.5 + k * 0.01, 'ok', OK) for k in range(1000)]
    lines = said(SettledStatus(settle=2.0), steps)
    assert lines[0] == (0.0, 'starting')
    assert lines[1][0] == pytest.approx(2.0) and lines[1][1] in ('ok', 'slack_cable_excluded')
    assert [s for _, s in lines][-1] == 'slack_cable_excluded' and len(lines) <= 3


def test_at_most_one_line_a_second_and_nothing_repeated():
    """With no hold (the estimator's events: a sample dropped, a payload refused), every change
    is said, at most once every min_interval; the same event again is not."""
    log = SettledStatus(settle=0.0)
    steps = [(0.0, 'a', WARN), (0.5, 'b', WARN), (1.0, 'b', WARN), (1.2, 'b', WARN),
             (1.5, 'a', WARN), (2.5, 'a', WARN)]
    assert said(log, steps) == [(0.0, 'a'), (1.0, 'b'), (2.5, 'a')]


def test_an_error_waits_for_the_interval_like_any_line():
    log = SettledStatus(settle=2.0, min_interval=1.0)
    assert said(log, [(0.0, 'ok', OK), (0.4, 'diverged', ERROR), (1.0, 'diverged', ERROR)]) \
        == [(0.0, 'ok'), (1.0, 'diverged')]


@pytest.mark.parametrize('field, kwargs', [
    ('settle', {'settle': -1.0}), ('settle', {'settle': math.nan}),
    ('min_interval', {'settle': 1.0, 'min_interval': math.inf}),
    ('min_interval', {'settle': 1.0, 'min_interval': -0.1})])
def test_bad_settings_are_refused_with_the_field_and_value(field, kwargs):
    with pytest.raises(ValueError, match=rf'{field} must be finite and >= 0 \[s\], got'):
        SettledStatus(**kwargs)

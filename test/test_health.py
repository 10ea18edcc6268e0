"""The actuator monitor: what it declares failed, when, and what it does not take as evidence."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.health import ActuatorMonitor, HealthSettings

DT = 0.01


def feed(monitor, t0, t1, tension_cmd, tension, thrust_cmd, thrust):
    """Feed constant samples every DT from t0 to t1 [s]; returns the failures with their times."""
    found = []
    for t in np.arange(t0, t1 + 1e-9, DT):
        found += monitor.update(float(t), tension_cmd, tension, thrust_cmd, thrust)
    return found


@pytest.fixture
def nominal(lirmm):
    return np.full(lirmm.m, 200.0), np.full(lirmm.p, 10.0)


def test_a_broken_cable_is_declared_after_the_detection_time(lirmm, nominal):
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    assert feed(monitor, 0.0, 1.0, tensions, tensions, thrusts, thrusts) == []
    broken = tensions.copy()
    broken[1] = 1.0
    found = feed(monitor, 1.01, 2.0, tensions, broken, thrusts, thrusts)
    assert [f.name for f in found] == ['cable2']
    assert found[0].t == pytest.approx(1.01 + 0.1)
    assert found[0].reason.startswith('load cell reads 1.0 N under a commanded 200.0 N')
    assert monitor.failed == ['cable2']


def test_a_thruster_following_its_spin_up_lag_is_healthy_and_a_dead_one_is_not(lirmm, nominal):
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    lagged = np.zeros(lirmm.p)
    for t in np.arange(0.0, 1.0, DT):  # a step command, reported through the T200's lag
        lagged += (thrusts - lagged) * (1 - np.exp(-DT / 0.05))
        assert monitor.update(float(t), tensions, tensions, thrusts, lagged) == []
    dead = thrusts.copy()
    dead[4] = 0.0
    found = feed(monitor, 1.0, 2.0, tensions, tensions, thrusts, dead)
    assert [f.name for f in found] == ['t5']
    assert found[0].t == pytest.approx(1.0 + 0.2)  # detection plus settle time


def test_nan_readings_and_small_commands_are_not_evidence(lirmm, nominal):
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    nan = np.full(lirmm.m, np.nan)
    assert feed(monitor, 0.0, 2.0, tensions, nan, thrusts, None) == []
    small = np.full(lirmm.m, 10.0)  # under cable_min_command: a slack reading is expected
    assert feed(monitor, 2.0, 4.0, small, np.zeros(lirmm.m), thrusts, thrusts) == []


def test_out_of_a_safe_hold_nothing_is_judged_for_the_arming_time(lirmm, nominal):
    """After an allocator restart the cables read 0 N while the winches take up the slack the
    drifting vehicle left: not a failure. A cable still slack after arming is."""
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    monitor.hold(5.0)
    slack = np.zeros(lirmm.m)
    assert feed(monitor, 5.01, 5.99, tensions, slack, thrusts, thrusts) == []
    found = feed(monitor, 6.0, 6.5, tensions, slack, thrusts, thrusts)
    assert sorted(f.name for f in found) == ['cable1', 'cable2', 'cable3', 'cable4']
    assert all(f.t == pytest.approx(6.0 + 0.1) for f in found)


def test_settings_are_validated(lirmm):
    with pytest.raises(ModelError, match='health.arming_time'):
        HealthSettings.from_parameters({'health.arming_time': -1.0})
    with pytest.raises(ModelError, match='health.cable_loss_fraction'):
        HealthSettings.from_parameters({'health.cable_loss_fraction': 1.5})


def test_the_diagnostics_wording_gives_the_reason_back():
    """allocator_node writes these; a bag reader takes the reason back out of them."""
    from hct_rov_control.health import (ActuatorFailure, abandon_message, failure_message,
                                        reason_in_message)

    failure = ActuatorFailure('cable2', 4.6, 'load cell reads 0.3 N under a commanded 62.1 N')
    assert reason_in_message(failure_message(failure)) == ('cable2', failure.reason)
    assert reason_in_message(abandon_message('with cable2 out ...')) == \
        ('abandoned', 'with cable2 out ...')
    assert reason_in_message('allocation failed: singular') is None
    assert reason_in_message('ok (hct)') is None

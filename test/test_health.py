"""The actuator monitor: what it declares failed, when, what it does not take as evidence, and
how a failed actuator comes back."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.health import ActuatorMonitor, HealthSettings

DT = 0.01
TENSION, HOLD, SLACK = 0, 2, 3


class Bench:
    """A monitor fed as the controller feeds it: each step the command of the previous step,
    stamped with it, then the samples received since, then `update`."""

    def __init__(self, model, settings=None):
        self.model = model
        self.monitor = ActuatorMonitor(model, settings)
        self.found = []
        self.modes = np.full(model.m, TENSION)

    def run(self, t0, t1, tension_cmd, tension, thrust_cmd, thrust, *, latency=0.0,
            sample_every=DT, modes=None):
        """Steps every DT from t0 to t1 [s]; the hardware answers commands `latency` [s] late
        (constant commands here, so only the stamps matter); samples every `sample_every`."""
        modes = self.modes if modes is None else np.asarray(modes)
        for t in np.arange(t0, t1 + 1e-9, DT):
            t = float(t)
            self.monitor.command(t - DT, tension_cmd, thrust_cmd, modes)
            if round(t / sample_every, 6) % 1 == 0:
                stamp = t - latency
                self.monitor.cells(stamp, tension)
                if thrust is not None:
                    self.monitor.esc(stamp, thrust)
            self.found += self.monitor.update(t)
        return self

    def names(self, kind='failure'):
        return [e.name for e in self.found if e.kind == kind]


@pytest.fixture
def nominal(lirmm):
    return np.full(lirmm.m, 200.0), np.full(lirmm.p, 10.0)


def test_a_broken_cable_is_declared_after_the_detection_time(lirmm, nominal):
    tensions, thrusts = nominal
    bench = Bench(lirmm).run(0.0, 1.0, tensions, tensions, thrusts, thrusts)
    assert bench.found == []
    broken = tensions.copy()
    broken[1] = 1.0
    bench.run(1.01, 2.0, tensions, broken, thrusts, thrusts)
    found = [e for e in bench.found if e.kind == 'failure']
    assert [f.name for f in found] == ['cable2']
    assert found[0].t == pytest.approx(1.01 + 0.1)
    assert found[0].reason.startswith('load cell reads 1.0 N under a commanded 200.0 N')
    assert bench.monitor.failed == ['cable2'] == bench.monitor.out_of_service


def test_a_thruster_following_its_spin_up_lag_is_healthy_and_a_dead_one_is_not(lirmm, nominal):
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    lagged = np.zeros(lirmm.p)
    zero = np.zeros(lirmm.p)
    modes = np.zeros(lirmm.m)
    for t in np.arange(0.0, 1.0, DT):  # a step command at 0, reported through the T200's lag
        monitor.command(float(t) - DT, tensions, zero if t == 0.0 else thrusts, modes)
        if t > 0.0:
            lagged += (thrusts - lagged) * (1 - np.exp(-DT / 0.05))
        monitor.esc(float(t), lagged)
        assert monitor.update(float(t)) == []
    dead = thrusts.copy()
    dead[4] = 0.0
    bench = Bench(lirmm)
    bench.monitor = monitor
    bench.run(1.0, 2.0, tensions, tensions, thrusts, dead)
    assert bench.names() == ['t5']
    assert bench.found[0].t == pytest.approx(1.0 + 0.2)  # detection plus settle time


def test_nan_readings_and_small_commands_are_not_evidence(lirmm, nominal):
    tensions, thrusts = nominal
    nan = np.full(lirmm.m, np.nan)
    assert Bench(lirmm).run(0.0, 2.0, tensions, nan, thrusts, None).found == []
    small = np.full(lirmm.m, 10.0)  # under cable_min_command: a slack reading is expected
    assert Bench(lirmm).run(0.0, 2.0, small, np.zeros(lirmm.m), thrusts, thrusts).found == []


def test_out_of_a_safe_hold_nothing_is_judged_for_the_arming_time(lirmm, nominal):
    """After an allocator restart the cables read 0 N while the winches take up the slack the
    drifting vehicle left: not a failure. A cable still slack after arming is."""
    tensions, thrusts = nominal
    bench = Bench(lirmm).run(4.0, 5.0, tensions, tensions, thrusts, thrusts)
    bench.monitor.hold(5.0)
    slack = np.zeros(lirmm.m)
    assert bench.run(5.01, 5.99, tensions, slack, thrusts, thrusts).found == []
    bench.run(6.0, 8.5, tensions, slack, thrusts, thrusts)
    # Every cable slack at once: first taken for a freed vehicle, its cables taken up ...
    assert [(e.kind, e.t) for e in bench.found[:1]] == [('load_lost', pytest.approx(6.0))]
    # ... and still slack after the take-up time (2 s), broken.
    failures = [e for e in bench.found if e.kind == 'failure']
    assert sorted(bench.names()) == ['cable1', 'cable2', 'cable3', 'cable4']
    assert all(f.t == pytest.approx(6.0 + 2.0 + 0.1, abs=0.011) for f in failures)


def test_every_cable_slack_at_once_is_a_load_lost_once_until_taut_again(lirmm, nominal):
    """A dropped payload: the freed vehicle outruns the drums and every cable reads 0 N at
    once. Not four failures: one load_lost, and no cable judged for the take-up time; taut
    again after it, a later drop is said again; one cable slack alone is still a break."""
    tensions, thrusts = nominal
    bench = Bench(lirmm).run(0.0, 1.0, tensions, tensions, thrusts, thrusts)
    slack = np.zeros(lirmm.m)
    bench.run(1.01, 1.5, tensions, slack, thrusts, thrusts)
    bench.run(1.51, 3.5, tensions, tensions, thrusts, thrusts)  # taken up: taut again
    bench.run(3.51, 4.0, tensions, slack, thrusts, thrusts)
    assert [e.kind for e in bench.found] == ['load_lost', 'load_lost']
    assert bench.found[0].name == 'cables' and 'not 4 broken cables' in bench.found[0].reason
    assert bench.monitor.failed == []
    one = tensions.copy()
    one[2] = 0.0
    bench.run(4.01, 6.0, tensions, tensions, thrusts, thrusts)
    bench.run(6.01, 6.5, tensions, one, thrusts, thrusts)
    assert bench.names() == ['cable3']


@pytest.mark.parametrize('slack_for', [0.02, 0.05, 0.09, 0.1, 0.11, 0.2, 1.0])
@pytest.mark.parametrize('drums', ['tension', 'just locked', 'locked 0.5 s before'])
def test_every_cable_slack_on_ringing_drums_is_a_load_lost_only_once_it_lasts(lirmm, nominal,
                                                                            drums, slack_for):
    """Drums that lock under a moving vehicle (a weigh) stop it as a spring, and the barely
    damped cables ring: every cable slack for tens of milliseconds (a grasp that sagged
    before the lock: 70-90 ms). Within 0.3 s of the lock that is a load lost once it has
    lasted `detection_time` (0.1 s), not before; on drums that follow their tensions, or
    locked for longer (an object dropped in the weigh), at once."""
    tensions, thrusts = nominal
    locked = np.full(lirmm.m, HOLD)
    before = locked if drums == 'locked 0.5 s before' else np.full(lirmm.m, TENSION)
    modes = np.full(lirmm.m, TENSION) if drums == 'tension' else locked
    bench = Bench(lirmm).run(0.0, 0.5, tensions, tensions, thrusts, thrusts, modes=before)
    bench.run(0.51, 1.0, tensions, tensions, thrusts, thrusts,
              modes=modes if drums == 'locked 0.5 s before' else before)
    slack = np.zeros(lirmm.m)
    # (the lock, for 'just locked': the command stamped 1.0, in force from the step at 1.01)
    bench.run(1.01, 1.0 + slack_for, tensions, slack, thrusts, thrusts, modes=modes)
    bench.run(1.01 + slack_for, 1.5 + slack_for, tensions, tensions, thrusts, thrusts,
              modes=modes)
    # (the slack samples are stamped 1.01 to 1.0 + slack_for)
    wait = HealthSettings().detection_time
    ringing = drums == 'just locked'
    lasting = not ringing or slack_for - 0.01 >= wait - 1e-9
    assert [e.kind for e in bench.found] == (['load_lost'] if lasting else [])
    if lasting:
        assert bench.found[0].t == pytest.approx(1.01 + (wait if ringing else 0.0), abs=1e-6)


def test_a_sample_is_judged_against_the_commands_of_its_own_stamp(lirmm, nominal):
    """Telemetry that arrives late answers the commands of its stamp, not the latest ones: a
    thrust step is not a failure when the samples describing the time before it come in after
    it (wall clock, a busy machine)."""
    tensions, thrusts = nominal
    monitor = ActuatorMonitor(lirmm)
    modes = np.zeros(lirmm.m)
    steady = thrusts.copy()
    for t in np.arange(0.0, 1.0, DT):
        monitor.command(float(t) - DT, tensions, steady, modes)
        monitor.esc(float(t), steady)
        monitor.cells(float(t), tensions)
        assert monitor.update(float(t)) == []
    # The command steps to -20 N at 1.0 s, and the hardware's samples arrive 0.25 s late (a
    # stalled driver). Each still describes the old command at its stamp.
    stepped = np.full(lirmm.p, -20.0)
    found = []
    for t in np.arange(1.0, 2.0, DT):
        monitor.command(float(t) - DT, tensions, stepped, modes)
        stamp = float(t) - 0.25
        reported = steady if stamp < 1.0 else stepped
        monitor.esc(stamp, reported)
        monitor.cells(stamp, tensions)
        found += monitor.update(float(t))
    assert found == []


def test_stale_samples_and_gaps_are_not_evidence(lirmm, nominal):
    """A driver killed mid-move: its last samples are not judged against later commands; nor is
    the first evidence after a gap, when the hardware may still be executing late commands."""
    tensions, thrusts = nominal
    bench = Bench(lirmm).run(0.0, 1.0, tensions, tensions, thrusts, thrusts)
    m = bench.monitor
    # Samples stop at 1.0; the commands go on; the last sample comes in 0.4 s late.
    for t in np.arange(1.01, 1.4, DT):
        m.command(float(t) - DT, tensions * 3, thrusts * 3, bench.modes)
        assert m.update(float(t)) == []
    m.cells(1.0, tensions)
    m.esc(1.0, thrusts)
    assert m.update(1.4) == []  # 0.4 s old, over sample_timeout (0.3 s)
    # The samples resume after the 0.4 s gap answering the old commands: a restarted driver
    # is not judged for arming_time.
    low = tensions * 3
    low[:2] = tensions[:2] * 0.1  # two cables low (all at once would be a load lost)
    bench.run(1.41, 2.3, tensions * 3, low, thrusts * 3, thrusts * 0)
    assert bench.found == []
    # Past it, the same disagreement is a failure.
    bench.run(2.31, 2.8, tensions * 3, low, thrusts * 3, thrusts * 0)
    assert sorted(bench.names()) == sorted(lirmm.cables.names[:2] + lirmm.thrusters.names)
    assert min(e.t for e in bench.found) >= 1.41 + 1.0 + 0.1 - 1e-9


def test_a_short_gap_restarts_the_count(lirmm, nominal):
    """A disagreement counts only over continuous evidence: every 0.08 s a 0.06 s gap (over
    max_gap 0.05 s) restarts it, and evidence within telemetry_latency of a gap is skipped."""
    tensions, thrusts = nominal
    dead = thrusts.copy()
    dead[0] = 0.0
    bench = Bench(lirmm).run(0.0, 1.0, tensions, tensions, thrusts, thrusts)
    bench.run(1.0, 3.0, tensions, tensions, thrusts, dead, sample_every=0.06)
    assert bench.found == []
    bench.run(3.01, 3.5, tensions, tensions, thrusts, dead)
    assert bench.names() == ['t1']


def test_a_cable_out_of_slack_is_judged_once_taut(lirmm, nominal):
    """rov -> hct at run time: the winches take up the slack; reading 0 N meanwhile is no
    failure. Once taut, a cable that goes slack again is; a cable never taut is judged after
    take_up_time."""
    tensions, thrusts = nominal
    settings = HealthSettings(take_up_time=2.0)
    bench = Bench(lirmm, settings)
    zero = np.zeros(lirmm.m)
    bench.run(0.0, 1.0, zero, zero, thrusts, thrusts, modes=np.full(lirmm.m, SLACK))
    # Taken up at 1.0: cables 1-3 become taut at 1.5 s, cable 4 never.
    bench.run(1.0, 1.5, tensions, zero, thrusts, thrusts)
    taut = tensions.copy()
    taut[3] = 0.0
    bench.run(1.51, 2.9, tensions, taut, thrusts, thrusts)
    assert bench.found == []
    bench.run(2.91, 3.2, tensions, taut, thrusts, thrusts)
    assert bench.names() == ['cable4']
    assert bench.found[0].t == pytest.approx(1.0 - DT + 2.0 + 0.1, abs=0.021)
    slack_again = taut.copy()
    slack_again[0] = 0.0
    bench.run(3.21, 3.4, tensions, slack_again, thrusts, thrusts)
    assert bench.names() == ['cable4', 'cable1']


@pytest.mark.parametrize('pattern', ['slack', 'bouncing', 'taut'])
@pytest.mark.parametrize('cable', [0, 3])
def test_after_a_load_is_let_go_no_cable_is_judged_for_the_take_up_time(lirmm, nominal,
                                                                       pattern, cable):
    """A release springs the vehicle toward the anchors, and it bounces on its cables: for
    take_up_time no cable is judged (nor is every cable slack a load lost), whatever they
    read; after it, a cable slack alone is a break again, found in the detection time."""
    tensions, thrusts = nominal
    bench = Bench(lirmm, HealthSettings(take_up_time=2.0)).run(0.0, 1.0, tensions, tensions,
                                                                thrusts, thrusts)
    assert not bench.monitor.in_take_up(1.0)
    bench.monitor.load_released(1.0)
    # (The disturbance observer learns nothing while the cables are taken up.)
    assert bench.monitor.in_take_up(1.0) and bench.monitor.in_take_up(2.99)
    assert not bench.monitor.in_take_up(3.0)
    one = tensions.copy()
    one[cable] = 0.0
    readings = {'slack': lambda k: np.zeros(lirmm.m), 'taut': lambda k: tensions,
                'bouncing': lambda k: one if k % 20 < 15 else tensions}[pattern]
    for k, t in enumerate(np.arange(1.01, 2.99, DT)):
        bench.run(float(t), float(t), tensions, readings(k), thrusts, thrusts)
    assert bench.found == []
    bench.run(3.0, 3.5, tensions, one, thrusts, thrusts)
    assert bench.names() == [lirmm.cables.names[cable]]
    assert bench.found[0].t == pytest.approx(3.0 + 0.1, abs=0.011)


@pytest.mark.parametrize('springing_until', [2.5, 5.0, 20.0])
def test_a_take_up_goes_on_while_the_vehicle_springs_and_for_at_most_four_of_them(
        lirmm, nominal, springing_until):
    """While the caller says the vehicle still springs on its cables, no cable is judged
    from then for take_up_time more; at most 4 take-up times after the release, when a slack
    cable is a break again however fast the vehicle moves."""
    tensions, thrusts = nominal
    bench = Bench(lirmm, HealthSettings(take_up_time=2.0)).run(0.0, 1.0, tensions, tensions,
                                                                thrusts, thrusts)
    bench.monitor.load_released(1.0)
    one = tensions.copy()
    one[2] = 0.0
    last = None
    for t in np.arange(1.01, 12.0, DT):
        t = float(t)
        if t < springing_until and bench.monitor.prolong_take_up(t):
            last = t
        bench.run(t, t, tensions, one, thrusts, thrusts)
        if bench.found:
            break
    ends = 3.0 if last is None else last + 2.0
    assert last is None or last <= 1.0 + 8.0
    assert bench.names() == [lirmm.cables.names[2]]
    assert bench.found[0].t == pytest.approx(ends + 0.1, abs=0.021)
    assert not bench.monitor.prolong_take_up(bench.found[0].t)


def test_a_failed_actuator_is_probed_again_and_taken_back_when_consistent(lirmm, nominal):
    """A false alarm (here: a thruster that stalled for a moment) comes back: retest_time
    after the failure it is put on trial near its probe force, and consistent evidence for
    recovery_time takes it back. A truly dead one fails its trial, and the next trial waits
    twice as long."""
    tensions, thrusts = nominal
    bench = Bench(lirmm)
    stalled = thrusts.copy()
    stalled[2] = 0.0
    bench.run(0.0, 0.5, tensions, tensions, thrusts, thrusts)
    bench.run(0.51, 1.0, tensions, tensions, thrusts, stalled)
    assert bench.names() == ['t3']
    failed_at = bench.found[0].t
    m = bench.monitor
    assert m.out_of_service == ['t3'] and m.probe_limits() == {}
    # Out of service the allocation commands it 0 N.
    off = thrusts.copy()
    off[2] = 0.0
    bench.run(1.01, failed_at + 5.0 - 0.02, tensions, tensions, off, off)
    assert bench.names('probe') == []
    bench.run(failed_at + 5.0 - 0.01, failed_at + 5.01, tensions, tensions, off, off)
    assert bench.names('probe') == ['t3']
    assert m.out_of_service == [] and m.probe_limits() == {'t3': (3.6, 4.4)}
    probed = thrusts.copy()
    probed[2] = 4.0
    bench.run(failed_at + 5.02, failed_at + 6.5, tensions, tensions, probed, probed)
    assert bench.names('recovered') == ['t3'] and m.failed == []
    # A dead thruster fails its trial; the next one is 10 s later.
    bench.run(failed_at + 6.51, failed_at + 7.0, tensions, tensions, thrusts, stalled)
    assert bench.names() == ['t3', 't3']
    second = bench.found[-1].t
    bench.run(second + 0.01, second + 5.02, tensions, tensions, off, off)
    assert bench.names('probe') == ['t3']  # not yet
    bench.run(second + 5.03, second + 10.01, tensions, tensions, off, off)
    assert bench.names('probe') == ['t3', 't3']
    bench.run(second + 10.02, second + 10.5, tensions, tensions, probed, off)
    assert bench.names() == ['t3', 't3', 't3']


def test_a_failed_cable_stays_out_until_the_operator_clears_it(lirmm, nominal):
    """No automatic trial for a cable: it would put an unvouched length into the estimate."""
    tensions, thrusts = nominal
    broken = tensions.copy()
    broken[0] = 0.0
    bench = Bench(lirmm).run(0.0, 0.5, tensions, broken, thrusts, thrusts)
    assert bench.monitor.failed == ['cable1']
    out = tensions.copy()
    out[0] = 0.0
    bench.run(0.51, 30.0, out, broken, thrusts, thrusts)
    assert bench.names('probe') == [] and bench.monitor.out_of_service == ['cable1']
    assert bench.monitor.clear() == ['cable1']
    assert bench.monitor.failed == [] and bench.monitor.out_of_service == []


def test_settings_are_validated(lirmm):
    with pytest.raises(ModelError, match='health.arming_time'):
        HealthSettings.from_parameters({'health.arming_time': -1.0})
    with pytest.raises(ModelError, match='health.cable_loss_fraction'):
        HealthSettings.from_parameters({'health.cable_loss_fraction': 1.5})
    with pytest.raises(ModelError, match=r'health.telemetry_latency.*<= 2'):
        HealthSettings.from_parameters({'health.telemetry_latency': 1e308})


def test_the_diagnostics_wording_gives_the_event_back():
    """allocator_node writes these; a bag reader takes the event back out of them."""
    from hct_rov_control.health import (MonitorEvent, abandon_message, event_in_message,
                                        monitor_message)

    for kind in ('failure', 'probe', 'recovered'):
        event = MonitorEvent(kind, 'cable2', 4.6, 'load cell reads 0.3 N under a commanded 62.1 N')
        assert event_in_message(monitor_message(event)) == (kind, 'cable2', event.reason)
    assert event_in_message(abandon_message('with cable2 out ...')) == \
        ('abandon', '', 'with cable2 out ...')
    assert event_in_message('allocation failed: singular') is None
    assert event_in_message('ok (hct)') is None


def test_the_shipped_configuration_states_every_setting_at_its_default():
    """The params file an operator edits lists every health.* setting (none hidden), with the
    values the code defaults to."""
    from hct_rov_control.model import default_config_path, read_parameters_file

    params = read_parameters_file(default_config_path())
    shipped = {k[len('health.'):]: v for k, v in params.items() if k.startswith('health.')}
    assert shipped == vars(HealthSettings())

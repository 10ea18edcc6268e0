"""The pipeline's core objects, without ROS: the controller (staleness, monitor, law, QP,
abandon/hold, commands) and the state estimator (what an estimate uses, leaves out, refuses)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.controller import Commands, Controller, ControllerSettings, Reference, WinchMode
from hct_rov_control.estimation import Estimator
from hct_rov_control.exceptions import ModelError
from hct_rov_control.kinematics import cable_geometry, pose_to_se3, rotation_from_quaternion
from hct_rov_control.estimation import EstimatorSettings
from hct_rov_control.state import StateEstimator, StateSettings

from test_estimation import consistent

DT = 0.01


def at_home(lirmm, kg: float | None = 0.0) -> Reference:
    return Reference(pose_to_se3(lirmm.home), np.zeros(6), np.zeros(6), kg)


_LAST: dict[int, Commands] = {}  # per controller: what it commanded last


def fly(controller, lirmm, t0, t1, tensions=None, thrusts=None, oMb=None, kg=0.0):
    """Steps every DT from t0 to t1 [s] with fresh inputs at home; the load cells and ESCs
    report what the last command asked (healthy actuators) unless told otherwise."""
    outs = []
    for k in range(int(round((t1 - t0) / DT)) + 1):
        t = round(t0 + k * DT, 9)
        last = _LAST.get(id(controller))
        controller.receive_state(oMb or pose_to_se3(lirmm.home), np.zeros(6), t)
        controller.receive_reference(at_home(lirmm, kg), t)
        controller.receive_load_cells(tensions if tensions is not None else
                                      (last.tensions if last else np.zeros(lirmm.m)), t)
        controller.receive_esc(thrusts if thrusts is not None else
                               (last.thrusts if last else np.zeros(lirmm.p)), t)
        outs.append(controller.step(t))
        _LAST[id(controller)] = outs[-1].commands
    return outs


def test_without_fresh_inputs_the_controller_holds_safely_and_says_why(lirmm):
    c = Controller(lirmm)
    out = c.step(0.0)
    assert out.safe_hold and out.hold_reason == 'no reference received yet'
    np.testing.assert_array_equal(out.commands.thrusts, 0.0)
    assert list(out.commands.modes) == [WinchMode.HOLD] * lirmm.m
    assert [e.kind for e in out.events] == ['safe_hold'] and out.events[0].level == 'warn'
    fly(c, lirmm, 0.0, 0.2)
    out = c.step(0.2 + c.input_timeout + 0.05)  # nothing new since 0.2 s
    assert out.safe_hold and out.hold_reason.startswith('reference is stale (0.55 s old')
    # The hold keeps the lengths of the last allocation, not zeros.
    np.testing.assert_allclose(out.commands.lengths, cable_geometry(lirmm, lirmm.home).lengths,
                               atol=1e-9)


@pytest.mark.parametrize('max_age', [0.05, 0.1, 0.2])
@pytest.mark.parametrize('age', [0.0, 0.04, 0.09, 0.11, 0.19, 0.3, 0.45])
def test_no_command_answers_a_sample_older_than_command_max_age(lirmm, max_age, age):
    """An estimate that arrives on time but answers an old sample (a starved estimator
    catching up), or an estimate the step keeps using while none comes: once its sample is
    older than command_max_age, whatever input_timeout (0.5 s) allows, the step sends no
    command and says how old; the hardware keeps the last ones, which stay the monitor's
    commands in force. The next fresh estimate flies again."""
    c = Controller(lirmm, ControllerSettings.from_parameters(lirmm, {'command_max_age': max_age}))
    before = fly(c, lirmm, 0.0, 1.5)[-1].commands
    t = 1.6
    c.receive_state(pose_to_se3(lirmm.home), np.zeros(6), t, t - age)  # arrived now, sample older
    c.receive_reference(at_home(lirmm), t)
    out = c.step(t)
    assert bool(out.withheld) is (age > max_age), out.withheld
    assert not out.safe_hold
    if out.withheld:
        assert out.withheld == (f'estimate answers a sample {1e3 * age:.0f} ms old '
                                f'(command_max_age {1e3 * max_age:.0f} ms)')
        assert out.commands is before and out.events == ()
    after = fly(c, lirmm, t + 0.01, t + 0.02)[-1]
    assert not after.safe_hold and not after.withheld


def test_command_max_age_is_bounded_by_name(lirmm):
    for value in (0.0, -0.1, 1e308, 'soon'):
        with pytest.raises(ModelError, match='command_max_age'):
            ControllerSettings.from_parameters(lirmm, {'command_max_age': value})


@pytest.mark.parametrize('kg', [0.0, 150.0, 250.0, 320.0, 400.0, 460.0])
def test_clear_failures_resumes_only_into_what_the_capacity_model_can_fly(lirmm, kg):
    """The operator's reset takes failed actuators back and resumes an abandoned mission,
    unless even with every actuator the payload flown on is beyond the capacity at the
    estimated pose: then it is refused, says why, and changes nothing. The expected verdict
    is the capacity model's, not picked by hand."""
    from hct_rov_control.capacity import LiveCapacity

    c = Controller(lirmm)
    fly(c, lirmm, 0.0, 0.3, kg=kg)
    flyable = LiveCapacity(lirmm).at(lirmm.home, [], kg).holds(kg)
    ok, said = c.clear_failures()
    assert ok is flyable, said
    if flyable:
        assert said == 'no actuator was failed'
    else:
        assert said.startswith(f'refused: {kg:.0f} kg in water is beyond the capacity at the '
                               'estimated pose with every failed actuator back (at most '), said
        assert said.endswith('; nothing changed')


def test_clear_failures_takes_a_failed_cable_back(lirmm):
    c = Controller(lirmm)
    fly(c, lirmm, 0.0, 1.5, kg=15.0)
    broken = np.array([0.0, 1.0, 1.0, 1.0])  # cable1's load cell reads nothing
    for k in range(60):
        t = 1.51 + 0.01 * k
        out = fly(c, lirmm, t, t, kg=15.0,
                  tensions=_LAST[id(c)].tensions * broken)[-1]
    assert 'cable1' in c.monitor.failed, out.allocation.disabled
    ok, said = c.clear_failures()
    assert ok and said == 'cleared: cable1' and c.monitor.failed == []


def test_commands_carry_the_allocation_and_the_reference_lengths(lirmm):
    c = Controller(lirmm)
    out = fly(c, lirmm, 0.0, 0.1, kg=15.0)[-1]
    assert not out.safe_hold and out.allocation.status.value == 'ok'
    assert list(out.commands.modes) == [WinchMode.TENSION] * lirmm.m
    np.testing.assert_allclose(out.commands.tensions, out.allocation.tensions)
    np.testing.assert_allclose(out.commands.lengths, cable_geometry(lirmm, lirmm.home).lengths)
    # The plan's payload (15 kg) is carried: 147 N more up than with none, mostly by cables.
    none = fly(Controller(lirmm), lirmm, 0.0, 0.1, kg=0.0)[-1]
    lift = out.allocation.wrench_wanted[2] - none.allocation.wrench_wanted[2]
    assert lift == pytest.approx(15.0 * lirmm.gravity, rel=1e-6)
    assert np.max(np.abs(out.commands.thrusts)) < 1.0


def test_the_payload_input_holds_only_while_the_reference_carries_none(lirmm):
    c = Controller(lirmm)
    c.receive_payload(20.0)
    planned = fly(c, lirmm, 0.0, 0.05, kg=0.0)[-1]          # the plan says 0 kg: it wins
    declared = fly(c, lirmm, 0.06, 0.1, kg=None)[-1]        # no plan's payload: 20 kg
    assert declared.allocation.wrench_wanted[2] - planned.allocation.wrench_wanted[2] == \
        pytest.approx(20.0 * lirmm.gravity, rel=1e-6)
    with pytest.raises(ModelError, match='payload'):
        c.receive_payload(float('nan'))


def test_rov_mode_slackens_every_cable(lirmm):
    c = Controller(lirmm, ControllerSettings.from_parameters(lirmm, {'mode': 'rov'}))
    out = fly(c, lirmm, 0.0, 0.05)[-1]
    assert list(out.commands.modes) == [WinchMode.SLACK] * lirmm.m
    assert np.all(out.commands.released)
    np.testing.assert_array_equal(out.commands.tensions, 0.0)


def test_a_bad_parameter_is_refused_by_name_and_nothing_changes(lirmm):
    c = Controller(lirmm)
    for values, name in (({'mode': 'submarine'}, 'mode'),
                         ({'disabled_actuators': ['t9']}, 'disabled_actuators'),
                         ({'input_timeout': -1.0}, 'input_timeout'),
                         ({'control.kp': 'fast'}, 'control.kp'),
                         # Every run-time parameter has a physical range: 1e308 is no value.
                         ({'input_timeout': 1e308}, r'input_timeout.*<= 10'),
                         ({'control.kp': 1e308}, r'control.kp.*\[0, 2500\]'),
                         ({'control.kd': 1e308}, 'control.kd'),
                         ({'control.max_approach_speed': 1e308}, 'control.max_approach_speed'),
                         ({'allocation.slack_weight': 1e308}, r'allocation.slack_weight.*1e\+12'),
                         ({'allocation.thruster_weight': 1e308}, 'allocation.thruster_weight'),
                         ({'control.disturbance_bandwidth': 1e308},
                          'control.disturbance_bandwidth')):
        with pytest.raises(ModelError, match=name):
            c.configure(ControllerSettings.from_parameters(lirmm, values))
    assert c.allocator.mode.value == 'hct' and c.input_timeout == Controller.INPUT_TIMEOUT
    with pytest.raises(ModelError, match=r'payload: mass in water must be in \[0, 10000\]'):
        c.receive_payload(1e9)
    # Beyond what every actuator could lift straight up (465 kg here): no object it holds.
    with pytest.raises(ModelError, match=r'payload: beyond the 465 kg every actuator could '
                                         r'lift pulling straight up: .*got 5000'):
        c.receive_payload(5000.0)
    c.receive_payload(460.0)  # beyond capacity at most poses: the supervisor's to judge


def test_a_goal_quaternion_whose_norm_overflows_is_refused():
    from hct_rov_control.exceptions import GoalRejected
    from hct_rov_control.trajectory import goal_from_quaternion_pose

    with pytest.raises(GoalRejected, match='quaternion norm must be finite and > 0'):
        goal_from_quaternion_pose([1.0, 2.0, 0.5], [1e200, 1e200, 0.0, 1e200])


def test_a_lost_cable_is_left_out_and_commanded_slack(lirmm):
    c = Controller(lirmm)
    fly(c, lirmm, 0.0, 1.5, kg=50.0)  # armed, cables above the 20 N the monitor judges
    cells = fly(c, lirmm, 1.5, 1.5, kg=50.0)[-1].commands.tensions.copy()
    cells[1] = 0.0
    outs = fly(c, lirmm, 1.51, 1.8, tensions=cells, kg=50.0)
    failures = [e for o in outs for e in o.events if e.kind == 'failure']
    assert [e.name for e in failures] == ['cable2']
    assert failures[0].t == pytest.approx(1.51 + 0.1)
    assert failures[0].message.startswith('cable2 failed: load cell reads 0.0 N')
    last = outs[-1].commands
    assert last.modes[1] == WinchMode.SLACK and last.tensions[1] == 0.0
    assert list(np.delete(last.modes, 1)) == [WinchMode.TENSION] * 3


def test_degraded_and_short_of_the_wrench_the_mission_is_abandoned_in_place(lirmm):
    c = Controller(lirmm)
    fly(c, lirmm, 0.0, 1.5, kg=250.0)
    cells = fly(c, lirmm, 1.5, 1.5, kg=250.0)[-1].commands.tensions.copy()
    cells[0] = 0.0
    outs = fly(c, lirmm, 1.51, 2.5, tensions=cells, kg=250.0)
    abandon = [e for o in outs for e in o.events if e.kind == 'abandon']
    assert len(abandon) == 1 and 'miss up to' in abandon[0].reason
    assert abandon[0].t == pytest.approx(1.61 + 0.5, abs=1e-6)  # detection, then abort_time
    assert outs[-1].abandoned and c.stop_pose is not None


def test_the_monitor_judges_what_the_hardware_executes(lirmm):
    """A replay with other gains passes the recorded commands, which the recorded load cells
    answer: compared with them a healthy cable is healthy, whatever this controller says."""
    c = Controller(lirmm)
    fly(c, lirmm, 0.0, 1.5, kg=50.0)
    applied = Commands(np.zeros(lirmm.p), np.full(lirmm.m, WinchMode.TENSION, dtype=int),
                       np.full(lirmm.m, 3.0), np.full(lirmm.m, 5.0))
    for t in np.round(np.arange(1.51, 2.0, DT), 9):
        c.receive_state(pose_to_se3(lirmm.home), np.zeros(6), t)
        c.receive_reference(at_home(lirmm, 50.0), t)
        c.receive_load_cells(np.full(lirmm.m, 5.0), t)  # far under what c would command
        c.receive_esc(np.zeros(lirmm.p), t)
        assert not c.step(float(t), applied).events
    assert c.monitor.failed == []


def test_a_non_finite_state_holds_safely_as_an_error(lirmm):
    c = Controller(lirmm)
    bad = pose_to_se3(lirmm.home)
    bad.translation = np.array([np.nan, 0.0, 0.0])
    out = fly(c, lirmm, 0.0, 0.0, oMb=bad)[-1]
    assert out.safe_hold and out.hold_reason.startswith('allocation failed: estimate is not '
                                                        'finite')
    assert out.events[0].level == 'error'


# -- the state estimator ----------------------------------------------------------------------


def feed_sample(state, z, t, imu=True, depth=True):
    state.receive('encoders', np.asarray(z.lengths), t)
    state.receive('load_cells', np.asarray(z.tensions), t)
    if imu:
        state.receive('imu', pin.rpy.rpyToMatrix(np.asarray(z.imu_rpy)), t)
    if depth:
        state.receive('depth', z.depth, t)


def test_no_estimate_without_encoders_or_load_cells(lirmm):
    """Never heard (a driver not started yet, or not running): a warning that the estimate
    waits for them, no sensor said to be out. Heard, then stopped: an error, each said out."""
    state = StateEstimator(lirmm)
    update = state.step(1.0)
    assert not update.usable and update.estimate is None and update.events == ()
    assert update.level == 'warn' and update.message == (
        'starting: waiting for the first winches/encoders and winches/load_cells samples')
    z = consistent(lirmm, lirmm.home.copy(), kg=0.0)
    feed_sample(state, z, 1.01)
    assert state.step(1.01).usable
    update = state.step(1.5)
    assert not update.usable and update.estimate is None and update.level == 'error'
    assert update.message == ('no estimate: winches/encoders and winches/load_cells missing or '
                              'older than 0.3 s')
    assert sorted((e.kind, e.channel) for e in update.events) == [
        ('excluded', 'winches/encoders'), ('excluded', 'winches/load_cells')]


def test_an_estimate_uses_the_commands_and_payload_stamped_before_its_instant(lirmm):
    pose = lirmm.home.copy()
    z = consistent(lirmm, pose, kg=15.0)
    state = StateEstimator(lirmm)
    state.receive('thrusts', np.asarray(z.thrusts), 0.99)
    state.receive('payload', 15.0, 0.99)
    # What the next step's command says has not acted on the vehicle yet: not used.
    state.receive('thrusts', np.full(lirmm.p, 40.0), 1.0)
    state.receive('payload', 250.0, 1.0)
    feed_sample(state, z, 1.0)
    update = state.step(1.0)
    direct = Estimator(lirmm).estimate(z)
    assert update.usable and update.level == 'ok', update.message
    np.testing.assert_allclose(update.estimate.pose, direct.pose, atol=1e-12)
    assert np.linalg.norm(update.oMb.translation - pose[:3]) < 1e-6


def test_stale_optional_inputs_are_left_out_and_said(lirmm):
    z = consistent(lirmm, lirmm.home.copy(), kg=0.0)
    state = StateEstimator(lirmm)
    state.receive('imu', pin.rpy.rpyToMatrix(np.asarray(z.imu_rpy)), 0.0)  # 1 s old at 1 s
    state.receive('depth', z.depth, 0.0)
    state.receive('encoders', np.asarray(z.lengths), 1.0)
    state.receive('load_cells', np.asarray(z.tensions), 1.0)
    update = state.step(1.0)
    assert update.level != 'ok'
    assert update.degraded == ('no thruster command (assumed 0 N)', 'no IMU', 'no depth')
    state.receive('imu', None, 1.01)  # an orientation that is no rotation
    update = state.step(1.01)
    assert 'IMU orientation invalid' in update.degraded


def test_at_start_the_first_imu_and_pressure_samples_are_waited_for_not_left_out(lirmm):
    """The winches' first sample before the IMU's and the pressure's (other topics, in no
    order): no estimate yet, said at level ok, and no channel said to be left out. Before,
    that first estimate said both were left out ("no valid sample within 0.3 s", at t = 0),
    then back, and on the mock's just-taut cables logged an ill-conditioned ERROR at every
    start. One sample only: from the second on, a sensor still unheard is left out ("no
    sample yet"), so that a topic whose first samples discovery lost holds nothing back."""
    z = consistent(lirmm, lirmm.home.copy(), kg=0.0)
    state = StateEstimator(lirmm)
    state.receive('thrusts', np.asarray(z.thrusts), -0.01)
    feed_sample(state, z, 0.0, imu=False, depth=False)
    first = state.step(0.0)
    assert not first.usable and first.estimate is None and first.events == ()
    assert first.level == 'ok' and first.message == (
        'starting: waiting for the first imu and pressure sample')
    feed_sample(state, z, 0.01)
    second = state.step(0.01)
    assert second.usable and second.level == 'ok' and second.events == (), second.message

    no_imu = StateEstimator(lirmm)
    no_imu.receive('thrusts', np.asarray(z.thrusts), -0.01)
    feed_sample(no_imu, z, 0.0, imu=False)
    assert no_imu.step(0.0).estimate is None
    feed_sample(no_imu, z, 0.01, imu=False)  # an IMU unheard (lost, or none fitted)
    update = no_imu.step(0.01)
    assert update.estimate is not None and update.degraded == ('no IMU',)
    assert [(e.kind, e.channel, e.reason) for e in update.events] == [
        ('excluded', 'imu', 'no sample yet')]


def test_a_cable_commanded_slack_is_left_out(lirmm):
    z = consistent(lirmm, lirmm.home.copy(), kg=15.0)
    state = StateEstimator(lirmm)
    state.receive('released', np.array([False, True, False, False]), 0.99)
    feed_sample(state, z, 1.0)
    assert state.step(1.0).estimate.excluded_cables == ('cable2',)


def test_an_unusable_estimate_leaves_the_state_as_it_was(lirmm):
    z = consistent(lirmm, lirmm.home.copy(), kg=15.0)
    state = StateEstimator(lirmm)
    feed_sample(state, z, 1.0)
    good = state.step(1.0)
    assert good.usable
    state.receive('released', np.ones(lirmm.m, dtype=bool), 1.0)  # every cable released
    feed_sample(state, z, 1.01, imu=False, depth=False)
    bad = state.step(1.01)
    assert not bad.usable and bad.level == 'error' and 'not published' in bad.message
    assert bad.oMb is good.oMb and np.array_equal(state.twist, good.twist)


def test_the_twist_is_the_low_passed_difference_of_published_poses(lirmm):
    state = StateEstimator(lirmm, StateSettings(EstimatorSettings(), use_filter=False))
    a = lirmm.home.copy()
    b = a.copy()
    b[2] -= 0.001  # 1 mm down in 10 ms: 0.1 m/s
    for t, pose in ((1.0, a), (1.01, b)):
        feed_sample(state, consistent(lirmm, pose.copy(), kg=0.0), t)
        update = state.step(t)
    alpha = 1.0 - np.exp(-2 * np.pi * state.settings.twist_cutoff * 0.01)
    assert update.twist[2] == pytest.approx(-0.1 * alpha, rel=1e-3)
    # The state is the pose as a subscriber reads it back from the published quaternion: a
    # replay seeded from the message continues from the same bits.
    assert np.array_equal(rotation_from_quaternion(*update.quaternion), update.oMb.rotation)
    seeded = StateEstimator(lirmm, state.settings)
    seeded.seed(update.oMb.translation, update.quaternion, update.twist, update.t)
    assert seeded.checkpoint() is None  # without the filter the pose and twist are the state
    z = consistent(lirmm, b.copy(), kg=0.0)
    for s in (state, seeded):
        feed_sample(s, z, 1.02)
    assert np.array_equal(state.step(1.02).oMb.homogeneous, seeded.step(1.02).oMb.homogeneous)


def test_seeded_from_a_published_estimate_and_its_checkpoint_the_filter_goes_on_exactly(lirmm):
    """What `hct-rov replay` relies on: an estimator started from a published pose, twist and
    filter_state continues bit for bit; without the checkpoint it does not."""
    from hct_rov_control.messages import fill_filter_state, filter_checkpoint
    from hct_rov_msgs.msg import FilterState

    rng = np.random.default_rng(3)
    poses = [lirmm.home.copy() for _ in range(40)]
    for k, pose in enumerate(poses):
        pose[2] -= 0.002 * k  # sinking at 0.2 m/s
    samples = []
    for pose in poses:
        z = consistent(lirmm, pose.copy(), kg=0.0)
        samples.append(replace(z, lengths=np.asarray(z.lengths) + rng.normal(0.0, 1e-4,
                                                                                 lirmm.m)))
    live = StateEstimator(lirmm)
    assert live.filter is not None  # the shipped default
    for k, z in enumerate(samples[:30]):
        feed_sample(live, z, 1.0 + 0.01 * k)
        update = live.step(1.0 + 0.01 * k)
    msg = FilterState()
    fill_filter_state(msg, live.checkpoint())
    resumed, fresh = StateEstimator(lirmm), StateEstimator(lirmm)
    for s, checkpoint in ((resumed, filter_checkpoint(msg)), (fresh, None)):
        s.seed(update.oMb.translation, update.quaternion, update.twist, update.t, checkpoint)
    for k, z in enumerate(samples[30:], start=30):
        t = 1.0 + 0.01 * k
        for s in (live, resumed, fresh):
            feed_sample(s, z, t)
        a, b, c = live.step(t), resumed.step(t), fresh.step(t)
        assert np.array_equal(a.oMb.homogeneous, b.oMb.homogeneous) and \
            np.array_equal(a.twist, b.twist)
    assert not np.array_equal(a.twist, c.twist)
    msg.covariance = msg.covariance[:53]
    with pytest.raises(ModelError, match='filter_state.covariance'):
        filter_checkpoint(msg)


def test_receive_refuses_an_unknown_channel(lirmm):
    with pytest.raises(ModelError, match='channel'):
        StateEstimator(lirmm).receive('sonar', 1.0, 0.0)


def test_a_reference_older_than_the_estimate_is_advanced_to_its_instant(lirmm):
    """On the wall clock the latest reference is up to a period older than the estimate: the
    step controls toward the plan of the estimate's instant (second order: within 0.1 mm and
    1e-4 rad of the plan's own sample 10 ms later, mid-move with a yaw turn)."""
    from hct_rov_control.trajectory import Limits, load_mission
    from hct_rov_control.model import default_config_path, read_parameters_file

    params = read_parameters_file(default_config_path())
    plan = load_mission(default_config_path().parent / 'missions' / 'paper.yaml', lirmm,
                        Limits.from_parameters(params), 250.0)
    for t in (3.0, 6.5, 12.0):
        a, b = plan.sample(t), plan.sample(t + 0.01)
        ahead = Reference(a.oMb, a.twist, a.accel).advanced(0.01)
        assert np.linalg.norm(ahead.oMref.translation - b.oMb.translation) < 1e-4
        assert np.linalg.norm(pin.log3(ahead.oMref.rotation.T @ b.oMb.rotation)) < 1e-4
        np.testing.assert_allclose(ahead.twist, b.twist, atol=2e-3)
    # In the controller, at the mission's top speed (0.047 m/s): the same inputs with the
    # reference 10 ms older than the estimate command what the reference of the estimate's
    # instant commands (taken as of that instant, the old one is 0.3 N off).
    a, b = plan.sample(20.0), plan.sample(20.01)
    out = []
    for ref, ref_stamp in ((Reference(a.oMb, a.twist, a.accel, 0.0), 20.0),
                           (Reference(b.oMb, b.twist, b.accel, 0.0), 20.01)):
        c = Controller(lirmm, ControllerSettings.from_parameters(lirmm, {'mode': 'hct'}))
        c.receive_state(b.oMb, b.twist, 20.01, 20.01)
        c.receive_reference(ref, 20.01, ref_stamp)
        out.append(c.step(20.01))
    np.testing.assert_allclose(out[0].wrench, out[1].wrench, atol=0.05)


def test_the_payload_ramp_is_advanced_to_the_instant_the_commands_act(lirmm):
    """The plan's payload ramp rates (the trajectory_node puts them in the reference) carry
    its mass and share forward to `now`, clipped to the object: on the wall clock the
    allocator acts a period and a hop after the reference's stamp (2.5 kN/s at the paper's
    grasp: 10 ms late is 25 N short, 3.6 cm of sag)."""
    from hct_rov_control.model import default_config_path, read_parameters_file
    from hct_rov_control.trajectory import Limits, load_mission

    params = read_parameters_file(default_config_path())
    plan = load_mission(default_config_path().parent / 'missions' / 'paper.yaml', lirmm,
                        Limits.from_parameters(params), 250.0)
    grasp = next(e.t for e in plan.events if e.kind == 'attach_payload')
    kg_rate, fraction_rate = plan.payload_rates_at(grasp + 0.3)
    assert kg_rate == pytest.approx(250.0 / plan.payload_ramp, rel=1e-6)
    assert fraction_rate == pytest.approx(1.0 / plan.payload_ramp, rel=1e-6)
    assert plan.payload_rates_at(grasp - 1.0) == (0.0, 0.0)
    assert plan.payload_rates_at(grasp + plan.payload_ramp + 1.0) == (0.0, 0.0)
    ref = Reference(pose_to_se3(lirmm.home), np.zeros(6), np.zeros(6),
                    plan.payload_at(grasp + 0.3), plan.payload_fraction_at(grasp + 0.3),
                    kg_rate, fraction_rate)
    ahead = ref.advanced(0.0, 0.01)
    assert ahead.payload_kg == pytest.approx(plan.payload_at(grasp + 0.31), abs=1e-6)
    assert ahead.payload_fraction == pytest.approx(plan.payload_fraction_at(grasp + 0.31),
                                                   abs=1e-9)
    assert ref.advanced(0.0, 5.0).payload_fraction == 1.0  # never past the whole object
    np.testing.assert_array_equal(ahead.oMref.translation, ref.oMref.translation)


def test_a_non_finite_esc_reading_is_no_force_sample_for_the_payload(lirmm):
    """The weigh's low-passed lift skips a sample with a NaN or infinite ESC (or load-cell)
    reading instead of turning NaN for good: the estimate after it is the one before."""
    from hct_rov_control.payload import PayloadIdentifier
    ident = PayloadIdentifier(lirmm)
    oMb = pose_to_se3(lirmm.home)
    tensions = np.full(lirmm.m, 40.0)
    thrusts = np.zeros(lirmm.p)
    for k in range(20):
        ident.update(k * DT, 0.0, -1.0, oMb, tensions, thrusts, 0.0, False)
    force = ident._force
    bad = thrusts.copy()
    bad[3] = np.nan
    cells = tensions.copy()
    cells[1] = np.inf
    for k, (t, f) in enumerate(((tensions, bad), (cells, thrusts))):
        ident.update((20 + k) * DT, 0.0, -1.0, oMb, t, f, 0.0, False)
        assert ident._force == force
        assert np.isfinite(ident.estimate.mass_in_water)
    ident.update(22 * DT, 0.0, -1.0, oMb, tensions * 1.1, thrusts, 0.0, False)
    assert np.isfinite(ident._force) and ident._force != force


def test_every_cable_slack_before_any_grasp_lets_go_of_nothing(lirmm):
    """Every load cell slack at once before the grasp (the vehicle outrunning its drums on a
    loaded machine) is the monitor's load_lost, and the cables are taken up; but nothing was
    held, so nothing is let go of: the grasp that follows is weighed and carried exactly as by
    a twin controller that never saw the slack cables."""
    slack, twin = Controller(lirmm), Controller(lirmm)
    grasp, ramp, kg = 2.0, 1.0, 250.0
    lost, base = [], None
    #: per cable [N] per kg at the gripper: the object's weight shared alike over the
    #: cables' vertical pulls (the drums locked, the cells read it on top of the hold)
    per_kg = lirmm.gravity / float(np.sum(cable_geometry(lirmm, lirmm.home).units[:, 2]))
    for k in range(int(round(4.0 / DT)) + 1):
        t = round(k * DT, 9)
        fraction = min(max((t - grasp) / ramp, 0.0), 1.0)
        ref = Reference(pose_to_se3(lirmm.home), np.zeros(6), np.zeros(6), kg * fraction,
                        fraction)
        last = _LAST.get(id(twin))
        if fraction == 0.0 or base is None:
            base = last.tensions if last else np.zeros(lirmm.m)
        cells = base + fraction * kg * per_kg
        thrusts = last.thrusts if last else np.zeros(lirmm.p)
        outs = []
        for c in (slack, twin):
            c.receive_state(pose_to_se3(lirmm.home), np.zeros(6), t)
            c.receive_reference(ref, t)
            c.receive_load_cells(np.full(lirmm.m, -2.0) if c is slack and 1.0 <= t < 1.3
                                 else cells, t)
            c.receive_esc(thrusts, t)
            outs.append(c.step(t))
        _LAST[id(twin)] = outs[1].commands
        lost += [e.kind for e in outs[0].events if e.kind == 'load_lost']
    assert lost == ['load_lost']
    assert slack.payload.object_kg == pytest.approx(twin.payload.object_kg, abs=0.5)
    # (The ESCs report the thrust the weigh's feedforward adds: this plant is only nearly one.)
    assert twin.payload.object_kg == pytest.approx(kg, rel=0.1)
    assert outs[0].payload.source == outs[1].payload.source != 'lost'
    np.testing.assert_allclose(outs[0].allocation.wrench_wanted,
                               outs[1].allocation.wrench_wanted, atol=1.0)

"""The supervisor (no rclpy): what a fault means at each phase, from the capacity model."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.capacity import LiveCapacity
from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import model_from_parameters, read_parameters_file
from hct_rov_control.supervisor import Gripper, Supervisor, SupervisorSettings

from conftest import REPO

DEPTH = [1.6, 2.211, 0.0, 0.0, 0.0, -0.322645]


@pytest.fixture(scope='module')
def model():
    return model_from_parameters(read_parameters_file(REPO / 'config' / 'lirmm_pool.yaml'))


def capacity_at(model, lost, margin=(0.0,) * 6) -> float:
    return LiveCapacity(model, margin).at(DEPTH, lost, 0.0).max_payload_kg


@pytest.mark.parametrize('lost', [(), ('cable2',), ('t5',), ('cable1', 'cable3')])
@pytest.mark.parametrize('share', [0.9, 1.1])
def test_the_grasp_is_refused_exactly_beyond_the_capacity_of_what_is_left(model, lost, share):
    """The threshold is the capacity model's, whatever is lost: 10 % under it the object is
    taken, 10 % over it refused at the ramp's first instant."""
    top = capacity_at(model, lost)
    sup = Supervisor(model)
    assert sup.step(0.0, DEPTH, lost, 0.0, share * top) is None
    decision = sup.step(0.01, DEPTH, lost, 0.01, share * top)
    if share < 1.0:
        assert decision is None and sup.gripper is Gripper.HOLDING and sup.carrying
    else:
        assert decision.kind == 'grasp_refused' and sup.gripper is Gripper.REFUSED
        assert f'{share * top:.0f} kg in water' in decision.reason
        assert (f'without {", ".join(lost)}' if lost else 'with every actuator') in \
            decision.reason
        assert not sup.carrying


def test_a_loss_while_carrying_lets_go_only_when_the_rest_cannot_hold_it(model):
    """250 kg on four cables: a thruster lost leaves room (held); a cable lost does not
    (released at once: a changed lost set is checked in the same step)."""
    sup = Supervisor(model)
    for k, fraction in enumerate(np.linspace(0.0, 1.0, 11)):
        assert sup.step(0.1 * k, DEPTH, (), float(fraction), 250.0) is None
    assert sup.step(2.0, DEPTH, ('t5',), 1.0, 250.0) is None
    decision = sup.step(2.01, DEPTH, ('t5', 'cable2'), 1.0, 250.0)
    assert decision.kind == 'release' and sup.gripper is Gripper.RELEASED
    assert sup.step(2.02, DEPTH, ('t5', 'cable2'), 1.0, 250.0) is None  # said once


def test_the_hold_response_never_refuses_nor_lets_go(model):
    sup = Supervisor(model, SupervisorSettings(overload_response='hold'))
    sup.step(0.0, DEPTH, (), 0.0, 1000.0)
    assert sup.step(0.01, DEPTH, ('cable2',), 0.01, 1000.0) is None
    assert sup.step(1.01, DEPTH, ('cable2',), 1.0, 1000.0) is None
    assert sup.gripper is Gripper.HOLDING


def test_a_drop_is_noted_only_while_holding_and_a_detach_empties_the_gripper(model):
    sup = Supervisor(model)
    assert sup.dropped(0.0, 'freed') is None  # nothing held
    sup.step(0.0, DEPTH, (), 0.0, 15.0)
    sup.step(0.5, DEPTH, (), 0.5, 15.0)
    assert sup.dropped(0.6, 'freed').kind == 'dropped' and sup.gripper is Gripper.DROPPED
    sup.step(5.0, DEPTH, (), 0.0, 15.0)  # the plan detaches
    assert sup.gripper is Gripper.EMPTY


def test_the_cable_floor_follows_the_mode_and_the_imu_in_every_phase(model):
    """Empty or holding (a light object leaves the cables near 20 N, where a break is judged
    late): the proof tension in hct mode, the IMU's floor when it is out, none in rov."""
    sup = Supervisor(model)
    s = sup.settings
    for t, fraction in ((0.0, 0.0), (0.1, 0.1), (1.0, 1.0)):
        sup.step(t, DEPTH, (), fraction, 15.0)
        assert sup.cable_floor(hct=True, imu_out=False) == s.proof_tension
        assert sup.cable_floor(hct=False, imu_out=False) == 0.0
        assert sup.cable_floor(hct=True, imu_out=True) == max(s.proof_tension,
                                                               s.imu_out_tension)
        assert sup.cable_floor(hct=False, imu_out=True) == s.imu_out_tension


@pytest.mark.parametrize('expected_kg', [1.0, 15.0, 250.0])
@pytest.mark.parametrize('share', [0.0, 0.2, 0.29, 0.31, 0.8, 1.0])
@pytest.mark.parametrize('fraction', [0.5, 1.0])
def test_a_light_drop_is_found_from_the_weight_alone(model, expected_kg, share, fraction):
    """An estimate under drop_fraction of the expected object, held whole, for drop_time:
    dropped, said once; a heavier estimate, an object under DROP_MIN_KG, or a grasp ramp
    (the weight still coming on) never."""
    from hct_rov_control.supervisor import DROP_MIN_KG
    sup = Supervisor(model)
    s = sup.settings
    sup.step(0.0, DEPTH, (), 0.0, expected_kg)
    sup.step(0.1, DEPTH, (), fraction, expected_kg)
    found = [sup.weighed(0.1 + 0.01 * k, fraction, expected_kg, share * expected_kg)
             for k in range(int(round((s.drop_time + 0.5) / 0.01)))]
    decisions = [(k, d) for k, d in enumerate(found) if d is not None]
    should = fraction >= 1.0 and share < s.drop_fraction and expected_kg >= DROP_MIN_KG
    assert bool(decisions) is should
    if should:
        (k, d), = decisions
        assert d.kind == 'dropped' and sup.gripper is Gripper.DROPPED and not sup.carrying
        assert 0.01 * k == pytest.approx(s.drop_time, abs=0.011)
        assert f'{expected_kg:.1f} kg object' in d.reason


def test_a_weight_back_within_the_fraction_restarts_the_drop_clock(model):
    sup = Supervisor(model)
    sup.step(0.0, DEPTH, (), 0.0, 15.0)
    sup.step(0.1, DEPTH, (), 1.0, 15.0)
    assert sup.weighed(0.2, 1.0, 15.0, 1.0) is None
    assert sup.weighed(0.2 + 0.9 * sup.settings.drop_time, 1.0, 15.0, 14.0) is None
    assert sup.weighed(0.2 + 1.1 * sup.settings.drop_time, 1.0, 15.0, 1.0) is None
    assert sup.gripper is Gripper.HOLDING


@pytest.mark.parametrize('key, value, message', [
    ('safety.overload_response', 'drop_it', 'expected one of release, hold'),
    ('safety.proof_tension', -1.0, 'safety.proof_tension'),
    ('safety.imu_out_tension', 900.0, 'safety.imu_out_tension'),
    ('safety.check_period', 0.0, 'safety.check_period'),
    ('safety.drop_fraction', 1.5, 'safety.drop_fraction'),
    ('safety.drop_time', -1.0, 'safety.drop_time'),
    ('capacity.margin', [1.0, 2.0], 'capacity.margin'),
])
def test_bad_settings_name_the_parameter(key, value, message):
    with pytest.raises(ModelError, match=message) as err:
        SupervisorSettings.from_parameters({key: value})
    assert err.value.parameter == key

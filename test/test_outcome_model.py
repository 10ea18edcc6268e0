"""The capacity model's oracle (hct_rov_sim.outcome_model): what a flight is predicted to end
in, and where the model cannot tell two ends apart (offline, no rclpy)."""

from pathlib import Path

import pytest

from hct_rov_control.model import model_from_parameters, read_parameters_file
from hct_rov_control.preflight import check_plan
from hct_rov_control.trajectory import Limits, load_mission
from hct_rov_sim.closed_loop import node_parameters
from hct_rov_sim.outcome_model import StatePrediction, predict_final_state

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'lirmm_pool.yaml'
PAPER = ROOT / 'config' / 'missions' / 'paper.yaml'


@pytest.fixture(scope='module')
def world():
    """The shipped model as its own world, with the allocator's parameters (the supervisor's
    and the monitor's settings)."""
    return {**read_parameters_file(CONFIG), **node_parameters(CONFIG)['allocator_node']}


@pytest.fixture(scope='module')
def paper(world):
    model = model_from_parameters(world)
    return model, load_mission(PAPER, model, Limits.from_parameters(world))


def test_a_miss_the_abandon_rule_forgives_is_no_shortfall(paper):
    """Half a kilogram beyond the paper path's capacity the actuators miss a few hundredths
    of a newton: a shortfall to the strict check, flown through by the controller (it
    abandons on misses beyond 5 N or 1 N m)."""
    model, plan = paper
    spare = check_plan(model, plan, payload_kg=250.0).min_spare_kg
    assert spare == pytest.approx(46.4, abs=0.5)
    heavy = 250.0 + spare + 0.5
    strict = check_plan(model, plan, payload_kg=heavy)
    assert not strict.feasible and strict.shortfall.within(5.0, 1.0)
    assert not strict.shortfall.within(0.0, 0.0)
    assert check_plan(model, plan, payload_kg=heavy, tolerance=(5.0, 1.0)).feasible
    assert not check_plan(model, plan, payload_kg=heavy + 20.0, tolerance=(5.0, 1.0)).feasible


@pytest.mark.parametrize('weighed, also', [(251.0, ()), (400.0, ('released',))])
def test_a_weigh_far_off_makes_the_world_marginal(world, weighed, also):
    """The supervisor decides on the mass it weighed: where that one is beyond the capacity
    and the object's own is not, either end is the model's answer."""
    p = predict_final_state(world, PAPER, 'hct', 250.0, weighed_kg=weighed)
    assert (p.final_state, p.also) == ('nominal', also)
    assert p.admits('nominal') and p.admits('released') == bool(also)
    assert not p.admits('abandoned')


@pytest.mark.parametrize('efficiency', [0.7, 0.8])
def test_a_world_weaker_than_the_model_flies_at_its_limit(world, efficiency):
    """Thrusters weaker than the model's fall short (by a miss the abandon rule forgives)
    before the supervisor would let go of a 295 kg object: the vehicle flies at its limit
    there, and letting go, abandoning or flying on are all the model's answer. With the
    model's own thrusters the margin makes the supervisor decide first: one answer."""
    weak = {**world, 'sim.truth.payload_kg': 295.0, 'sim.truth.thruster_efficiency': efficiency}
    p = predict_final_state(weak, PAPER, 'hct', 250.0)
    assert p.final_state == 'abandoned' and set(p.also) == {'released', 'nominal'}
    own = predict_final_state({**world, 'sim.truth.payload_kg': 295.0}, PAPER, 'hct', 250.0)
    assert (own.final_state, own.also) == ('released', ())
    assert 76.0 < own.t < 77.0


@pytest.mark.parametrize('kg', [270.0, 285.0])
def test_a_world_within_its_capacity_has_one_answer(world, kg):
    for efficiency in (0.7, 1.0):
        p = predict_final_state({**world, 'sim.truth.payload_kg': kg,
                                 'sim.truth.thruster_efficiency': efficiency},
                                PAPER, 'hct', 250.0)
        assert (p.final_state, p.also) == ('nominal', ())


def test_a_degraded_prediction_admits_a_fault_never_noticed():
    p = StatePrediction('degraded', 'within capacity throughout')
    assert p.admits('degraded') and p.admits('nominal') and not p.admits('abandoned')

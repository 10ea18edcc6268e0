"""Loading the shared model from a ROS parameters file, and rejecting bad ones."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
import yaml

from hct_rov_control.exceptions import ConfigFileError, ModelError
from hct_rov_control.model import (MODEL_PARAMETERS, model_from_parameters,
                                   read_parameters_file)

from conftest import REPO

LIRMM = REPO / 'config' / 'lirmm_pool.yaml'


@pytest.fixture
def params() -> dict:
    return read_parameters_file(LIRMM)


def test_lirmm_model_has_the_paper_numbers(lirmm):
    assert (lirmm.m, lirmm.p) == (4, 8)
    assert lirmm.frame_id == 'pool'
    assert lirmm.vehicle.mass == pytest.approx(76.35)
    assert lirmm.vehicle.inertia[0, 0] == pytest.approx(13.14)
    assert lirmm.vehicle.inertia[1, 2] == pytest.approx(-0.08)
    assert lirmm.vehicle.inertia[0, 2] == pytest.approx(-0.001)
    np.testing.assert_allclose(lirmm.thrusters.force_min, -70.0)
    np.testing.assert_allclose(lirmm.thrusters.force_max, 60.0)
    np.testing.assert_allclose(lirmm.cables.tension_max, 1000.0)
    np.testing.assert_allclose(lirmm.home, [1.6, 2.211, 1.0, 0, 0, -0.322645])
    np.testing.assert_allclose(np.linalg.norm(lirmm.thrusters.directions, axis=1), 1.0)
    assert lirmm.vehicle.displaced_mass == lirmm.vehicle.mass  # neutrally buoyant


def test_every_schema_parameter_is_in_the_lirmm_file(params):
    missing = [s.name for s in MODEL_PARAMETERS if s.name not in params]
    assert missing == []


def test_assumed_values_are_marked_in_the_yaml():
    text = LIRMM.read_text()
    for key in ('anchors:', 'attachments:', 'positions:', 'directions:', 'gripper:',
                'tension_min:'):
        block = text[text.index(key) - 400: text.index(key) + 200]
        assert '# assumed' in block, key


def test_m_and_p_come_from_the_file(params):
    params = dict(params)
    params['cables.names'] = ['a', 'b', 'c']
    params['cables.anchors'] = params['cables.anchors'][:9]
    params['cables.attachments'] = params['cables.attachments'][:9]
    params['thrusters.names'] = [f't{k}' for k in range(7)]
    params['thrusters.positions'] = params['thrusters.positions'][:21]
    params['thrusters.directions'] = params['thrusters.directions'][:21]
    model = model_from_parameters(params)
    assert (model.m, model.p) == (3, 7)


def test_per_actuator_limits_are_accepted(params):
    params = dict(params, **{'cables.tension_max': [900.0, 1000.0, 1000.0, 800.0]})
    np.testing.assert_allclose(model_from_parameters(params).cables.tension_max,
                               [900, 1000, 1000, 800])


@pytest.mark.parametrize('name, value, message', [
    ('cables.anchors', [0.0] * 11, 'expected 12 numbers'),
    ('cables.attachments', [0.0] * 13, 'expected 12 numbers'),
    ('thrusters.positions', [0.0] * 23, 'expected 24 numbers'),
    ('cables.anchors', [float('nan')] + [1.0] * 11, 'element 0 is not finite'),
    ('vehicle.mass', float('inf'), 'must be finite'),
    ('vehicle.mass', -1.0, 'must be > 0'),
    ('vehicle.mass', 'heavy', 'expected a number'),
    ('cables.tension_min', 2000.0, 'min 2000.0 > max 1000.0'),
    ('cables.tension_min', -1.0, 'cannot push'),
    ('thrusters.force_min', 100.0, 'min 100.0 > max 60.0'),
    ('vehicle.inertia', [1, 1, 1, 0, 0], 'expected 6 numbers'),
    ('vehicle.inertia', [1, 1, -1, 0, 0, 0], 'not positive definite'),
    ('vehicle.inertia', [1, 1, 5, 0, 0, 0], 'triangle inequality'),
    ('mission.home', [1, 2, 3], 'expected 6 numbers'),
    ('cables.names', ['a', 'a', 'b', 'c'], "duplicate name 'a'"),
    ('frame_id', '', 'non-empty frame name'),
    ('vehicle.damping_linear', [-1, 0, 0, 0, 0, 0], 'damping must be >= 0'),
    ('thrusters.directions', [0.0] * 24, 'zero direction'),
    # Geometries that cannot work:
    ('cables.anchors', [0.0, 0.0, 0.5, 3.2, 0.0, 3.34, 3.2, 4.42, 3.34, 0.0, 4.42, 3.34],
     'the anchor of cable1 is not above its attachment at mission.home'),
    ('cables.anchors', [0.0, 0.0, 3.34, 1.0, 1.0, 3.34, 2.0, 2.0, 3.34, 3.0, 3.0, 3.34],
     'the anchors are collinear'),
    ('thrusters.names', ['t1', 't2', 't3', 'cable1', 't5', 't6', 't7', 't8'],
     'cable1 also names a cable'),
    ('thrusters.force_min', 5.0, 'each thruster must be able to give 0 N'),
    ('thrusters.force_max', -5.0, 'each thruster must be able to give 0 N'),
])
def test_bad_values_raise_model_error_naming_the_parameter(params, name, value, message):
    params = dict(params)
    params[name] = value
    with pytest.raises(ModelError) as err:
        model_from_parameters(params)
    assert err.value.parameter == name
    assert message in str(err.value)
    assert str(err.value).startswith(f'{name}: ')


def test_missing_parameter_is_named(params):
    del params['vehicle.gripper']
    with pytest.raises(ModelError, match='vehicle.gripper: missing'):
        model_from_parameters(params)


def test_thrusters_that_cannot_make_every_wrench_axis_are_rejected(params):
    params = dict(params)
    # All eight thrusters vertical: no surge, sway or yaw.
    params['thrusters.directions'] = [0.0, 0.0, 1.0] * 8
    with pytest.raises(ModelError, match=r'thrusters.directions: the thrusters span only 3 of'):
        model_from_parameters(params)


def test_non_unit_directions_are_normalised_with_a_warning(params):
    params = dict(params)
    dirs = list(params['thrusters.directions'])
    dirs[0:3] = [2.0, 2.0, 0.0]
    params['thrusters.directions'] = dirs
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        model = model_from_parameters(params)
    assert any('thruster 1 direction has norm 2.82843; normalised' in str(w.message)
               for w in caught)
    np.testing.assert_allclose(model.thrusters.directions[0], [0.70710678, 0.70710678, 0.0])


def test_model_arrays_are_read_only(lirmm):
    with pytest.raises(ValueError):
        lirmm.cables.anchors[0, 0] = 1.0


def test_malformed_yaml_names_the_file_and_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    cables: [1, 2\n')
    with pytest.raises(ConfigFileError, match=r'config: malformed YAML at line \d+'):
        read_parameters_file(bad)


def test_file_without_ros_parameters_is_rejected(tmp_path):
    bad = tmp_path / 'flat.yaml'
    bad.write_text('cables: {names: [a]}\n')
    with pytest.raises(ConfigFileError, match='no "/\\*\\*" block'):
        read_parameters_file(bad)


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(ConfigFileError, match='cannot read file'):
        read_parameters_file(tmp_path / 'nope.yaml')


def test_node_block_overrides_the_shared_block(tmp_path):
    doc = yaml.safe_load(LIRMM.read_text())
    doc = copy.deepcopy(doc)
    doc['allocator_node'] = {'ros__parameters': {'vehicle': {'mass': 80.0}, 'rate': 50.0}}
    path = tmp_path / 'with_node.yaml'
    path.write_text(yaml.safe_dump(doc))
    shared = read_parameters_file(path)
    node = read_parameters_file(path, 'allocator_node')
    assert shared['vehicle.mass'] == pytest.approx(76.35)
    assert node['vehicle.mass'] == pytest.approx(80.0)
    assert node['rate'] == pytest.approx(50.0)


def test_every_error_of_the_tree_pickles_with_its_data():
    """A worker process's error (robustness matrix, concurrent graph runs) reaches its parent
    whole: the message and the data it carries. Exceptions whose __init__ takes other
    arguments than the message do not unpickle by default."""
    import pickle

    from hct_rov_control.allocation import SolverError
    from hct_rov_control.exceptions import AllocationInfeasible, GoalRejected
    from hct_rov_sim.graph_scenario import GraphRunError

    errors = [ModelError('cables.anchors', [1, 2], 'expected 4 anchors'),
              ConfigFileError('config', '/x.yaml', 'malformed YAML'),
              GoalRejected('roll', 3.2, 'beyond the limit'),
              AllocationInfeasible(np.ones(6), np.zeros(6), 'at t = 1 s'),
              SolverError('PROXQP_MAX_ITER_REACHED', 1000), GraphRunError('the graph did not')]
    for error in errors:
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and str(again) == str(error)
        assert {k: str(v) for k, v in vars(again).items()} == \
            {k: str(v) for k, v in vars(error).items()}


@pytest.mark.parametrize('written, value', [('1e3', 1000.0), ('-8e-05', -8e-05), ('5E-2', 0.05),
                                            ('1.0e+3', 1000.0), ('.5e1', 5.0), ('5', 5),
                                            ('1_000', 1000), ('0.35', 0.35)])
def test_numbers_are_read_as_users_write_them(written, value):
    """As rcl's parameter parser reads them: YAML 1.2's exponent floats, which PyYAML's 1.1
    leaves as strings; the other forms as before."""
    from hct_rov_control import yaml_numbers

    got = yaml_numbers.load(f'x: {written}')['x']
    assert got == value and type(got) is type(value)
    assert yaml_numbers.load('x: 1e3x')['x'] == '1e3x' and yaml_numbers.load('x: e3')['x'] == 'e3'


def test_a_tension_max_written_1e3_is_1000_newtons(lirmm):
    from hct_rov_control.model import model_from_parameters, parse_parameters

    text = (REPO / 'config' / 'lirmm_pool.yaml').read_text().replace('tension_max: 1000.0',
                                                                      'tension_max: 1e3')
    assert 'tension_max: 1e3' in text
    model = model_from_parameters(parse_parameters(text))
    assert list(model.cables.tension_max) == [1000.0] * 4

"""The calibration's core (no ROS): flights synthesised from a rig that differs from its model,
identified back within the standard deviations the calibration states, and the flights that
cannot determine what is asked refused by name. The graph's own flight, bag and calibrated
mission are in test_calibration_flight.py."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from hct_rov_control.calibrated_config import with_calibration
from hct_rov_control.calibration import (CalibrationRefused, FlightSamples, Sigmas, calibrate,
                                         in_gauge, report)
from hct_rov_control.dynamics import hydrostatic_wrench
from hct_rov_control.kinematics import fill_wrench_matrix
from hct_rov_control.model import (default_config_path, model_from_parameters,
                                   parse_parameters, read_parameters_file)

PARAMS = read_parameters_file(default_config_path())
#: A finer rig than the LIRMM one, so that a test-sized flight determines every value.
SIGMAS = Sigmas(encoder=5e-6, imu=1e-4, depth=1e-3, load_cell=0.05, thrust=0.05)


def surveyed_exactly(world: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The world's load cells, on a geometry the model has exactly."""
    return {**world, 'anchors': np.zeros((4, 3)), 'attachments': np.zeros((4, 3)),
            'encoders': np.zeros(4)}


def rig(seed: int) -> dict[str, np.ndarray]:
    """A world off its model by a survey's errors, independent per value (the gauge's: anchor
    1's x, y and anchor 2's y exact, as what a survey measures from)."""
    rng = np.random.default_rng(seed)
    anchors = rng.uniform(-0.01, 0.01, (4, 3))
    anchors[0, :2] = anchors[1, 1] = 0.0
    return {'anchors': anchors, 'attachments': rng.uniform(-0.005, 0.005, (4, 3)),
            'encoders': rng.uniform(-0.005, 0.005, 4), 'bias': rng.uniform(-5, 5, 4),
            'scale': 1.0 + rng.uniform(-0.03, 0.03, 4)}


def flight(model, world, poses, seed=0, hold=30, tension=(25.0, 250.0),
           sigmas: Sigmas = SIGMAS) -> FlightSamples:
    """Each pose held for `hold` samples 10 ms apart, read by the world's sensors (`sigmas`):
    the cables at tensions drawn in `tension` [N], the thrusters balancing the rest."""
    rng = np.random.default_rng(seed)
    true = model_from_parameters({
        **PARAMS, 'cables.anchors': (model.cables.anchors + world['anchors']).ravel().tolist(),
        'cables.attachments': (model.cables.attachments + world['attachments']).ravel().tolist()})
    rows = {k: [] for k in ('enc', 'cells', 'R', 'z', 'f')}
    W = np.empty((6, model.m + model.p))
    for pose in poses:
        lengths = fill_wrench_matrix(true, np.asarray(pose, dtype=float), W)
        R = pin.rpy.rpyToMatrix(*pose[3:])
        T = rng.uniform(*tension, model.m)
        f = np.linalg.lstsq(W[:, model.m:], -(W[:, :model.m] @ T + hydrostatic_wrench(true, R)),
                            rcond=None)[0]
        for _ in range(hold):
            rows['enc'].append(lengths / (1 + T / sigmas.axial_stiffness) + world['encoders']
                               + rng.normal(0, sigmas.encoder, model.m))
            rows['cells'].append(world['scale'] * T + world['bias']
                                 + rng.normal(0, sigmas.load_cell, model.m))
            rows['R'].append(R @ pin.exp3(rng.normal(0, sigmas.imu, 3)))
            rows['z'].append(pose[2] + rng.normal(0, sigmas.depth))
            rows['f'].append(f + rng.normal(0, sigmas.thrust, model.p))
    K = len(rows['z'])
    return FlightSamples(np.arange(K) * 0.01, np.array(rows['enc']), np.array(rows['cells']),
                         np.array(rows['R']), np.array(rows['z']), np.array(rows['f']))


def poses_over_the_workspace(n: int, seed: int, yaw=0.8, tilt=0.2) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    home_yaw = -0.322645
    return [np.concatenate([rng.uniform([0.5, 0.5, 0.1], [2.7, 3.9, 0.6]),
                            rng.uniform(-tilt, tilt, 2), [home_yaw + rng.uniform(-yaw, yaw)]])
            for _ in range(n)]


@pytest.fixture(scope='module')
def lirmm_model():
    return model_from_parameters(PARAMS)


@pytest.mark.parametrize('seed', [1, 2])
def test_a_rig_off_its_model_is_identified_within_the_stated_deviations(lirmm_model, seed):
    """Every value of a surveyed rig (anchors +-1 cm, attachments and drum zeros +-5 mm,
    load cells +-5 N and +-3 %) is identified from a flight over the workspace, within three of
    the standard deviations the calibration states, which are small enough to write it."""
    model, world = lirmm_model, rig(seed)
    c = calibrate(model, flight(model, world, poses_over_the_workspace(80, seed)),
                  sigmas=SIGMAS)
    anchors, attachments, heading = in_gauge(model, world['anchors'], world['attachments'])
    assert c.undetermined == []
    for got, want, sd in ((c.anchors, anchors, c.sd['anchors']),
                          (c.attachments, attachments, c.sd['attachments']),
                          (c.encoder_offsets, world['encoders'], c.sd['encoder_offsets']),
                          (c.imu_heading_offset, [heading], c.sd['imu_heading_offset'])):
        assert np.all(np.abs(got - want) <= 3.0 * sd + 1e-12), (got - want, sd)
    # The weigh reads the moments too, whose levers the attachments' height (the gauge's,
    # as drawn) sets: within the calibration's targets rather than its sds.
    assert np.all(np.abs(c.load_cell_bias - world['bias']) < 0.5)
    assert np.all(np.abs(c.load_cell_scale - world['scale']) < 0.003)
    assert np.max(np.abs(c.anchors - anchors)) < 5e-4
    assert c.residuals_after['encoders_m'] < 1.5 * SIGMAS.encoder < \
        c.residuals_before['encoders_m']


def test_a_flight_that_neither_moves_nor_turns_is_refused_naming_what_it_lacks(lirmm_model):
    """Up and down at one yaw (the paper's mission): attachments and encoder offsets cannot be
    told apart from the anchors. Asked for the geometry alone, the calibration refuses, naming
    each value and what the flight lacks."""
    model, world = lirmm_model, rig(3)
    line = [np.array([1.6, 2.211, z, 0.0, 0.0, -0.322645]) for z in np.linspace(0.0, 1.0, 40)]
    with pytest.raises(CalibrationRefused) as info:
        calibrate(model, flight(model, world, line), what=('attachments', 'encoders'),
                  sigmas=SIGMAS)
    said = str(info.value)
    assert 'attachments of cable1: sd' in said and 'does not turn the vehicle enough' in said
    assert 'encoder_offsets of cable4: sd' in said


def test_the_load_cells_alone_are_weighed_and_the_geometry_is_not_touched(lirmm_model):
    """Asked for the load cells alone, on a geometry known exactly, a flight over the
    workspace weighs them (bias and scale); the geometry stays as it is."""
    model, world = lirmm_model, surveyed_exactly(rig(4))
    c = calibrate(model, flight(model, world, poses_over_the_workspace(40, 4)),
                  what=('load_cells',), sigmas=SIGMAS)
    assert c.determined['load_cell_bias'].all() and c.determined['load_cell_scale'].all()
    assert not c.determined['anchors'].any() and not c.determined['encoder_offsets'].any()
    np.testing.assert_array_equal(c.anchors, model.cables.anchors)
    assert np.all(np.abs(c.load_cell_scale - world['scale']) <= 3 * c.sd['load_cell_scale'])
    assert np.all(np.abs(c.load_cell_bias - world['bias']) <= 3 * c.sd['load_cell_bias'])


def test_a_bias_of_the_cables_internal_force_is_not_weighed_on_one_line(lirmm_model):
    """Up and down at one attitude, a bias pattern of opposite cables pulling against each
    other (the rig's internal force) leaves the equilibrium nearly as it is: with the LIRMM
    rig's load cells and ESCs the biases are kept at the input and named as not determined
    (their sds are five times the 2.5 N a written one may have); the scales, which the
    tensions' spread sets, are weighed."""
    model, world = lirmm_model, surveyed_exactly(rig(4))
    line = [np.array([1.6, 2.211, z, 0.0, 0.0, -0.322645]) for z in np.linspace(0.0, 1.0, 40)]
    c = calibrate(model, flight(model, world, line, sigmas=Sigmas()), what=('load_cells',))
    assert not c.determined['load_cell_bias'].any()
    np.testing.assert_array_equal(c.load_cell_bias, model.cables.load_cell_bias)
    assert [(key, name) for key, name, _ in c.undetermined] == \
        [('load_cell_bias', name) for name in model.cables.names]
    assert c.determined['load_cell_scale'].all()


def test_the_scale_is_not_written_when_the_tensions_do_not_vary(lirmm_model):
    """Every hold at the cables' floor (a neutrally buoyant vehicle alone): the bias is
    weighed, the scale is kept, and the report says why."""
    model, world = lirmm_model, surveyed_exactly(rig(5))
    c = calibrate(model, flight(model, world, poses_over_the_workspace(60, 5), tension=(25, 26)),
                  what=('load_cells',), sigmas=SIGMAS)
    assert c.determined['load_cell_bias'].all() and not c.determined['load_cell_scale'].any()
    why = [w for key, _, w in c.undetermined if key == 'load_cell_scale']
    assert len(why) == 4 and 'its tension spans only' in why[0]
    assert 'kept' in report(c, model, 'flight')


def test_too_few_samples_are_refused():
    model = model_from_parameters(PARAMS)
    few = flight(model, rig(6), poses_over_the_workspace(2, 6), hold=5)
    with pytest.raises(CalibrationRefused, match='only 10 samples read the encoders'):
        calibrate(model, few, sigmas=SIGMAS)


def test_the_written_file_differs_from_the_input_only_in_the_identified_values(lirmm_model):
    model, world = lirmm_model, rig(1)
    c = calibrate(model, flight(model, world, poses_over_the_workspace(80, 1)), sigmas=SIGMAS)
    text = default_config_path().read_text()
    out = with_calibration(text, c, model.cables.names, 'bag')
    written = parse_parameters(out)
    calibrated = model_from_parameters(written)
    np.testing.assert_allclose(calibrated.cables.anchors, c.anchors, atol=1e-5)
    np.testing.assert_allclose(calibrated.cables.load_cell_scale, c.load_cell_scale, atol=1e-6)
    changed = {k for k in set(written) | set(PARAMS) if written.get(k) != PARAMS.get(k)}
    assert changed == {'cables.anchors', 'cables.attachments', 'cables.encoder_offsets',
                       'cables.load_cell_bias', 'cables.load_cell_scale', 'imu.heading_offset'}
    # Each value's standard deviation is beside it, and the rest of the file is the input's.
    assert '# cable3: +- ' in out and ' mm' in out and ' %' in out
    kept = [line for line in text.splitlines() if 'anchors' not in line]
    assert sum(line in out.splitlines() for line in kept) >= len(kept) - 25
    assert yaml.safe_load(out)['/**']['ros__parameters']['frame_id'] == 'pool'


def test_the_imu_heading_offset_turns_the_readings_about_the_vertical():
    model = model_from_parameters({**PARAMS, 'imu.heading_offset': 0.01})
    R = pin.rpy.rpyToMatrix(0.1, -0.05, 0.3)
    np.testing.assert_allclose(pin.rpy.matrixToRpy(model.attitude_read(R @ np.eye(3))),
                               pin.rpy.matrixToRpy(pin.rpy.rpyToMatrix(0, 0, -0.01) @ R))
    assert model_from_parameters(PARAMS).attitude_read(R) is R
    with pytest.raises(Exception, match='imu.heading_offset'):
        model_from_parameters({**PARAMS, 'imu.heading_offset': 4.0})


@pytest.mark.parametrize('args, says', [
    (['--what', 'laser'], "expected a comma-separated subset of anchors,attachments"),
    (['--fly'], '--fly: takes no BAG'),
    (['--seed', '3'], '--seed and --mission go with --fly'),
])
def test_calibrate_refuses_bad_input_by_name(tmp_path, capsys, args, says):
    from hct_rov_control.cli import main

    bag = tmp_path / 'bag'
    bag.mkdir()
    try:
        code = main(['calibrate', str(bag), '--out', str(tmp_path / 'out.yaml'), *args])
    except SystemExit as exc:  # (argparse's refusal)
        code = exc.code
    assert code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / 'out.yaml').exists()

"""The sensors' calibration in the model (`cables.encoder_offsets`, `cables.load_cell_bias`,
`cables.load_cell_scale`): what the pipeline reads through, and what it is worth in flight."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import (default_config_path, model_from_parameters,
                                   read_parameters_file)
from hct_rov_sim.closed_loop import run_scenario

PARAMS = read_parameters_file(default_config_path())
MISSION = default_config_path().parent / 'missions' / 'paper.yaml'
#: Beyond the survey's ranges: drums zeroed up to 8 mm off, cells up to 6 N and 4 % off.
OFFSETS = [0.008, -0.006, 0.005, -0.007]
BIAS = [6.0, -4.0, 5.0, -6.0]
SCALE = [1.04, 0.97, 1.03, 0.96]
CALIBRATION = {'cables.encoder_offsets': OFFSETS, 'cables.load_cell_bias': BIAS,
               'cables.load_cell_scale': SCALE}


def test_the_readings_are_taken_through_the_calibration():
    model = model_from_parameters({**PARAMS, **CALIBRATION})
    lengths, tensions = np.array([3.1, 3.2, 3.3, 3.4]), np.array([100.0, 200.0, 0.0, 400.0])
    read_lengths = lengths + OFFSETS
    read_cells = np.asarray(SCALE) * tensions + BIAS
    np.testing.assert_allclose(model.cables.lengths_read(read_lengths), lengths, atol=1e-12)
    np.testing.assert_allclose(model.cables.tensions_read(read_cells), tensions, atol=1e-9)
    nominal = model_from_parameters(PARAMS)  # (scalars 0, 0, 1: the readings themselves)
    assert nominal.cables.lengths_read(read_lengths) is read_lengths
    assert nominal.cables.tensions_read(read_cells) is read_cells


@pytest.mark.parametrize('name, value, says', [
    ('cables.encoder_offsets', [0.0, 0.0, 1.5, 0.0], 'cable 3 is outside [-1, 1]'),
    ('cables.load_cell_scale', 0.0, 'cable 1 is outside [0.5, 2]'),
    ('cables.load_cell_scale', [1.0, 1.0, 1.0], 'expected 4 numbers'),
    ('cables.load_cell_bias', 'high', 'expected a list of numbers'),
])
def test_a_bad_calibration_is_refused_by_name(name, value, says):
    with pytest.raises(ModelError, match=name) as info:
        model_from_parameters({**PARAMS, name: value})
    assert says in str(info.value)


def _fly(known: bool) -> dict:
    world = {'sim.truth.encoder_offset': OFFSETS, 'sim.truth.load_cell_bias': BIAS,
             'sim.truth.load_cell_scale': SCALE}
    params = {**PARAMS, **world, **(CALIBRATION if known else {})}
    return run_scenario(model_from_parameters(params), params, 'hct', 250.0, MISSION,
                        'kinetostatic').summary


def test_a_rig_whose_sensors_are_off_flies_as_a_matched_one_once_its_model_says_so():
    """Encoders and load cells off by more than a survey leaves: with the offsets, biases and
    scales in the model, the 250 kg paper mission on the estimate is flown as on a rig that
    matches its model (the estimate as good, the tracking within its tolerance); without them
    the estimate carries the offsets."""
    nominal = run_scenario(model_from_parameters(PARAMS), PARAMS, 'hct', 250.0, MISSION,
                           'kinetostatic').summary
    known, unknown = _fly(True), _fly(False)
    assert known['success'], known['failure_reason']
    assert known['estimation_rms_position_error_m'] < \
        nominal['estimation_rms_position_error_m'] + 5e-4
    assert known['max_position_error_m'] < nominal['max_position_error_m'] + 0.005
    assert known['tension_over_rating'] == nominal['tension_over_rating']
    assert unknown['estimation_rms_position_error_m'] > \
        2.0 * known['estimation_rms_position_error_m']

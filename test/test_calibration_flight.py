"""The calibration recipe end to end (hct_rov_sim.calibration_flight, `hct-rov calibrate --fly`):
a calibration flight through the ROS graph, recorded, in a rig off its model by a survey's
errors with the sensors' noise; `hct-rov calibrate` on the bag; and the 250 kg paper mission
flown with the parameters file it writes."""

from __future__ import annotations

import numpy as np
import pytest

from hct_rov_control.calibration import in_gauge
from hct_rov_control.model import default_config_path, load_model
from hct_rov_sim.calibration_flight import markdown, recipe, survey_errors

#: A shorter calibration flight (the shipped one is config/missions/calibration.yaml): a sweep
#: over the workspace turned +-0.8 rad, and two holds with the 50 kg weight near home.
SHORT = """payload_kg: 50.0
steps:
  - {goto: [1.6, 2.211, 0.55, 0.0, 0.0, -0.322645], duration: 6.0}
  - {goto: [0.6, 0.7, 0.55, 0.2, -0.1, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [2.6, 0.7, 0.15, -0.1, 0.2, -1.123], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [2.6, 3.7, 0.55, 0.2, 0.1, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [0.6, 3.7, 0.15, -0.1, 0.2, -1.123], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [1.6, 2.211, 0.35, 0.0, 0.0, -0.322645], duration: 10.0}
  - {event: attach_payload}
  - {goto: [1.3, 2.0, 0.45, 0.06, -0.06, 0.0], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.9, 2.5, 0.25, -0.06, 0.06, -0.65], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.6, 2.211, 0.35, 0.0, 0.0, -0.322645], duration: 6.0}
  - {event: detach_payload}
  - {goto: home, duration: 10.0}
"""


def _written(report: str) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """The report's written values: (parameter, cable or "imu") -> (values, sds)."""
    out = {}
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 5 and cells[4] == 'yes':
            out[(cells[0].strip('`'), cells[1])] = (
                np.array([float(v) for v in cells[2].split(',')]),
                np.array([float(v) for v in cells[3].split(',')]))
    return out


@pytest.mark.parametrize('seed', [7])
def test_a_rig_calibrated_from_its_flight_flies_as_one_that_matches_its_model(processes,
                                                                             tmp_path, seed):
    """Every value written is the truth (in the calibration's gauge) within three of the
    standard deviations the report states for it; and the 250 kg paper mission on the
    calibrated file flies within 5 mm RMS and 30 mm, with no true tension above the rating,
    its estimate better than on the surveyed file."""
    mission = tmp_path / 'calibration.yaml'
    mission.write_text(SHORT)
    result = recipe(seed, tmp_path / 'recipe', processes.env, mission)
    said = result['report']
    assert (tmp_path / 'recipe' / 'calibrated.md').read_text() == said
    surveyed = load_model(default_config_path())
    world = survey_errors(seed)
    anchors, attachments, heading = in_gauge(surveyed, world['anchor_offsets'],
                                             world['attachment_offsets'])
    truths = {'cables.anchors': anchors, 'cables.attachments': attachments,
              'cables.encoder_offsets': world['encoder_offset'],
              'cables.load_cell_bias': world['load_cell_bias'],
              'cables.load_cell_scale': world['load_cell_scale'],
              'imu.heading_offset': [heading]}
    written = _written(said)
    assert {'cables.anchors', 'cables.attachments', 'cables.encoder_offsets'} <= \
        {name for name, _ in written}, said
    for (name, item), (value, sd) in written.items():
        k = 0 if item == 'imu' else surveyed.cables.names.index(item)
        truth = np.atleast_1d(np.asarray(truths[name])[k])
        assert np.all(np.abs(value - truth) <= 3.0 * sd), (name, item, value - truth, sd)
    s, before = result['flights']['calibrated'], result['flights']['surveyed']
    assert s['success'], s['failure_reason']
    assert s['rms_position_error_m'] < 0.005 and s['max_position_error_m'] < 0.030, \
        s['failure_reason']
    assert s['tension_over_rating']['true'] == 0
    assert s['estimation_rms_position_error_m'] < before['estimation_rms_position_error_m']
    assert '| calibrated | nominal |' in markdown(result)

"""Each custom interface goes across DDS between two processes with localhost-only discovery."""

from __future__ import annotations

import json

import pytest

MESSAGES = {
    'hct_rov_msgs/msg/AllocationResult': {
        'header': {'frame_id': 'pool'}, 'mode': 'hct', 'status': 1, 'status_text': 'saturated',
        'wrench_wanted': {'force': {'z': 147.15}}, 'wrench_achieved': {'force': {'z': 147.0}},
        'wrench_error_norm': 0.15, 'solve_time': 2.5e-5, 'iterations': 4,
        'cable_names': ['cable1', 'cable2'], 'thruster_names': ['t1'], 'saturated': [],
        'disabled': ['t1'], 'tensions': [36.8, 36.9], 'cable_lengths': [3.06, 3.05],
        'thrusts': [0.0],
    },
    'hct_rov_msgs/msg/Capacity': {
        'header': {'frame_id': 'pool'}, 'max_payload_kg': 296.4, 'min_payload_kg': -27.2,
        'payload_kg': 250.0, 'spare_kg': 46.4, 'margin': 67.8,
        'limiting': ['cable1:max', 't6:max'], 'lost': ['cable2'],
    },
    'hct_rov_msgs/msg/ThrusterCommand': {
        'header': {'frame_id': 'base_link'}, 'names': ['t1', 't2'], 'force': [12.5, -70.0],
    },
    'hct_rov_msgs/msg/WinchCommand': {
        'header': {'frame_id': 'pool'}, 'names': ['cable1', 'cable2'], 'mode': [0, 2],
        'length': [3.0588, 3.0576], 'tension': [250.0, 5.0],
    },
    'hct_rov_msgs/msg/TrajectorySetpoint': {
        'header': {'frame_id': 'pool'}, 'pose': {'position': {'x': 1.6, 'y': 2.211, 'z': 0.5},
                                                 'orientation': {'z': 0.16, 'w': 0.987}},
        'twist': {'linear': {'z': -0.04}}, 'accel': {'linear': {'z': 0.001}},
        'progress': 0.5, 'segment': 1, 'holding': False,
    },
}


def _subset(expected, actual, path=''):
    if isinstance(expected, dict):
        for key, value in expected.items():
            _subset(value, actual[key], f'{path}.{key}')
    elif isinstance(expected, list):
        assert len(actual) == len(expected), path
        for k, (e, a) in enumerate(zip(expected, actual)):
            _subset(e, a, f'{path}[{k}]')
    elif isinstance(expected, float):
        assert actual == pytest.approx(expected), path
    else:
        assert actual == expected, path


@pytest.mark.parametrize('type_name', sorted(MESSAGES))
def test_custom_message_crosses_dds_between_processes(processes, type_name):
    assert processes.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    fields = MESSAGES[type_name]
    topic = '/hct_rov/test_' + type_name.split('/')[-1].lower()
    listener = processes.helper('ros_echo.py', 'listen', topic, type_name, '2', '20')
    processes.helper('ros_echo.py', 'publish', topic, type_name, json.dumps(fields), '20', '25')
    out, err = listener.communicate(timeout=40)
    assert listener.returncode == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 2
    _subset(fields, json.loads(lines[0]))


def test_move_to_action_round_trip_between_processes(processes):
    processes.helper('move_to_echo.py', 'server', '/hct_rov/move_to_test')
    client = processes.helper('move_to_echo.py', 'client', '/hct_rov/move_to_test', '1.6', '2.2',
                              '0.25')
    out, err = client.communicate(timeout=60)
    assert client.returncode == 0, err
    events = [json.loads(line) for line in out.strip().splitlines()]
    feedback = [e['feedback'] for e in events if 'feedback' in e]
    result = [e['result'] for e in events if 'result' in e]
    assert [f['progress'] for f in feedback] == [0.5, 1.0]
    assert result == [{'success': True, 'message': 'arrived at 0.25', 'position_error': 1e-3,
                       'orientation_error': 0.0}]

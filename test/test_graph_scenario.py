"""Scenarios through the ROS graph: every node a process, simulated time, a bag, and a summary
that agrees with the in-process loop."""

from __future__ import annotations

import json

import numpy as np
from rosbags.highlevel import AnyReader

from hct_rov_control.model import load_model
from hct_rov_control.recording import typestore

from conftest import hct_rov

SHORT = ('payload_kg: 15\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], duration: 3}\n'
         '  - {event: attach_payload}\n  - {goto: home, until: 6}\n')

#: How close the ROS graph must come to the in-process loop. Both run the same core objects on
#: the same kind of inputs (`test_replay.py` shows the graph's commands are the core's to the
#: bit); what differs is the experiment's start: the graph holds home for 3 s from just-taut
#: cables, closed once its processes are up, the loop starts pre-tensioned at the mission's
#: start. So their sensor-noise draws differ: the tracking agrees to a few micrometres (one run:
#: 6.70 / 24.10 mm against 6.69 / 24.10 mm), the noise-driven peaks less (thrust 20.1 N against
#: 23.3 N, tension 901.6 N against 902.0 N).
TOLERANCE = {'rms_position_error_m': 0.0005, 'max_position_error_m': 0.002,
             'max_tension_N': 5.0, 'max_abs_thrust_N': 8.0,
             'estimation_rms_position_error_m': 0.0002}


def test_paper_through_ros_gives_the_four_outcomes(processes, tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text(SHORT)
    out = tmp_path / 'paper'
    proc = hct_rov('paper', '--through-ros', '--mission', str(mission), '--out', str(out),
                   env=processes.env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    comparison = json.loads((out / 'comparison.json').read_text())
    runs = comparison['scenarios']
    assert comparison['through'] == 'ros'
    assert runs['rov_15kg']['success'] and runs['hct_15kg']['success']
    assert runs['hct_250kg']['success']
    assert not runs['rov_250kg']['success']
    # The supervisor refuses the object at the grasp, through the graph as offline: the
    # gripper opens on allocator_node's gripper/release.
    assert runs['rov_250kg']['final_state'] == 'grasp_refused'
    assert 'beyond the capacity here without cable1, cable2, cable3, cable4' in \
        runs['rov_250kg']['failure_reason']
    for name in runs:
        assert (out / name / 'bag' / 'metadata.yaml').is_file()
        assert runs[name]['limit_violations'] == 0
    # This short mission moves 0.2 m in 3 s, so the carrying peak is dynamic; the paper's
    # mission gives 97.9 % (docs/simulation.md).
    assert comparison['thrust_reduction_15kg_carrying'] >= 0.85
    assert 'Through: ros.' in (out / 'comparison.md').read_text()


def test_scenario_refuses_bad_combinations(tmp_path):
    both = hct_rov('scenario', '--mode', 'hct', '--payload', '1', '--offline', '--through-ros',
                   '--out', str(tmp_path))
    assert both.returncode == 2 and 'not allowed with argument' in both.stderr
    no_imu = hct_rov('scenario', '--mode', 'hct', '--payload', '1', '--through-ros',
                     '--estimator', 'kinetostatic_no_imu', '--out', str(tmp_path / 'x'))
    assert no_imu.returncode == 2 and 'only --offline has it' in no_imu.stderr
    (tmp_path / 'y' / 'bag').mkdir(parents=True)
    exists = hct_rov('scenario', '--mode', 'hct', '--payload', '1', '--through-ros',
                     '--out', str(tmp_path / 'y'))
    assert exists.returncode == 2 and 'will not overwrite a bag' in exists.stderr


def test_the_main_job_through_ros_agrees_with_offline(processes, tmp_path):
    """`hct-rov demo` on a short mission: HCT 250 kg on the estimator through the graph and in
    the in-process loop; the two agree, and the bag holds what the summary was made from."""
    mission = tmp_path / 'short.yaml'
    mission.write_text(SHORT)
    out = tmp_path / 'demo'
    proc = hct_rov('demo', '--mission', str(mission), '--out', str(out), env=processes.env,
                   timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    for line in ('ROS graph: success True', 'offline: success True', f'bag:        {out}/ros/bag'):
        assert line in proc.stdout, proc.stdout
    # The main job checks its own bag: the core, fed the recorded sensors, gives its commands.
    assert 'replay of the bag through the control core: ' in proc.stdout
    assert 'commands identical to the recorded ones (largest difference 0;' in proc.stdout
    assert json.loads((out / 'replay' / 'comparison.json').read_text())['identical']
    ros = json.loads((out / 'ros' / 'summary.json').read_text())
    offline = json.loads((out / 'offline' / 'summary.json').read_text())
    assert ros['through'] == 'ros' and offline['through'] == 'offline'
    for where in ('ros', 'offline'):
        assert sorted(p.name for p in (out / where / 'plots').glob('*.png')) == [
            'pose.png', 'tensions.png', 'thrusters.png', 'tracking_error.png',
            'velocity_acceleration.png']
    assert ros['limit_violations'] == 0 and ros['safe_hold_s'] == 0.0
    assert abs(ros['control_rate_hz'] - 100.0) < 0.5  # lockstep: the nominal rate throughout
    for key, tol in TOLERANCE.items():
        assert abs(ros[key] - offline[key]) <= tol, (key, ros[key], offline[key])
    assert abs(ros['goal_reached_s'] - offline['goal_reached_s']) <= 0.02
    assert set(offline) - {'bag'} <= set(ros)

    # The time series come from the bag: its allocation messages are the rows.
    bag = out / 'ros' / 'bag'
    with AnyReader([bag], default_typestore=typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        clock = [c for c in reader.connections if c.topic == '/clock']
        stamps = [t for _, t, _ in reader.messages(connections=clock)]
    rows = (out / 'ros' / 'timeseries.csv').read_text().splitlines()
    assert counts['/hct_rov/allocation'] >= len(rows) - 1 > 800
    for topic in ('/hct_rov/ground_truth', '/hct_rov/ground_truth/actuators', '/hct_rov/reference',
                  '/hct_rov/estimated_pose', '/hct_rov/winches/command', '/hct_rov/markers',
                  '/hct_rov/thrusters/state'):
        assert counts.get(topic, 0) > 0, topic
    assert np.all(np.diff(stamps) >= 0)  # recorded in simulated time
    # The markers: every actuator from both nodes that draw them, their status texts, and
    # the pool (docs/visualization.md's namespaces).
    with AnyReader([bag], default_typestore=typestore()) as reader:
        markers = [c for c in reader.connections if c.topic == '/hct_rov/markers']
        every = [m for _, _, raw in reader.messages(connections=markers)
                 for m in reader.deserialize(raw, markers[0].msgtype).markers]
    drawn = {(m.ns, m.id) for m in every}
    model = load_model()
    expected = {(f'{node}/{what}', 0) for node in ('allocator', 'mock_hardware')
                for what in ('cables', 'status')} | \
        {(f'{node}/thrusters', j) for node in ('allocator', 'mock_hardware')
         for j in range(model.p)} | \
        {(f'pool/{what}', 0) for what in ('frame', 'floor', 'surface', 'anchors')} | \
        {('trajectory/goal', 0), ('trajectory/phase', 0)}
    assert expected <= drawn, expected - drawn
    phases = {m.text for m in every if m.ns == 'trajectory/phase'}
    assert any(text.startswith('segment 2 of 2: holding; last event attach_payload at ')
               for text in phases), phases
    # The vehicle's URDF, latched and published once at the start: the bag shows the vehicle.
    assert counts.get('/hct_rov/robot_description') == 1, counts
    # The frames: the fixed ones once, latched; pool -> base_link at every estimate, and the
    # truth's beside it.
    assert counts.get('/tf_static') == 1, counts
    assert counts.get('/tf', 0) >= counts['/hct_rov/odom'], counts

"""Sweeps on Dask: the fault x phase matrix and the Monte Carlo worlds, against the capacity
model's predictions; local workers, a real scheduler with two workers on loopback, resuming.
The runs fly a shortened mission (0.5 m down in 12 s, the grasp, home by 24 s) to keep the
suite quick; the whole matrix on the paper's mission is `hct-rov faults`."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hct_rov_control.model import model_from_parameters, read_parameters_file
from hct_rov_control.trajectory import Limits, load_mission
from hct_rov_sim import fault_matrix, monte_carlo
from hct_rov_sim.sweep import run_sweep

from conftest import REPO, hct_rov

CONFIG = REPO / 'config' / 'lirmm_pool.yaml'
SHORT = ('payload_kg: 250\nsteps:\n  - {goto: [1.6, 2.211, 0.5, 0, 0, -0.322645], duration: 12}\n'
         '  - {event: attach_payload}\n  - {goto: home, until: 24}\n')

#: The matrix's representative subset: a cable at each phase with 250 kg (refused, refused,
#: refused in the ramp, released, released at home), the IMU and a load cell before the
#: grasp, a vertical thruster while grasping, a drop while carrying, a
#: cable with 15 kg while carrying (three cables hold it), a slipping winch and the pressure
#: sensor at depth; and where the suite once failed between those points: a cable lost in
#: the weigh of a light object (the drums locked), a light object falling off with the
#: cables taut, an unknown object refused in its ramp on three cables (the bounce on them).
SUBSET = [('cable:2', 'descending', 250.0), ('cable:2', 'before_grasp', 250.0),
          ('cable:2', 'grasp', 250.0), ('cable:2', 'carrying', 250.0),
          ('cable:2', 'home', 250.0), ('imu:1', 'before_grasp', 250.0),
          ('load_cell:1', 'before_grasp', 250.0), ('thruster:5', 'grasp', 250.0),
          ('drop:1', 'carrying', 250.0), ('cable:3', 'carrying', 15.0),
          ('slack:1', 'before_grasp', 15.0), ('pressure:1', 'before_grasp', 250.0),
          ('cable:4', 'grasp', 15.0), ('drop:1', 'carrying', 15.0),
          ('slack:1', 'descending', 'unknown'), ('drop:1', 'home', 250.0)]


@pytest.fixture(scope='module')
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp('sweeps') / 'short.yaml'
    path.write_text(SHORT)
    return path


@pytest.fixture(scope='module')
def matrix(short, tmp_path_factory):
    params = read_parameters_file(CONFIG)
    model = model_from_parameters(params)
    plan = load_mission(short, model, Limits.from_parameters(params))
    every = fault_matrix.tasks(model, plan, CONFIG, short)
    chosen = [t for t in every if (t['fault'].split('@')[0], t['phase'], t['payload']) in SUBSET]
    assert len(chosen) == len(SUBSET)
    out = tmp_path_factory.mktemp('matrix')
    return run_sweep(fault_matrix.fly_task, chosen, out, jobs=2), out, chosen


def test_the_matrix_has_every_kind_at_every_phase(short):
    params = read_parameters_file(CONFIG)
    model = model_from_parameters(params)
    plan = load_mission(short, model, Limits.from_parameters(params))
    every = fault_matrix.tasks(model, plan, CONFIG, short)
    kinds = fault_matrix.fault_kinds(model)
    assert len(kinds) == 4 + 4 + 8 + 4 + 4 + 3
    # every kind at all five phases and three payloads, a drop only from the grasp on
    assert len(every) == 3 * (5 * (len(kinds) - 1) + 3)
    assert fault_matrix.phase_times(plan) == {'descending': 3.0, 'before_grasp': 9.0,
                                              'grasp': 12.5, 'carrying': 18.5, 'home': 25.0}


@pytest.mark.parametrize('kind, phase, payload', SUBSET)
def test_each_run_ends_as_the_capacity_model_predicts(matrix, kind, phase, payload):
    rows = matrix[0]
    row = next(r for r in rows if r['fault'].startswith(kind + '@') and r['phase'] == phase
               and r['payload'] == payload)
    assert row['final_state'] == row['predicted'] or \
        (row['predicted'], row['final_state']) == ('degraded', 'nominal'), row
    assert row['contact_speed_m_s'] <= fault_matrix.MAX_CONTACT_SPEED, row
    assert row['passed'] and row['failed_checks'] == [], row


def test_the_predictions_tell_the_phases_apart(matrix):
    """A cable under 250 kg: refused before and during the grasp, let go of after it; the
    sensors flown through; a drop said as such."""
    rows = matrix[0]
    by = {(r['fault'].split('@')[0], r['phase'], r['payload']): r['predicted'] for r in rows}
    assert [by['cable:2', p, 250.0] for p in fault_matrix.PHASES] == \
        ['grasp_refused', 'grasp_refused', 'grasp_refused', 'released', 'released']
    assert by['imu:1', 'before_grasp', 250.0] == by['load_cell:1', 'before_grasp', 250.0] == \
        'degraded'
    assert by['drop:1', 'carrying', 250.0] == 'dropped'
    assert by['cable:3', 'carrying', 15.0] == 'degraded'


def test_the_matrix_writes_its_table_and_plot(matrix, tmp_path):
    rows = matrix[0]
    fault_matrix.write(rows, tmp_path, '# provenance\n')
    text = (tmp_path / 'faults.md').read_text()
    assert text.startswith('# provenance') and text.count('\n| `') == len(rows)
    assert json.loads((tmp_path / 'faults.json').read_text()) == rows
    assert (tmp_path / 'faults.png').stat().st_size > 10_000


def test_a_killed_sweep_resumes_without_flying_the_finished_runs(matrix, tmp_path):
    """The rows written are taken as they are: a second sweep over the same folder flies
    only the one whose row is gone (and a row cut off by a kill is flown again)."""
    rows, out, tasks = matrix
    runs = sorted((out / 'runs').glob('*.json'))
    assert len(runs) == len(rows)
    runs[0].unlink()
    runs[1].write_text('{"key": "cut off')
    flown = []
    again = run_sweep(fault_matrix.fly_task, tasks, out, jobs=1,
                      progress=lambda row, done, total: flown.append(row['key']))
    assert sorted(flown) == sorted([runs[0].stem, runs[1].stem])
    assert again == rows


def test_world_draws_repeat_and_stay_in_their_ranges():
    worlds = [monte_carlo.draw_world(7, k, 250.0, 76.35, 8, 4) for k in range(200)]
    assert worlds == [monte_carlo.draw_world(7, k, 250.0, 76.35, 8, 4) for k in range(200)]
    assert worlds[0] != monte_carlo.draw_world(8, 0, 250.0, 76.35, 8, 4)
    r = monte_carlo.RANGES
    for w in worlds:
        t = w['truth']
        if w['plan_payload'] == 'unknown':
            assert 50.0 <= t['payload_kg'] <= 300.0
        else:
            assert 200.0 <= t['payload_kg'] <= 300.0
        assert abs(t['displaced_mass'] - 76.35) <= r['trim_kg']
        assert max(map(abs, t['com'])) <= 0.02 and max(map(abs, t['cob'])) <= 0.01
        assert all(0.7 <= e <= 1.0 for e in t['thruster_efficiency'])
        assert max(map(abs, t['disturbance'][:3])) <= 40 and max(map(abs, t['disturbance'][3:])) <= 5
        assert max(map(abs, t['current'])) <= 0.15
        assert 0.0 <= t['wave_amplitude'][2] <= monte_carlo.wave_force(0.02, 4.0, 76.35)
        _within_the_survey(t)
    unknown = sum(w['plan_payload'] == 'unknown' for w in worlds)
    assert 30 <= unknown <= 70  # one in four


def _within_the_survey(truth):
    """The survey's errors of a drawn world or rig are within SURVEY, one per coordinate."""
    r = monte_carlo.SURVEY
    for key, size, half, centre in (('anchor_offsets', 12, r['anchor_m'], 0.0),
                                    ('attachment_offsets', 12, r['attachment_m'], 0.0),
                                    ('encoder_offset', 4, r['encoder_offset_m'], 0.0),
                                    ('load_cell_bias', 4, r['load_cell_bias_N'], 0.0),
                                    ('load_cell_scale', 4, r['load_cell_scale'], 1.0)):
        values = np.asarray(truth[key])
        assert values.shape == (size,) and np.all(np.abs(values - centre) <= half + 1e-9), key


def test_rigs_differ_by_independent_survey_errors_alone():
    """A rig is the model's world but for its survey, every anchor, attachment, drum and
    load cell drawn on its own (no common offset: the benign pattern that nearly rotates the
    frame), the same for the same seed."""
    rigs = [monte_carlo.draw_rig(1, k, 250.0, 4) for k in range(100)]
    assert rigs == [monte_carlo.draw_rig(1, k, 250.0, 4) for k in range(100)]
    anchors = np.array([r['truth']['anchor_offsets'] for r in rigs])
    for r in rigs:
        assert set(r['truth']) == {'payload_kg', 'anchor_offsets', 'attachment_offsets',
                                   'encoder_offset', 'load_cell_bias', 'load_cell_scale'}
        assert r['truth']['payload_kg'] == 250.0 and r['plan_payload'] == 250.0
        _within_the_survey(r['truth'])
    # Independent coordinates: their correlations are those of independent draws.
    corr = np.corrcoef(anchors.T)
    assert np.max(np.abs(corr - np.eye(12))) < 0.35
    assert np.all(anchors.std(axis=0) > 0.004)  # uniform +-10 mm: 5.8 mm


@pytest.mark.parametrize('k', [0, 1])
def test_an_uncalibrated_rig_flies_the_250_kg_mission(k):
    """Rigs surveyed to +-1 cm (anchors), +-5 mm (attachments, drum zeros), +-5 N and
    +-3 % (load cells) fly the paper's 250 kg mission with the estimator in the loop to its end
    within mission.tolerance, no false alarm, no true tension above the rating (the whole
    sample of 30, each flown again with the length residuals weighted by the encoders' noise
    alone: docs/results/uncalibrated.md)."""
    mission = REPO / 'config' / 'missions' / 'paper.yaml'
    row = monte_carlo.fly_task(monte_carlo.tasks(1, 30, CONFIG.resolve(), mission, [k],
                                                 rigs=True)[0])
    assert row['success'], row
    assert row['final_state'] == 'nominal' and row['true_over_rating'] == 0
    assert row['max_error_mm'] < 50.0


def test_a_2_cm_wave_pushes_with_3_8_newtons():
    assert monte_carlo.wave_force(0.02, 4.0, 76.35) == pytest.approx(3.77, abs=0.01)


@pytest.mark.parametrize('k, n, low, high', [(990, 1000, 0.9817, 0.9946), (20, 20, 0.8389, 1.0),
                                             (0, 10, 0.0, 0.2775)])
def test_the_wilson_interval(k, n, low, high):
    lo, hi = monte_carlo.wilson(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def cluster(tmp_path_factory):
    """A real Dask scheduler and two workers, each its own process, on loopback."""
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    bindir = Path(sys.executable).parent
    logs = tmp_path_factory.mktemp('dask')
    env = {**os.environ, 'DASK_DISTRIBUTED__WORKER__DAEMON': 'False'}
    procs = [subprocess.Popen([str(bindir / 'dask'), 'scheduler', '--host', '127.0.0.1',
                               '--port', str(port), '--no-dashboard'],
                              stdout=(logs / 'scheduler.log').open('w'),
                              stderr=subprocess.STDOUT, env=env)]
    for k in range(2):
        procs.append(subprocess.Popen([str(bindir / 'dask'), 'worker', address, '--nthreads',
                                       '1', '--host', '127.0.0.1', '--no-dashboard',
                                       '--name', f'w{k}'],
                                      stdout=(logs / f'worker{k}.log').open('w'),
                                      stderr=subprocess.STDOUT, env=env, cwd=str(REPO)))
    from distributed import Client
    deadline = time.monotonic() + 60
    while True:
        try:
            with Client(address, timeout='2s') as client:
                if len(client.scheduler_info()['workers']) == 2:
                    break
        except OSError:
            pass
        assert time.monotonic() < deadline, (logs / 'scheduler.log').read_text()
        time.sleep(0.5)
    yield address
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        p.wait(timeout=30)


def test_ten_worlds_give_the_same_summary_on_a_cluster_and_on_one_local_worker(
        cluster, short, tmp_path):
    """Bit for bit: the 10 worlds' rows and summaries through a scheduler and two workers,
    and in one local worker process."""
    tasks = monte_carlo.tasks(3, 10, CONFIG, short)
    remote = run_sweep(monte_carlo.fly_task, tasks, tmp_path / 'cluster', address=cluster)
    local = run_sweep(monte_carlo.fly_task, tasks, tmp_path / 'local', jobs=1)
    assert json.dumps(remote, sort_keys=True) == json.dumps(local, sort_keys=True)
    assert monte_carlo.summarize(remote) == monte_carlo.summarize(local)
    # Every world ends in a state the suite explains, no actuator blamed, within limits.
    # (Those that end short of their prediction are the sweep's findings: docs/faults.md.)
    assert all(r['final_state'] != 'failed' and r['false_alarms'] == [] for r in remote), \
        [(r['k'], r['final_state'], r['failure_reason']) for r in remote]
    assert sum(r['success'] for r in remote) >= 8


def test_the_cli_replays_one_world_alone(short, tmp_path):
    """`--case K` flies world K of the seed, and gives the row the sweep gave it."""
    proc = hct_rov('robustness', '--monte-carlo', '20', '--seed', '3', '--case', '5',
                   '--mission', str(short), '--out', str(tmp_path), '--jobs', '1')
    assert proc.returncode in (0, 1), proc.stderr
    row = json.loads((tmp_path / 'runs' / 'world00005.json').read_text())
    again = monte_carlo.fly_task(monte_carlo.tasks(3, 20, CONFIG.resolve(), short.resolve(),
                                                   [5])[0])
    assert row == again
    assert '1 of 1 worlds' in proc.stdout or '0 of 1 worlds' in proc.stdout
    bad = hct_rov('robustness', '--monte-carlo', '20', '--case', '25', '--out', str(tmp_path))
    assert bad.returncode == 2 and '--case: world 25 is not in 0..19' in bad.stderr

"""`hct-rov replay`: a graph bag's inputs through the control core again.

One lockstep graph run (HCT 250 kg on estimator_node, the short lift) is recorded once; its
replay must give the recorded commands to the bit, a changed gain must give other commands
and say from when, and a bag without what the replay needs is refused by topic."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from hct_rov_control.recording import typestore
from hct_rov_control.rosenv import fresh_domain_id, release_domain_id, ros_environment

from conftest import REPO, hct_rov

SHORT = ('payload_kg: 250\nsteps:\n  - {goto: [1.6, 2.211, 0.8, 0, 0, -0.322645], duration: 3}\n'
         '  - {event: attach_payload}\n  - {goto: home, until: 6}\n')


@pytest.fixture(scope='module')
def graph_bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('replay')
    (out / 'short.yaml').write_text(SHORT)
    domain = fresh_domain_id()
    try:
        proc = hct_rov('scenario', '--mode', 'hct', '--payload', '250', '--mission',
                       str(out / 'short.yaml'), '--through-ros', '--estimator', 'kinetostatic',
                       '--out', str(out / 'ros'), env=ros_environment(domain), timeout=600)
    finally:
        release_domain_id(domain)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / 'ros' / 'bag'


def replay(bag: Path, out: Path, *args: str):
    proc = hct_rov('replay', str(bag), '--out', str(out), *args, timeout=300)
    comparison = json.loads((out / 'comparison.json').read_text()) if proc.returncode == 0 \
        else None
    return proc, comparison


def copy_bag(src: Path, dst: Path, drop: tuple[str, ...] = (),
             retype: dict[str, str] | None = None, drop_first: dict[str, int] | None = None
             ) -> Path:
    """A copy of a bag without the topics `drop`, with each topic of `retype` recorded as
    another type instead (one std_msgs/Float64 message), and without the first n messages of
    each topic of `drop_first` (a recorder that heard its publisher late)."""
    store = typestore()
    retype = retype or {}
    skip = dict(drop_first or {})
    with Reader(src) as reader, Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for c in reader.connections:
            if c.topic in drop:
                continue
            conns[c.id] = w.add_connection(c.topic, retype.get(c.topic, c.msgtype),
                                           typestore=store)
        for c, stamp, raw in reader.messages():
            if c.id not in conns:
                continue
            if skip.get(c.topic, 0) > 0:
                skip[c.topic] -= 1
                continue
            if c.topic in retype:
                if conns[c.id] is not None:
                    msg = store.types['std_msgs/msg/Float64'](data=1.0)
                    w.write(conns[c.id], stamp, store.serialize_cdr(msg, 'std_msgs/msg/Float64'))
                    conns[c.id] = None  # once is enough to be wrong
                continue
            w.write(conns[c.id], stamp, raw)
    return dst


def test_a_graph_bag_replays_to_its_own_commands(graph_bag, tmp_path):
    proc, c = replay(graph_bag, tmp_path / 'same')
    assert proc.returncode == 0, proc.stderr
    assert 'configuration: the bag (as launched)' in proc.stdout
    assert 'commands: identical to the recorded ones within 1e-09' in proc.stdout, proc.stdout
    assert c['identical'] and c['max_abs_difference'] <= 1e-9
    assert c['steps_compared'] == c['steps'] > 1000  # the 3 s hold, the 6 s lift, 2 s settling
    assert all(ch['first_difference_t'] is None for ch in c['channels'].values())
    summary = json.loads((tmp_path / 'same' / 'summary.json').read_text())
    assert summary['position_error_from'] == 'ground_truth'
    assert summary['limit_violations'] == 0 and summary['safe_hold_steps'] == 0
    assert summary['estimation_rms_position_error_m'] < 0.002
    rows = (tmp_path / 'same' / 'timeseries.csv').read_text().splitlines()
    assert len(rows) == c['steps'] + 1
    assert sorted(p.name for p in (tmp_path / 'same' / 'plots').glob('*.png')) == [
        'commands.png', 'pose.png', 'tracking_error.png']


def test_other_gains_give_other_commands_and_say_from_when(graph_bag, tmp_path):
    proc, c = replay(graph_bag, tmp_path / 'kp', '--set', 'control.kp=4.0',
                     '--set', 'estimator_node:twist_cutoff=5.0')
    assert proc.returncode == 0, proc.stderr
    assert not c['identical']
    assert 'commands: differ from the recorded ones from t = ' in proc.stdout
    thrust = c['channels']['thrust:t5']
    assert thrust['max_abs_difference'] > 0.01
    # The first differing stamp, from the mission start: in the 3 s hold before it.
    assert -3.1 < thrust['first_difference_t'] < 0.0
    assert c['first_difference_t'] == min(ch['first_difference_t'] for ch in c['channels'].values()
                                          if ch['first_difference_t'] is not None)
    summary = json.loads((tmp_path / 'kp' / 'summary.json').read_text())
    assert summary['set'] == ['control.kp=4.0', 'estimator_node:twist_cutoff=5.0']


def test_a_bag_without_ground_truth_replays_on_the_estimate(graph_bag, tmp_path):
    """A pool bag has no ground truth: the replay still runs, and the plots and the summary
    show the reference against the estimate."""
    bag = copy_bag(graph_bag, tmp_path / 'pool_bag',
                   drop=('/hct_rov/ground_truth', '/hct_rov/ground_truth/actuators'))
    proc, c = replay(bag, tmp_path / 'pool')
    assert proc.returncode == 0, proc.stderr
    assert c['identical']
    summary = json.loads((tmp_path / 'pool' / 'summary.json').read_text())
    assert summary['position_error_from'] == 'the estimate (the bag has no ground_truth)'
    assert 'estimation_rms_position_error_m' not in summary
    header = (tmp_path / 'pool' / 'timeseries.csv').read_text().splitlines()[0].split(',')
    assert 'est_x' in header and 'true_x' not in header
    assert (tmp_path / 'pool' / 'plots' / 'pose.png').is_file()


def test_a_bag_that_starts_without_the_reference_says_so(graph_bag, tmp_path):
    """The recorder heard trajectory_node late (seen in CI: 3.3 s): the core holds
    safe until the bag's first reference, and the replay says so rather than only differ."""
    bag = copy_bag(graph_bag, tmp_path / 'late', drop_first={'/hct_rov/reference': 50})
    proc, c = replay(bag, tmp_path / 'out')
    assert proc.returncode == 0, proc.stderr
    # From the first step: t = -3.0, or -2.99 when the graph stepped once without its first
    # answers (the bag then starts one step later).
    assert not c['identical'] and -3.0 <= c['first_difference_t'] <= -2.99
    assert 'the bag has no reference for its first 50 control steps' in proc.stdout, proc.stdout
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['steps_without_reference'] == 50 and summary['safe_hold_steps'] >= 50


@pytest.mark.parametrize('change, message', [
    ({'drop': ('/hct_rov/winches/encoders',)},
     'no messages on /hct_rov/winches/encoders; the replay needs them'),
    ({'retype': {'/hct_rov/reference': 'std_msgs/msg/Float64'}},
     '/hct_rov/reference: recorded as std_msgs/msg/Float64, the replay needs '
     'hct_rov_msgs/msg/TrajectorySetpoint'),
])
def test_a_bag_without_what_the_replay_needs_is_refused_by_topic(graph_bag, tmp_path, change,
                                                                 message):
    bag = copy_bag(graph_bag, tmp_path / 'bad', **change)
    proc, _ = replay(bag, tmp_path / 'out')
    assert proc.returncode == 2
    assert message in proc.stderr, proc.stderr
    assert not (tmp_path / 'out' / 'comparison.json').exists()


def test_a_bag_of_another_configuration_is_refused_by_name(graph_bag, tmp_path):
    """Replayed with a configuration whose cables are named otherwise, nothing would match:
    the replay names the topic and both sets of names, and writes nothing."""
    config = REPO / 'config' / 'lirmm_pool.yaml'
    text = config.read_text()
    assert 'names: [cable1, cable2, cable3, cable4]' in text
    other = tmp_path / 'other.yaml'
    other.write_text(text.replace('names: [cable1, cable2, cable3, cable4]',
                                  'names: [w1, w2, w3, w4]', 1))
    proc, _ = replay(graph_bag, tmp_path / 'out', '--config', str(other))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "winches/encoders: the bag's cables are ['cable1', 'cable2', 'cable3', 'cable4'], " \
           "the configuration's ['w1', 'w2', 'w3', 'w4']" in proc.stderr, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert not (tmp_path / 'out' / 'comparison.json').exists()


def test_bad_replay_arguments_are_refused_by_name(graph_bag, tmp_path):
    for args, message in ((['--set', 'kp'], '--set: expected [NODE:]KEY=VALUE'),
                          (['--set', 'pilot:control.kp=4'], "unknown node 'pilot'"),
                          (['--set', 'control.kp=fast'], 'control.kp: expected a scalar or 6 '
                                                         'finite gains in [0, 2500]')):
        proc, _ = replay(graph_bag, tmp_path / 'x', *args)
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr)
    proc, _ = replay(tmp_path / 'nothing', tmp_path / 'y')
    assert proc.returncode == 2 and 'argument BAG:' in proc.stderr and \
        'nothing: no such directory' in proc.stderr, proc.stderr
    (tmp_path / 'empty').mkdir()
    proc, _ = replay(tmp_path / 'empty', tmp_path / 'y')
    assert proc.returncode == 2 and 'is not a rosbag2 bag directory' in proc.stderr, proc.stderr


def test_a_parameter_change_the_bag_recorded_is_replayed_at_its_stamp(graph_bag, tmp_path):
    """`ros2 param set` at the pool shows in the bag as a /parameter_events message; the replay
    applies it when it came. Recorded before the first step, it gives what --set gives."""
    import numpy as np

    store = typestore()
    with Reader(graph_bag) as reader:
        first = min(stamp for c, stamp, _ in reader.messages()
                    if c.topic == '/hct_rov/allocation')
    T = store.types
    value = T['rcl_interfaces/msg/ParameterValue'](
        type=8, bool_value=False, integer_value=0, double_value=0.0, string_value='',
        byte_array_value=np.array([], dtype=np.uint8), bool_array_value=np.array([], dtype=bool),
        integer_array_value=np.array([], dtype=np.int64), double_array_value=np.full(6, 4.0),
        string_array_value=[])
    builtin = T['builtin_interfaces/msg/Time']
    event = T['rcl_interfaces/msg/ParameterEvent'](
        stamp=builtin(sec=0, nanosec=0), node='/hct_rov/allocator_node', new_parameters=[],
        changed_parameters=[T['rcl_interfaces/msg/Parameter'](name='control.kp', value=value)],
        deleted_parameters=[])
    bag = tmp_path / 'changed'
    with Reader(graph_bag) as reader, Writer(bag, version=9,
                                             storage_plugin=StoragePlugin.MCAP) as w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=store)
                 for c in reader.connections if c.topic != '/parameter_events'}
        events = w.add_connection('/parameter_events', 'rcl_interfaces/msg/ParameterEvent',
                                  typestore=store)
        w.write(events, first - 1, store.serialize_cdr(event, 'rcl_interfaces/msg/ParameterEvent'))
        for c, stamp, raw in reader.messages():
            if c.id in conns:
                w.write(conns[c.id], stamp, raw)
    proc, recorded = replay(bag, tmp_path / 'event')
    assert proc.returncode == 0, proc.stderr
    proc, by_set = replay(graph_bag, tmp_path / 'set', '--set', 'control.kp=4.0')
    assert proc.returncode == 0, proc.stderr
    assert not recorded['identical']
    assert recorded['channels'] == by_set['channels']
    summary = json.loads((tmp_path / 'event' / 'summary.json').read_text())
    assert summary['events'][0]['parameters'] == {'control.kp': [4.0] * 6}

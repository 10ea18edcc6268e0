"""`hct-rov bench graph`: the floor and the suite measured in one run; the report's schema and
what the chain must do (no speed asserted: the figures are the benchmark's to print)."""

from __future__ import annotations

import json

import pytest

from hct_rov_control.benchmarks.graph import format_table as graph_table
from hct_rov_control.nodes.bench_floor import filled
from hct_rov_control.nodes.bench_probe import CHAIN, stamps_of

from conftest import hct_rov


def test_bench_graph_json_schema_and_chain(ros_env):
    proc = hct_rov('bench', 'graph', '--duration', '2', '--json', '--callbacks', env=ros_env,
                   timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    assert len(report['load']) == 3
    floor = report['floor']
    assert {'p50', 'p99', 'max'} <= set(floor['end_to_end_ms'])
    assert floor['end_to_end_ms']['count'] > 100  # 100 Hz for 2 s, both hops
    assert {'total', 'publisher', 'relay'} <= set(floor['cpu_percent'])
    same = report['floor_same_counts']
    # The suite's per-cycle messages: the ones somebody hears (the ground truth, the allocation
    # and the commanded wrench have no listener here; the reference at 50 Hz, and at the rate
    # in the container), and the nodes' subscriptions.
    assert same['messages_per_cycle']['published'] == pytest.approx(9.6)
    assert report['floor_same_counts_composed']['messages_per_cycle']['published'] == \
        pytest.approx(10.1)
    assert same['messages_per_cycle']['received'] == 17
    assert set(same['cpu_percent']) == {'total', 'mock_hardware', 'estimator', 'allocator',
                                        'trajectory'}
    for key, processes in (('suite', {'mock_hardware_node', 'estimator_node', 'allocator_node',
                                      'trajectory_node'}),
                           ('suite_composed', {'mock_hardware_node', 'control_container'}),
                           ('suite_timer', {'mock_hardware_node', 'estimator_node',
                                            'allocator_node', 'trajectory_node'})):
        suite = report[key]
        assert set(suite['cpu_percent']) == {'total', *processes}, key
        assert all(v > 0.0 for v in suite['cpu_percent'].values()), key
        assert {'p50', 'p99', 'max'} <= set(suite['end_to_end_ms']), key
        # Every command answers a sensor sample the probe saw.
        assert suite['end_to_end_ms']['count'] >= 0.5 * 2 * 100, key
        assert suite['end_to_end_ms']['p50'] > 0.0, key
        assert {'winches/encoders', 'odom', 'thrusters/command'} <= set(suite['rate_hz']), key
        assert suite['failed_actuators'] == [], key
        assert suite['probe_cpu_percent'] > 0.0, key
    assert same['probe_cpu_percent'] > 0.0
    # --callbacks: each event-driven process's callbacks, counted and timed.
    for key, names in (('suite', ('mock_hardware_node', 'estimator_node', 'allocator_node',
                                  'trajectory_node')),
                       ('suite_composed', ('mock_hardware_node', 'control_container'))):
        timed = report[key]['callbacks']
        assert set(timed) == set(names), key
        for data in timed.values():
            assert data['process_cpu_s'] > sum(cpu for _n, cpu in data['callbacks'].values())
        calls, cpu = timed['allocator_node' if key == 'suite' else 'control_container'][
            'callbacks']['allocator_node: sub odom']
        assert calls > 200 and cpu > 0.0, key  # a step on each estimate, 100 Hz
        assert timed['mock_hardware_node']['callbacks'][
            'mock_hardware_node: timer _tick (0.01 s)'][0] > 200, key
    assert '| allocator_node | allocator_node: sub odom |' in graph_table(report)
    for name in ('end_to_end_p50', 'end_to_end_p99', 'cpu_total',
                 'cpu_total_vs_same_counts_floor', 'rate_achieved'):
        assert name in report['ratios'] and name in report['ratios']['composed']


@pytest.mark.parametrize('frame_id', ['', 'w', 'wo', 'wor', 'world', 'hct_rov/base_link'])
@pytest.mark.parametrize('topic', list(CHAIN))
def test_probe_reads_the_stamps_deserialization_gives(topic, frame_id):
    """The probe's stamps from the CDR bytes are the deserialized message's, whatever the
    frame_id's length (which moves `sample_stamp` and its alignment)."""
    from rclpy.serialization import serialize_message

    msg = filled(topic)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_766_000_000, 123_456_789
    msg.header.frame_id = frame_id
    expected = [1_766_000_000_123_456_789]
    if topic.endswith('/command'):
        msg.sample_stamp.sec, msg.sample_stamp.nanosec = 1_765_999_999, 987_654_321
        expected.append(1_765_999_999_987_654_321)
    assert stamps_of(serialize_message(msg), topic.endswith('/command')) == expected


def test_probe_refuses_what_is_not_little_endian_cdr():
    with pytest.raises(ValueError, match='not little-endian CDR'):
        stamps_of(b'\x00\x00\x00\x00' + bytes(12), False)

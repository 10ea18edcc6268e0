"""`hct-rov bench graph`: the floor and the suite measured in one run; the report's schema and
what the chain must do (no speed asserted: the figures are the benchmark's to print)."""

from __future__ import annotations

import json

import pytest

from hct_rov_control.benchmarks.graph import format_table as graph_table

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

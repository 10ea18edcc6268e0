"""One set of parameters: the nodes' own declarations, tabled, documented and enforced.

A misspelt key is refused by name, with the nearest known one, wherever a parameters file is
read: offline, by the CLI, and by every node at start (rclpy alone would ignore it)."""

import subprocess
import sys
from pathlib import Path

import pytest

from hct_rov_control import parameter_schema
from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import model_from_parameters, read_parameters_file

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'lirmm_pool.yaml'


def misspelt(tmp_path: Path, old: str = 'kp: [', new: str = 'kpp: [') -> Path:
    text = CONFIG.read_text()
    assert old in text
    path = tmp_path / 'misspelt.yaml'
    path.write_text(text.replace(old, new, 1))
    return path


def test_the_committed_table_and_page_are_what_the_nodes_declare(ros_env):
    """`hct-rov parameters` builds the five nodes on the shipped file and compares what they
    declare with hct_rov_control/parameters.json and docs/parameters.md (exit 1 on a
    difference: a parameter added, renamed or redescribed on one side only)."""
    proc = subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', 'parameters'],
                          cwd=REPO, env=ros_env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'up to date' in proc.stdout


def test_every_key_of_the_shipped_file_is_a_parameter():
    params = read_parameters_file(CONFIG)
    assert all(parameter_schema.is_known(k) for k in params)
    nodes = parameter_schema.declared()
    assert nodes['control.kp'] == ('allocator_node',)
    assert set(nodes['cables.anchors']) >= {'allocator_node', 'estimator_node',
                                            'trajectory_node', 'mock_hardware_node'}
    assert nodes['esc.force_N'] == (parameter_schema.DRIVER,)


def test_a_misspelt_key_is_refused_with_the_nearest_one(tmp_path):
    with pytest.raises(ModelError) as caught:
        read_parameters_file(misspelt(tmp_path))
    text = str(caught.value)
    assert text.startswith('control.kpp: unknown parameter; did you mean control.kp?')
    assert 'misspelt.yaml' in text


def test_a_node_block_takes_only_that_nodes_parameters(tmp_path):
    path = tmp_path / 'blocks.yaml'
    path.write_text(CONFIG.read_text() + '\ntrajectory_node:\n  ros__parameters:\n'
                    '    control:\n      kp: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n')
    with pytest.raises(ModelError, match='control.kp: not a parameter of trajectory_node '
                                         r'\(it is one of allocator_node\)'):
        read_parameters_file(path)
    path.write_text(CONFIG.read_text() + '\nallocator_node:\n  ros__parameters:\n'
                    '    control:\n      kp: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n')
    assert read_parameters_file(path, 'allocator_node')['control.kp'] == [1.0] * 6


def test_numbers_are_read_as_users_write_them(tmp_path):
    path = misspelt(tmp_path, 'tension_max: 1000.0', 'tension_max: 1e3')
    assert model_from_parameters(read_parameters_file(path)).cables.tension_max[0] == 1000.0


@pytest.mark.parametrize('command', [
    ['scenario', '--offline', '--mode', 'hct', '--payload', '250', '--out'],
    ['launch', '--record']])
def test_the_cli_refuses_a_misspelt_key_with_exit_2(ros_env, tmp_path, command):
    """Before anything flies or starts."""
    proc = subprocess.run(
        [sys.executable, '-m', 'hct_rov_control.cli', *command, str(tmp_path / 'out'),
         '--config', str(misspelt(tmp_path))],
        cwd=REPO, env=ros_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'control.kpp: unknown parameter; did you mean control.kp?' in proc.stderr
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('how', ['file', 'argument'])
def test_a_node_refuses_a_misspelt_key_at_start(processes, tmp_path, how):
    """rclpy ignores a parameter nobody declares; the node refuses it, exit 2, no traceback."""
    args = ['--params-file', str(misspelt(tmp_path))] if how == 'file' else \
        ['--params-file', str(CONFIG), '-p', 'control.kpp:=1.0']
    proc = processes.python('-m', 'hct_rov_control.nodes.allocator_node', '--ros-args', *args)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert 'configuration error: control.kpp: unknown parameter; did you mean control.kp?' \
        in err + out
    assert 'Traceback' not in err


@pytest.mark.parametrize('item, said', [
    ('control.kpp=4.0', 'unknown parameter; did you mean control.kp?'),
    ('estimator_node:control.kp=4.0', 'not a parameter of estimator_node'),
])
def test_a_replays_set_takes_only_parameters(item, said):
    from hct_rov_sim.replay import parse_sets

    with pytest.raises(ModelError, match=said):
        parse_sets([item])
    assert parse_sets(['allocator_node:control.kp=4.0']) == {'allocator_node':
                                                            {'control.kp': 4.0}}


def test_a_value_outside_a_declared_range_is_refused_by_rclpy_at_start(processes):
    """The monitor's settings carry their range in the descriptor (docs/parameters.md's
    range column; `ros2 param describe` shows it): rclpy itself refuses 100 s of take-up."""
    proc = processes.python('-m', 'hct_rov_control.nodes.allocator_node', '--ros-args',
                            '--params-file', str(CONFIG), '-p', 'health.take_up_time:=100.0')
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert 'configuration error' in err + out and 'health.take_up_time' in err + out
    assert 'Traceback' not in err


def test_every_scalar_number_of_the_nodes_has_a_range_that_holds_its_value():
    """What `ros2 param describe` shows for each node, built on the shipped file: every
    double and integer has a range, and the shipped value lies in it.
    A number declared without one does not start (nodes.common.declare)."""
    from hct_rov_control.nodes.parameter_table import declared

    numbers = {(node, name): row for node, rows in declared(CONFIG).items()
               for name, row in rows.items() if row['type'] in ('double', 'integer')}
    assert len(numbers) > 100
    without = sorted(f'{node}: {name}' for (node, name), row in numbers.items()
                     if row['range'] is None)
    assert without == []
    outside = sorted(f'{node}: {name} = {row["value"]} not in {row["range"]}'
                     for (node, name), row in numbers.items()
                     if not row['range'][0] <= row['value'] <= row['range'][1])
    assert outside == []


def test_a_number_declared_without_a_range_is_refused(ros_env):
    """The rule that keeps the table complete: a new numeric parameter cannot ship without
    its range."""
    import rclpy
    from rclpy.node import Node

    from hct_rov_control.nodes.common import declare

    rclpy.init(args=[])
    try:
        node = Node('range_check')
        try:
            with pytest.raises(ModelError, match='no_such_gain: a number declared without a '
                                                 'range'):
                declare(node, 'no_such_gain', 1.0, 'A gain nobody ranged.')
            assert declare(node, 'rate', 100.0, 'Rate [Hz].') == 100.0
            assert node.describe_parameter('rate').floating_point_range[0].to_value == 2000.0
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _offline_readers():
    """Every core settings parser, as the offline edges (the YAML file, `--set`) call it."""
    from hct_rov_control.controller import ControllerSettings
    from hct_rov_control.state import StateSettings
    from hct_rov_control.trajectory import Limits
    from hct_rov_sim.actuators import ThrusterSettings, WinchSettings
    from hct_rov_sim.closed_loop import ScenarioSettings
    from hct_rov_sim.plant import Environment
    from hct_rov_sim.sensors import NoiseSettings

    model = model_from_parameters(read_parameters_file(CONFIG))
    return {'ControllerSettings': lambda p: ControllerSettings.from_parameters(model, p),
            'StateSettings': StateSettings.from_parameters, 'Limits': Limits.from_parameters,
            'ThrusterSettings': ThrusterSettings.from_parameters,
            'WinchSettings': WinchSettings.from_parameters,
            'ScenarioSettings': ScenarioSettings.from_parameters,
            'Environment': Environment.from_parameters, 'NoiseSettings': NoiseSettings.from_parameters}


def test_the_core_checks_and_the_declared_ranges_have_the_same_high_end():
    """One table of bounds (`parameter_ranges`): for every ranged number a core parser reads,
    the high end is accepted and anything above it refused by name, offline as by rclpy. A
    bound changed on one side only fails here."""
    from hct_rov_control.parameter_ranges import RANGES

    readers = _offline_readers()
    checked: list[str] = []
    problems: list[str] = []
    for name, (_, high) in RANGES.items():
        for what, read in readers.items():
            try:
                read({name: 'not a number'})
            except ModelError as exc:
                if exc.parameter != name:
                    continue
            else:
                continue  # this parser does not read it
            value = int(high) if isinstance(high, int) else float(high)
            above = value + 1 if isinstance(value, int) else value * 1.01 + 1e-9
            try:
                read({name: value})
            except ModelError as exc:
                problems.append(f'{what} refuses {name} = {value}, its declared high end: {exc}')
                continue
            try:
                read({name: above})
            except ModelError as exc:
                if exc.parameter != name:
                    problems.append(f'{what}: {name} = {above} refused as {exc.parameter}')
            else:
                problems.append(f'{what} takes {name} = {above:g}, above its declared {value:g}')
            checked.append(name)
    assert problems == [], "\n".join(problems)
    # The monitor's, the supervisor's, the gains', the estimator's, the planner's and the
    # plant's numbers at least.
    assert len(set(checked)) > 60, sorted(set(checked))

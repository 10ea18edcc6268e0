"""The shipped views (config/hct_rov.rviz, config/foxglove_layout.json) name what the suite
publishes: every topic a display, tool or panel reads is one a node of the suite publishes
(or, for the goal tool, subscribes to), with the message type the display reads, and every
plotted field is a field of that message."""

from __future__ import annotations

import importlib
import json
import re

import pytest
import yaml

from hct_rov_control.model import load_model

from conftest import REPO

NAMESPACE = '/hct_rov'
#: RViz display class -> the message type it reads
DISPLAY_TYPES = {'rviz_default_plugins/RobotModel': 'String',
                 'rviz_default_plugins/MarkerArray': 'MarkerArray',
                 'rviz_default_plugins/Path': 'Path',
                 'rviz_default_plugins/Odometry': 'Odometry',
                 'rviz_default_plugins/SetGoal': 'PoseStamped'}
_PUBLISHER = re.compile(r"create_publisher\((\w+), '([^']+)'")
_MODULES = {'String': 'std_msgs.msg', 'MarkerArray': 'visualization_msgs.msg',
            'Path': 'nav_msgs.msg', 'Odometry': 'nav_msgs.msg', 'JointState': 'sensor_msgs.msg',
            'TrajectorySetpoint': 'hct_rov_msgs.msg', 'DiagnosticArray': 'diagnostic_msgs.msg'}


def published() -> dict[str, str]:
    """Every topic (absolute, in the namespace) a node of the suite publishes: its type."""
    out = {}
    for path in [*(REPO / 'hct_rov_control' / 'nodes').glob('*.py'),
                 REPO / 'hct_rov_sim' / 'mock_hardware_node.py']:
        for kind, topic in _PUBLISHER.findall(path.read_text()):
            out[topic if topic.startswith('/') else f'{NAMESPACE}/{topic}'] = kind
    return out


def _topics(node, found=None) -> list[tuple[str, str]]:
    """(class, topic) of every display and tool of an RViz config."""
    found = [] if found is None else found
    if isinstance(node, dict):
        topic = node.get('Topic', node.get('Description Topic'))
        if 'Class' in node and isinstance(topic, dict):
            found.append((node['Class'], topic['Value']))
        for value in node.values():
            _topics(value, found)
    elif isinstance(node, list):
        for value in node:
            _topics(value, found)
    return found


def test_the_rviz_config_shows_what_the_suite_publishes():
    config = yaml.safe_load((REPO / 'config' / 'hct_rov.rviz').read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == load_model().frame_id
    topics, kinds = _topics(manager), published()
    assert {cls for cls, _ in topics} == set(DISPLAY_TYPES)
    for cls, topic in topics:
        if cls == 'rviz_default_plugins/SetGoal':  # a tool: trajectory_node listens
            assert topic == '/goal_pose'
            assert "'/goal_pose'" in (REPO / 'hct_rov_control' / 'nodes' /
                                      'trajectory_node.py').read_text()
            continue
        assert kinds.get(topic) == DISPLAY_TYPES[cls], (cls, topic, kinds.get(topic))
    latched = {t for c, t in topics if c.endswith(('RobotModel', 'Path'))}
    for display in manager['Displays']:
        topic = display.get('Topic', display.get('Description Topic'))
        if isinstance(topic, dict) and topic['Value'] in latched:
            assert topic['Durability Policy'] == 'Transient Local', display['Name']


def _field_type(kind: str, path: str):
    """Walk `path` (e.g. pose.position.z, effort[3]) through the message class `kind`."""
    cls = getattr(importlib.import_module(_MODULES[kind]), kind)
    for part in path.split('.'):
        name = part.split('[')[0]
        fields = cls.get_fields_and_field_types()
        assert name in fields, (kind, path, sorted(fields))
        field = fields[name]
        if '/' in field:
            package, _, message = field.partition('/')
            cls = getattr(importlib.import_module(f'{package}.msg'), message)
        else:
            cls = None
    return cls


@pytest.mark.parametrize('panel', ['Plot!tensions', 'Plot!thrusts', 'Plot!tracking'])
def test_the_foxglove_layout_plots_fields_the_suite_publishes(panel):
    layout = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())
    kinds = published()
    paths = layout['configById'][panel]['paths']
    assert paths
    for entry in paths:
        topic, _, field = entry['value'].partition('.')
        assert topic in kinds, topic
        _field_type(kinds[topic], field)


def test_the_foxglove_layout_shows_the_scene_and_the_diagnostics():
    layout = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())
    scene = layout['configById']['3D!hctrov']
    assert scene['followTf'] == load_model().frame_id
    kinds = published()
    assert all(topic in kinds for topic in scene['topics'])
    assert layout['configById']['DiagnosticSummary!hctrov']['topicToRender'] == '/diagnostics'
    assert kinds['/diagnostics'] == 'DiagnosticArray'
    shown = json.dumps(layout['layout'])
    assert all(panel in shown for panel in layout['configById'])

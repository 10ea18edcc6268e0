"""The package stays a normal ament_python package and its core stays free of rclpy."""

from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET

from conftest import REPO

CORE_PACKAGES = ('hct_rov_control', 'hct_rov_sim')


def core_modules() -> list[str]:
    mods = []
    for pkg in CORE_PACKAGES:
        for path in sorted((REPO / pkg).rglob('*.py')):
            rel = path.relative_to(REPO).with_suffix('')
            if 'nodes' in rel.parts or rel.name == 'cli' or rel.name.endswith('_node'):
                continue
            mods.append('.'.join(rel.parts).removesuffix('.__init__'))
    return mods


def test_core_modules_import_no_rclpy():
    mods = core_modules()
    assert 'hct_rov_control.kinematics' in mods
    code = ('import sys\n' + ''.join(f'import {m}\n' for m in mods)
            + 'bad = sorted(k for k in sys.modules if k.split(".")[0] in '
              '("rclpy", "rosidl_runtime_py", "launch_ros"))\n'
              'print(",".join(bad))\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ''


def test_no_core_source_mentions_rclpy():
    for pkg in CORE_PACKAGES:
        for path in (REPO / pkg).rglob('*.py'):
            rel = path.relative_to(REPO)
            if 'nodes' in rel.parts or path.stem.endswith('_node'):
                continue
            tree = ast.parse(path.read_text())
            for node in ast.walk(tree):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                        else [node.module or '']
                    assert not any(n.split('.')[0] == 'rclpy' for n in names), rel


def test_package_xml_is_ament_python_named_hct_rov():
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.findtext('name') == 'hct_rov'
    assert root.find('export/build_type').text == 'ament_python'
    assert (REPO / 'resource' / 'hct_rov').is_file()
    assert 'script_dir=$base/lib/hct_rov' in (REPO / 'setup.cfg').read_text()


def test_msg_defs_is_an_interface_package_listing_every_file():
    root = ET.parse(REPO / 'msg_defs' / 'package.xml').getroot()
    assert root.findtext('name') == 'hct_rov_msgs'
    assert root.findtext('member_of_group') == 'rosidl_interface_packages'
    cmake = (REPO / 'msg_defs' / 'CMakeLists.txt').read_text()
    files = sorted(p.relative_to(REPO / 'msg_defs').as_posix()
                   for p in (REPO / 'msg_defs').glob('*/*') if p.suffix in ('.msg', '.action'))
    for f in files:
        assert f'"{f}"' in cmake, f
    assert len(files) >= 5


def test_console_scripts_point_at_real_mains():
    import importlib

    from importlib.metadata import entry_points
    scripts = {ep.name: ep.value for ep in entry_points(group='console_scripts')
               if ep.value.startswith(CORE_PACKAGES)}
    assert scripts['hct-rov'] == 'hct_rov_control.cli:main'
    for name, target in scripts.items():
        module, func = target.split(':')
        assert callable(getattr(importlib.import_module(module), func)), name


#: tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy: what RViz, Foxglove and ros2 topic check.
JAZZY_TFMESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def test_tf2_msgs_is_jazzys_tfmessage():
    """The TFMessage the suite publishes /tf with is Jazzy's: a real install's, or the one the
    bootstrap builds from tools/tf2_msgs where the wheels have none (the same name and type
    hash, so real tools read it)."""
    import json
    from pathlib import Path

    import tf2_msgs

    # PREFIX/lib/pythonX.Y/site-packages/tf2_msgs: its interfaces are in PREFIX/share.
    prefix = Path(tf2_msgs.__file__).resolve().parents[4]
    description = prefix / 'share' / 'tf2_msgs' / 'msg' / 'TFMessage.json'
    hashes = json.loads(description.read_text())['type_hashes']
    assert {h['type_name']: h['hash_string'] for h in hashes}['tf2_msgs/msg/TFMessage'] == \
        JAZZY_TFMESSAGE_HASH

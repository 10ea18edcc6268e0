"""ruff over the packages, the tests and the launch file, with the rule set of ruff.toml; mypy
over the two packages, with mypy.ini."""

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = shutil.which('ruff', path=str(Path(sys.executable).parent))
    assert ruff, 'ruff is pinned in requirements.txt: bootstrap .venv again (./hct-rov test)'
    proc = subprocess.run([ruff, 'check', 'hct_rov_control', 'hct_rov_sim', 'test', 'launch',
                           'setup.py'], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def start_mypy() -> subprocess.Popen:
    """mypy over the packages, started at the lowest CPU priority (conftest starts it once the
    tests are collected: its 45 s of a core then fill what the ROS tests leave idle)."""
    return subprocess.Popen(['nice', '-n', '19', sys.executable, '-m', 'mypy', '--config-file',
                             'mypy.ini', '--cache-dir', str(REPO / '.cache' / 'mypy')],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_mypy_finds_nothing(request):
    """numpy's own types, the compiled cores typed Any by their stubs (_native.pyi), the ROS
    packages untyped: a signature or a call changed on one side only fails here."""
    from conftest import MYPY
    proc = request.config.stash.get(MYPY, None) or start_mypy()
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stdout[-4000:] + stderr[-2000:]
    assert 'Success: no issues found' in stdout

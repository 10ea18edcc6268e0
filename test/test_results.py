"""`hct-rov results`: each results file written by the command that measures it, with its
provenance, and nothing written for a command that fails."""

from __future__ import annotations

import subprocess
import sys

from hct_rov_sim import results

from conftest import REPO
from test_docs import PROVENANCE_FIELDS


def test_check_driver_on_the_mock_is_written_with_its_provenance(ros_env, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', 'results', '--only',
                           'check_driver', '--dir', str(tmp_path / 'results'), '--out',
                           str(tmp_path / 'out')], cwd=REPO, env=ros_env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    written = sorted(p.name for p in (tmp_path / 'results').iterdir())
    assert written == ['check_driver.md']
    text = (tmp_path / 'results' / 'check_driver.md').read_text()
    for field in PROVENANCE_FIELDS:
        assert field in text, field
    assert '- command: `hct-rov check-driver`' in text
    assert '| MODE_TENSION | pass |' in text and 'FAIL' not in text


def test_a_command_that_fails_writes_nothing(ros_env, tmp_path):
    said: list[str] = []
    job = results.Job('broken', ('check-mission', str(tmp_path / 'no_such_mission.yaml')))
    assert not results.run_job(job, tmp_path, tmp_path / 'out', 1, ros_env, said.append)
    assert list(tmp_path.glob('*.md')) == []
    assert 'broken: FAILED' in said[-1] and 'nothing written' in said[-1]


def test_every_results_file_has_a_job_that_writes_it():
    """The committed results are the command's: each file of docs/results/ is one job's."""
    produced = {f'{job.name}.md' for job in results.JOBS}
    committed = {p.name for p in (REPO / 'docs' / 'results').glob('*.md')}
    assert committed <= produced, committed - produced

"""`hct-rov` as a user runs it: JSON on stdout, one-line errors on stderr, no tracebacks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import REPO, hct_rov



def test_model_at_home_prints_four_lengths_of_about_3_06_m():
    proc = hct_rov('model', '--config', 'config/lirmm_pool.yaml', '--pose',
                   '1.6', '2.211', '1.0', '0', '0', '-0.322645', '--json')
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert len(report['cable_lengths']) == 4
    np.testing.assert_allclose(report['cable_lengths'], 3.06, atol=0.005)
    assert np.array(report['W_c']).shape == (6, 4)
    assert np.array(report['W_t']).shape == (6, 8)
    assert np.array(report['unit_vectors']).shape == (4, 3)
    np.testing.assert_allclose(np.linalg.norm(report['unit_vectors'], axis=1), 1.0)


def test_model_defaults_to_home_and_a_readable_table():
    proc = hct_rov('model')
    assert proc.returncode == 0, proc.stderr
    assert 'cable1' in proc.stdout and '3.0588' in proc.stdout


@pytest.mark.parametrize('args, message', [
    (['--pose', '1', '2', '3'], 'expected 6 argument'),
    (['--pose', '1', '2', 'nan', '0', '0', '0'], "not finite: 'nan'"),
    (['--config', 'does/not/exist.yaml'], 'argument --config: does/not/exist.yaml: no such file'),
])
def test_model_errors_are_one_line_without_traceback(args, message):
    proc = hct_rov('model', *args)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert 'Traceback' not in proc.stderr


SCENARIO = ['scenario', '--mode', 'hct', '--payload', '250', '--offline']


@pytest.mark.parametrize('args, message', [
    (['launch', '--duration', '0'], "argument --duration: expected a duration in (0, 86400] s"),
    (['launch', '--mission', 'missing.yaml'], 'argument --mission: missing.yaml: no such file'),
    (['launch', '--mission', 'config'], 'argument --mission: config: a directory, expected a '
                                        'file'),
    (['launch', '--record', 'README.md'], 'argument --record: README.md: a file'),
    (['bench', 'graph', '--duration', '1e308'], 'argument --duration: expected a duration'),
    (['check-driver', '--duration', '-1'], 'argument --duration: expected a duration'),
    ([*SCENARIO, '--out', 'README.md'], 'argument --out: README.md: a file, expected a '
                                        'directory to write into'),
    ([*SCENARIO, '--out', 'x', '--config', 'nope.yaml'], 'argument --config: nope.yaml: no '
                                                         'such file'),
    ([*SCENARIO, '--out', 'x', '--mission', 'nope.yaml'], 'argument --mission: nope.yaml: no '
                                                          'such file'),
    (['replay', 'no/such/bag', '--out', 'x'], 'argument BAG: no/such/bag: no such directory'),
    (['replay', 'README.md', '--out', 'x'], 'argument BAG: README.md: a file, expected a '
                                            'directory'),
    (['record', '--recover', 'no/such/bag', '--out', 'x'], 'argument --recover: no/such/bag: '
                                                           'no such directory'),
    (['demo', '--out', 'README.md'], 'argument --out: README.md: a file'),
    (['estimate', '--batch', 'nope.jsonl'], 'argument --batch: nope.jsonl: no such file'),
    (['urdf', '--out', 'config'], 'argument --out: config: a directory, expected a file'),
    (['urdf', '--out', 'no/such/dir/x.urdf'], 'argument --out: no/such/dir/x.urdf: no such '
                                              'directory'),
])
def test_a_bad_path_or_duration_is_refused_by_name_before_anything_runs(args, message):
    """A missing mission or config, a bag that is not there, `--out` on a file, a duration of
    0 or 1e308: exit 2 with the argument named on the last line, nothing started, no
    traceback."""
    proc = hct_rov(*args, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr.strip().splitlines()[-1], proc.stderr
    assert 'Traceback' not in proc.stderr and proc.stdout == ''


def test_bad_config_value_names_the_parameter(tmp_path):
    text = (REPO / 'config' / 'lirmm_pool.yaml').read_text().replace(
        'tension_max: 1000.0', 'tension_max: -3.0')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(text)
    proc = hct_rov('model', '--config', str(bad))
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith('hct-rov model: error: cables.tension_min: min 5.0 > max -3.0')
    assert 'Traceback' not in proc.stderr


def test_every_subcommand_has_a_working_help():
    """`hct-rov COMMAND --help` prints its usage and exits 0, for every command there is."""
    from hct_rov_control.cli import COMMANDS

    for name in COMMANDS:
        proc = hct_rov(name, '--help')
        assert proc.returncode == 0 and proc.stdout.startswith(f'usage: hct-rov {name}'), \
            (name, proc.stderr[-500:])
    assert 'usage: hct-rov goal [-h]' in hct_rov('goal', '--help').stdout

"""`hct-rov check-driver` against live drivers: the bundled mock and a small driver written from
the contract (docs/hardware.md) pass; a driver that breaks rules fails, one clear line per rule."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from hct_rov_control.contract import Check, Stream, stream_checks, table

from conftest import HELPERS, REPO


def check(processes, *driver: str) -> subprocess.CompletedProcess:
    processes.python(*driver)
    return subprocess.run([sys.executable, '-m', 'hct_rov_control.cli', 'check-driver',
                           '--duration', '1'], cwd=REPO, env=processes.env,
                          capture_output=True, text=True, timeout=120)


def verdicts(out: str) -> dict[str, str]:
    return {m.group(1).strip(): m.group(2) for m in
            re.finditer(r'^\| ([^|]+) \| (pass|FAIL|warn) \|', out, re.MULTILINE)}


def test_the_bundled_mock_passes_every_check(processes):
    proc = check(processes, '-m', 'hct_rov_sim.mock_hardware_node', '--ros-args',
                 '--params-file', str(REPO / 'config' / 'lirmm_pool.yaml'), '-r',
                 '__ns:=/hct_rov')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    found = verdicts(proc.stdout)
    assert set(found.values()) == {'pass'}, proc.stdout
    for name in ('MODE_TENSION', 'MODE_HOLD', 'MODE_SLACK', 'slack -> taut',
                 'watchdog: thrusters stop', 'watchdog: drums hold', 'start-up: drums held',
                 'winches/encoders: stamps', 'thrusters/state: names', 'pressure: type'):
        assert found[name] == 'pass', name
    assert re.search(r'all \d+ checks passed', proc.stdout)


def test_a_driver_written_from_the_contract_passes(processes):
    proc = check(processes, str(HELPERS / 'toy_driver.py'))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    found = verdicts(proc.stdout)
    assert 'FAIL' not in found.values(), proc.stdout
    assert found['imu: sample age'] == found['pressure: sample age'] == 'pass', proc.stdout


def _p10_ms(row: str) -> float:
    return float(re.search(r'p10 (-?\d+\.\d) ms', row).group(1))


@pytest.mark.parametrize('flags, failing, measured', [
    # Ahead: most samples arrive about 50 ms before their stamps.
    (('--clock-offset', '0.05'), 'winches/encoders: sample age', lambda row: _p10_ms(row) < -40),
    # Behind: even the freshest tenth are 50 ms old.
    (('--clock-offset', '-0.05'), 'winches/encoders: sample age', lambda row: _p10_ms(row) > 45),
    (('--no-pressure',), 'pressure: published', lambda row: '| no message | required |' in row),
    (('--take-nan',), 'NaN tension: that winch holds', lambda row: 'not finite' in row),
    (('--take-nan',), 'NaN force: that thruster stops', lambda row: 't1 at nan N' in row)])
def test_a_driver_off_the_clock_without_pressure_or_taking_nan_fails(processes, flags, failing,
                                                                     measured):
    """The sample age is judged both ways: a driver clock 50 ms ahead stamps its samples
    in the suite's future, one 50 ms behind ages them past the bound. The pressure, which the
    estimator fuses with the cables, is required. A NaN setpoint must hold that winch and stop
    that thruster, not be applied."""
    proc = check(processes, str(HELPERS / 'toy_driver.py'), *flags)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    found = verdicts(proc.stdout)
    assert found[failing] == 'FAIL', proc.stdout
    row = next(line for line in proc.stdout.splitlines() if line.startswith(f'| {failing} |'))
    assert measured(row), row
    # The clock and the missing topic break no mode: the commands are still executed.
    assert found['MODE_TENSION'] == found['MODE_HOLD'] == 'pass', proc.stdout


def test_a_driver_that_breaks_rules_fails_on_each_with_the_figure(processes):
    proc = check(processes, str(HELPERS / 'toy_driver.py'), '--unstamped', '--rate', '20',
                 '--no-watchdog', '--no-slack')
    assert proc.returncode == 1, proc.stdout + proc.stderr
    found = verdicts(proc.stdout)
    failed = {name for name, v in found.items() if v == 'FAIL'}
    assert {'winches/encoders: rate', 'winches/encoders: stamps', 'MODE_SLACK',
            'watchdog: thrusters stop'} <= failed, proc.stdout
    assert 'MODE_TENSION' not in failed and 'MODE_HOLD' not in failed
    assert re.search(r'\| winches/encoders: rate \| FAIL \| 2\d\.\d Hz \| >= 50 Hz \|',
                     proc.stdout), proc.stdout
    assert re.search(r'\| watchdog: thrusters stop \| FAIL \| stopped 1\.\d\d s after',
                     proc.stdout), proc.stdout
    assert re.search(r'\d+ of \d+ checks failed', proc.stdout)


@pytest.mark.parametrize('names, ok', [(('cable2', 'cable1'), True),
                                       (('winch1', 'winch2'), False)])
def test_stream_checks_take_names_in_any_order_and_refuse_others(names, ok):
    stream = Stream('winches/encoders')
    for k in range(1, 200):
        stream.add(0.01 * k + 0.002, 0.01 * k, names, [2])
    found = {c.name: c for c in stream_checks(stream, ['cable1', 'cable2'])}
    assert found['winches/encoders: names'].failed is not ok
    assert not found['winches/encoders: rate'].failed  # 100 Hz
    assert not found['winches/encoders: sample age'].failed  # 2 ms
    assert 'all' in table([Check('a', 'pass', '', '')])


def _ages_stream(age_of) -> Stream:
    """400 samples at 100 Hz; sample k arrives age_of(k) [s] after its stamp."""
    stream = Stream('winches/encoders')
    for k in range(1, 401):
        stream.add(0.01 * k + age_of(k), 0.01 * k, ['cable1'], [1])
    return stream


@pytest.mark.parametrize('what, age_of, fails', [
    ('on time', lambda k: 0.003, False),
    # The checking process stalls 150 ms once: the 15 samples sent meanwhile arrive together.
    ('a stall of the checker', lambda k: 0.003 + (0.01 * (215 - k) if 200 <= k < 215 else 0.0),
     False),
    ('a clock 80 ms behind', lambda k: 0.08, True),
    # Stamped in the future: the driver's clock runs 20 ms ahead of the suite's.
    ('a clock 20 ms ahead', lambda k: -0.02 + 0.001, True),
    ('a clock 5 ms ahead (within the sync bound)', lambda k: -0.005 + 0.001, False),
    # Sent ten at a time every 100 ms: ages 0 to 90 ms.
    ('bursts of ten', lambda k: 0.01 * (9 - (k - 1) % 10) + 0.001, True)])
def test_the_sample_age_is_judged_on_most_samples_not_on_a_stall(what, age_of, fails):
    found = {c.name: c for c in stream_checks(_ages_stream(age_of), ['cable1'])}
    age = found['winches/encoders: sample age']
    assert age.failed is fails, (what, age.measured)
    assert re.fullmatch(r'p10 -?\d+\.\d ms, p50 -?\d+\.\d ms, p90 -?\d+\.\d ms, '
                        r'p99 -?\d+\.\d ms', age.measured), age.measured

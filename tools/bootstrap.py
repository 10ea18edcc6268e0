#!/usr/bin/env python3
"""Create or refresh the repository's `.venv` (stdlib only; runs before any dependency exists).

Steps, each skipped when its stamp says it is up to date:

1. venv      create `.venv` with the interpreter running this script (CPython 3.10-3.13);
2. deps      pip-install the pinned `requirements.txt`;
3. cmake     rewrite the `/opt/python/cp3XX-cp3XX/...` paths that the ROS wheels' exported
             CMake files carry from their build machine, so CMake can consume them here;
4. msgs      build `msg_defs` (the `hct_rov_msgs` interfaces) with rosidl into the venv, and
             `tools/tf2_msgs` (TFMessage, as Jazzy defines it) where no tf2_msgs is installed;
5. package   editable install of `hct_rov` itself (console scripts in `.venv/bin`), which
             compiles its native core (`hct_rov_control/native`, pybind11) in place.

Nothing is written outside the repository except pip's download cache.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / '.venv'
BUILD = ROOT / 'build'
LOG_DIR = BUILD / 'bootstrap-logs'
SUPPORTED = ((3, 10), (3, 13))


class StepFailed(RuntimeError):
    """A bootstrap step failed; the message says which and why."""


def say(msg: str) -> None:
    print(f'[bootstrap] {msg}', flush=True)


def digest(*parts: Path | str) -> str:
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, Path):
            files = sorted(p for p in part.rglob('*') if p.is_file()) if part.is_dir() else [part]
            for f in files:
                h.update(str(f.relative_to(ROOT)).encode())
                h.update(f.read_bytes())
        else:
            h.update(part.encode())
    return h.hexdigest()


def stamp_path(name: str) -> Path:
    return VENV / f'.hct_rov-{name}.stamp'


def up_to_date(name: str, key: str) -> bool:
    p = stamp_path(name)
    return p.is_file() and p.read_text().strip() == key


def mark(name: str, key: str) -> None:
    stamp_path(name).write_text(key + '\n')


def run(step: str, cmd: list[str], env: dict[str, str] | None = None) -> None:
    """Run a command with its output in a log file; on failure show the log's tail."""
    LOG_DIR.mkdir(parents=True, exist_ok=True)
    log = LOG_DIR / f'{step}.log'
    # pip and cmake keep their scratch files inside the repository too.
    tmp = BUILD / 'tmp'
    tmp.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ if env is None else env, TMPDIR=str(tmp))
    with log.open('w') as out:
        out.write('$ ' + ' '.join(cmd) + '\n')
        out.flush()
        proc = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
    if proc.returncode != 0:
        tail = log.read_text().splitlines()[-25:]
        raise StepFailed(
            f'step "{step}" failed: `{" ".join(cmd[:4])} ...` exited with {proc.returncode}.\n'
            f'  last lines of {log.relative_to(ROOT)}:\n    ' + '\n    '.join(tail))


def venv_python() -> Path:
    return VENV / 'bin' / 'python'


def venv_query(code: str) -> str:
    # `_ROS_WHEELS_BOOTSTRAP_COMPLETE` stops the ROS wheels' .pth hook from re-exec'ing python.
    env = dict(os.environ, _ROS_WHEELS_BOOTSTRAP_COMPLETE='1')
    return subprocess.run([str(venv_python()), '-c', code], check=True, capture_output=True,
                          text=True, env=env).stdout.strip()


def step_venv() -> None:
    if venv_python().exists():
        # A venv made by another interpreter version is rebuilt, not patched.
        have = venv_query('import sys; print("%d.%d" % sys.version_info[:2])')
        want = '%d.%d' % sys.version_info[:2]
        if have == want:
            return
        say(f'.venv has Python {have}, this interpreter is {want}: recreating it')
        shutil.rmtree(VENV)
    say(f'creating .venv with {sys.executable} ({sys.version.split()[0]})')
    try:
        venv.EnvBuilder(with_pip=True, clear=True).create(VENV)
    except Exception as exc:  # noqa: BLE001 - reported with the step name
        raise StepFailed(f'step "venv" failed: cannot create {VENV}: {exc}. '
                         'On Debian/Ubuntu install python3-venv.') from exc


def step_deps() -> str:
    req = ROOT / 'requirements.txt'
    key = digest(req, sys.version)
    if up_to_date('deps', key):
        return key
    say('installing pinned dependencies (requirements.txt); first run takes about a minute')
    run('deps', [str(venv_python()), '-m', 'pip', 'install', '--disable-pip-version-check',
                 '-r', str(req)])
    mark('deps', key)
    return key


_WHEEL_PREFIX = re.compile(r'/opt/python/cp3\d+-cp3\d+')


def step_cmake_paths(deps_key: str) -> None:
    if up_to_date('cmake', deps_key):
        return
    site = venv_query('import sysconfig; print(sysconfig.get_paths()["purelib"])')
    py_include = venv_query('import sysconfig; print(sysconfig.get_paths()["include"])')
    if not Path(py_include, 'Python.h').is_file():
        raise StepFailed(f'step "cmake" failed: no Python.h in {py_include}; the interface '
                         'build needs the Python headers (Debian: python3-dev).')
    # Longest patterns first: site-packages, then the include dir, then the bare prefix.
    rules = [
        (re.compile(_WHEEL_PREFIX.pattern + r'/lib/python3\.\d+/site-packages'), site),
        (re.compile(_WHEEL_PREFIX.pattern + r'/include/python3\.\d+'), py_include),
        (_WHEEL_PREFIX, str(VENV)),
    ]
    changed = 0
    for top in (VENV / 'share', VENV / 'lib' / 'cmake'):
        for f in top.rglob('*') if top.is_dir() else ():
            if not f.is_file() or f.stat().st_size > 2_000_000:
                continue
            try:
                text = f.read_text()
            except (UnicodeDecodeError, OSError):
                continue
            if '/opt/python/cp3' not in text:
                continue
            for pattern, repl in rules:
                text = pattern.sub(lambda _m, r=repl: r, text)
            f.write_text(text)
            changed += 1
    say(f'rewrote build-machine paths in {changed} exported CMake/ament files')
    mark('cmake', deps_key)


def step_msgs(deps_key: str) -> None:
    build_interfaces('msgs', 'hct_rov_msgs', ROOT / 'msg_defs', deps_key)
    # The ROS wheels have no tf2_msgs: /tf needs TFMessage, built from a definition equal to
    # Jazzy's (the same type name and type hash, so real tools read it). A tf2_msgs that is
    # not ours (a real install's, on the Python path) is left alone.
    ours = up_to_date('tf2_msgs', digest(ROOT / 'tools' / 'tf2_msgs', deps_key))
    if ours or venv_query('import importlib.util; '
                          'print(importlib.util.find_spec("tf2_msgs") is None)') == 'True':
        build_interfaces('tf2_msgs', 'tf2_msgs', ROOT / 'tools' / 'tf2_msgs', deps_key)


def build_interfaces(step: str, name: str, source: Path, deps_key: str) -> None:
    """Build the rosidl package at `source` (its interfaces `name`) into the venv."""
    key = digest(source, deps_key)
    if up_to_date(step, key):
        return
    say(f'building {source.relative_to(ROOT)} ({name}) into .venv')
    if shutil.which('cmake') is None:
        raise StepFailed(f'step "{step}" failed: cmake is not on PATH (Debian: apt-get install '
                         'cmake).')
    build = BUILD / source.name
    shutil.rmtree(build, ignore_errors=True)
    gen = ['-G', 'Ninja'] if shutil.which('ninja') else []
    env = dict(os.environ, _ROS_WHEELS_BOOTSTRAP_COMPLETE='1',
               PATH=f'{VENV / "bin"}{os.pathsep}{os.environ.get("PATH", "")}',
               LD_LIBRARY_PATH=f'{VENV / "lib"}{os.pathsep}{os.environ.get("LD_LIBRARY_PATH", "")}',
               AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV))
    run(f'{step}-configure', ['cmake', '-S', str(source), '-B', str(build), *gen,
                              f'-DCMAKE_PREFIX_PATH={VENV}', f'-DCMAKE_INSTALL_PREFIX={VENV}',
                              f'-DPython3_EXECUTABLE={venv_python()}', '-DBUILD_TESTING=OFF',
                              '-DCMAKE_BUILD_TYPE=Release'], env=env)
    run(f'{step}-build', ['cmake', '--build', str(build), '--parallel', str(os.cpu_count() or 2)],
        env=env)
    run(f'{step}-install', ['cmake', '--install', str(build)], env=env)
    mark(step, key)


def step_package() -> None:
    key = digest(ROOT / 'setup.py', ROOT / 'setup.cfg', ROOT / 'package.xml',
                 ROOT / 'hct_rov_control' / 'native', ROOT / 'hct_rov_sim' / 'native',
                 sys.version)
    if up_to_date('package', key) and (VENV / 'bin' / 'hct-rov').exists():
        return
    say('installing hct_rov (editable) into .venv')
    run('package', [str(venv_python()), '-m', 'pip', 'install', '--disable-pip-version-check',
                    '--no-deps', '--no-build-isolation', '--use-pep517', '-e', str(ROOT)])
    mark('package', key)


def main() -> int:
    if not SUPPORTED[0] <= sys.version_info[:2] <= SUPPORTED[1]:
        print(f'[bootstrap] Python {sys.version.split()[0]} is not supported: the ROS Jazzy '
              'wheels exist for CPython 3.10-3.13.', file=sys.stderr)
        return 2
    t0 = time.monotonic()
    try:
        step_venv()
        deps_key = step_deps()
        step_cmake_paths(deps_key)
        step_msgs(deps_key)
        step_package()
    except StepFailed as exc:
        print(f'[bootstrap] {exc}', file=sys.stderr)
        return 1
    if time.monotonic() - t0 > 1.0:
        say(f'ready in {time.monotonic() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())

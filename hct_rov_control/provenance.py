"""Where a measured result comes from: the header every file of docs/results/ carries."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's word for it."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def commit() -> str:
    """The checkout's commit, with "+changes" when the work tree differs from it (outside
    docs/results, which the measurements themselves write)."""
    def git(*args: str) -> str:
        return subprocess.run(['git', '-C', str(REPO), *args], capture_output=True, text=True,
                              check=False).stdout.strip()
    head = git('rev-parse', '--short=12', 'HEAD') or 'unknown'
    changed = git('status', '--porcelain', '--untracked-files=no', '--', '.',
                  ':(exclude)docs/results')
    return head + ('+changes' if changed else '')


def header(command: str, load_before: list[float]) -> str:
    """A Markdown block: the commit, date, CPU model and cores, Python, the load average before
    and after, and the exact command."""
    after = list(os.getloadavg())
    when = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    return '\n'.join([
        f'- command: `{command}`',
        f'- commit: {commit()}',
        f'- date: {when}',
        f'- CPU: {cpu_model()}, {os.cpu_count()} cores',
        f'- Python: {sys.version.split()[0]}',
        f'- load average (1, 5, 15 min) before: {", ".join(f"{x:.2f}" for x in load_before)}; '
        f'after: {", ".join(f"{x:.2f}" for x in after)}',
    ]) + '\n'

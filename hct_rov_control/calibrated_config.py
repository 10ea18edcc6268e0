"""A parameters file with a calibration's values written in (no rclpy): the input's text, line
for line, but for the identified values, each with its standard deviation as a comment."""

from __future__ import annotations

import re
from collections.abc import Sequence

from hct_rov_control.calibration import PARAMETER_OF, Calibration
from hct_rov_control.exceptions import ModelError

#: How a value's standard deviation is written: (factor, unit) per parameter.
_SD_UNIT = {'cables.anchors': (1e3, 'mm'), 'cables.attachments': (1e3, 'mm'),
            'cables.encoder_offsets': (1e3, 'mm'), 'cables.load_cell_bias': (1.0, 'N'),
            'cables.load_cell_scale': (1e2, '%'), 'imu.heading_offset': (1e3, 'mrad')}
_DIGITS = {'cables.load_cell_bias': 3, 'cables.load_cell_scale': 6}


def with_calibration(text: str, calibration: Calibration, cable_names: Sequence[str],
                     source: str) -> str:
    """`text` (a parameters file) with every determined value of `calibration` written in;
    a value it did not determine keeps the input's (said in the comment).

    Raises:
        ModelError: the file has no `/**` block, or no section for a parameter (names it).
    """
    lines = text.splitlines()
    for attribute, name in PARAMETER_OF.items():
        determined = calibration.determined[attribute]
        if not determined.any():
            continue
        values = getattr(calibration, attribute).reshape(-1)
        sds = calibration.sd[attribute].reshape(-1)
        lines = _replace(lines, name, _value_lines(name, values, sds, determined, cable_names,
                                                   source))
    return '\n'.join(lines) + '\n'


def _value_lines(name: str, values, sds, determined, cable_names: Sequence[str],
                 source: str) -> list[str]:
    """`key: value` lines (the key unindented), the sds in comments."""
    key = name.rsplit('.', 1)[1]
    factor, unit = _SD_UNIT[name]
    digits = _DIGITS.get(name, 5)
    header = f'# calibrated from {source} (+- one standard deviation)'
    if len(determined) == 1:
        return [header, f'{key}: {values[0]:.{digits + 1}f}  # +- {factor * sds[0]:.2f} {unit}']
    per = len(values) // len(cable_names)
    rows = []
    pad = ' ' * (len(key) + 3)
    for i, cable in enumerate(cable_names):
        chunk = ', '.join(f'{v:.{digits}f}' for v in values[per * i:per * (i + 1)])
        end = ']' if i == len(cable_names) - 1 else ','
        said = ' '.join(f'{factor * sd:.2f}' for sd in sds[per * i:per * (i + 1)]) + f' {unit}' \
            if determined[i] else 'kept: not determined'
        lead = f'{key}: [' if i == 0 else pad
        rows.append(f'{lead}{chunk}{end}  # {cable}: +- {said}' if determined[i]
                    else f'{lead}{chunk}{end}  # {cable}: {said}')
    return [header] + rows


def _replace(lines: list[str], name: str, new: list[str]) -> list[str]:
    """Lines with `name` (section.key) of the `/**` block replaced by `new` (or added to the
    section's end)."""
    section, key = name.split('.')
    start = _block(lines)
    head = _child(lines, start, section)
    if head is None:
        raise ModelError(name, None, f'the parameters file has no {section}: section in its '
                         '/** block')
    indent = _indent(lines[head + 1]) if head + 1 < len(lines) else _indent(lines[head]) + 2
    end = head + 1
    while end < len(lines) and (not lines[end].strip() or _indent(lines[end]) >= indent):
        end += 1
    while end > head + 1 and not lines[end - 1].strip():
        end -= 1
    at = next((k for k in range(head + 1, end)
               if re.match(rf'^\s{{{indent}}}{re.escape(key)}\s*:', lines[k])), None)
    placed = [' ' * indent + line for line in new]
    if at is None:
        return lines[:end] + placed + lines[end:]
    last = _value_end(lines, at)
    return lines[:at] + placed + lines[last + 1:]


def _block(lines: list[str]) -> int:
    """The `ros__parameters:` line of the `/**` block."""
    for k, line in enumerate(lines):
        if re.match(r"^\s*['\"]?/\*\*['\"]?\s*:", line):
            for j in range(k + 1, len(lines)):
                if lines[j].strip().startswith('ros__parameters:'):
                    return j
    raise ModelError('/**', None, 'the parameters file has no /** block with ros__parameters')


def _child(lines: list[str], parent: int, key: str) -> int | None:
    """The line of `key:` directly under the line `parent`."""
    base = _indent(lines[parent])
    inner = None
    for k in range(parent + 1, len(lines)):
        line = lines[k]
        if not line.strip() or line.lstrip().startswith('#'):
            continue
        depth = _indent(line)
        if depth <= base:
            return None
        inner = depth if inner is None else inner
        if depth == inner and re.match(rf'^\s*{re.escape(key)}\s*:\s*(#.*)?$', line):
            return k
    return None


def _value_end(lines: list[str], at: int) -> int:
    """The last line of the value that starts on line `at` (a flow list may span lines)."""
    depth = 0
    for k in range(at, len(lines)):
        code = lines[k].split('#', 1)[0]
        if k == at:
            code = code.split(':', 1)[1]
        depth += code.count('[') - code.count(']')
        if depth <= 0:
            return k
    return len(lines) - 1


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(' '))

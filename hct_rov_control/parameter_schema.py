"""Which parameters exist, and which node declares each (no rclpy).

The nodes' own declarations are the schema: `parameters.json`, next to this module, is what
the five nodes declare when built on the shipped parameters file (`hct-rov parameters
--write`, hct_rov_control.nodes.parameter_table), and a test builds them again and compares.
To it come the keys a real driver reads from the same file (`esc.*`, hct_rov_control.esc).

rclpy ignores a parameter no node declares, from a file or from `-p`: a misspelt
`control.kpp` flew the mission on the default gains without a word. Every edge that reads a
parameters file refuses such a key by name, with the nearest known one: the offline loader
(`model.read_parameters_file`, hence `hct-rov scenario`, `launch`'s check), and every node at
start (`nodes.common.run`, exit 2).
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

from hct_rov_control.esc import PARAMETERS as DRIVER_PARAMETERS
from hct_rov_control.exceptions import ModelError

TABLE = Path(__file__).with_name('parameters.json')
#: Keys rclpy itself gives every node.
ROS_KEYS = ('use_sim_time', 'start_type_description_service', 'qos_overrides')
#: The node name the driver's keys are read by (not one of the suite's nodes).
DRIVER = 'driver'


@lru_cache(maxsize=1)
def declared() -> dict[str, tuple[str, ...]]:
    """{parameter: the nodes that read it}."""
    table = json.loads(TABLE.read_text())
    out = {name: tuple(nodes) for name, nodes in table.items()}
    out.update({name: (DRIVER,) for name in DRIVER_PARAMETERS})
    return out


def is_known(name: str, node: str | None = None) -> bool:
    """Whether `name` is a parameter of the suite (of `node`, when it is one of the suite's
    nodes); rclpy's own (`use_sim_time`, `qos_overrides.*`) always are."""
    if name in ROS_KEYS or name.split('.', 1)[0] in ROS_KEYS:
        return True
    nodes = declared().get(name)
    if nodes is None:
        return False
    return node is None or node not in node_names() or node in nodes


@lru_cache(maxsize=1)
def node_names() -> frozenset[str]:
    return frozenset(n for nodes in declared().values() for n in nodes if n != DRIVER)


def nearest(name: str, node: str | None = None) -> str | None:
    """The known parameter most like `name` (of `node` when given), or None."""
    pool = [k for k in declared() if is_known(k, node)]
    close = difflib.get_close_matches(name, pool, n=1, cutoff=0.6)
    return close[0] if close else None


def unknown_reason(name: str, node: str | None = None) -> str:
    """What the refusal of `name` says: unknown, and the nearest known key."""
    where = '' if node is None or node not in node_names() else f' of {node}'
    guess = nearest(name, node)
    hint = f'; did you mean {guess}?' if guess else ''
    if node in node_names() and name in declared():
        return (f'not a parameter{where} (it is one of {", ".join(declared()[name])})'
                f'{hint if guess != name else ""}')
    return f'unknown parameter{where}{hint}'


def check(params: Mapping[str, Any], node: str | None = None, where: str = '') -> None:
    """Refuse the first key of `params` that is not a parameter (of `node`).

    Raises:
        ModelError: naming the key, the nearest known one, and `where` it was found.
    """
    for name, value in params.items():
        if not is_known(name, node):
            raise ModelError(name, value, unknown_reason(name, node) +
                             (f' (in {where})' if where else ''))

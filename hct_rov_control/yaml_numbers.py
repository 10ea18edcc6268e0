"""YAML read as the users write numbers, and as rcl's parameter parser reads them.

PyYAML follows YAML 1.1, where a float needs a dot: `1e3` and `-8e-05` are strings there, so a
parameters file that rcl (`--params-file`) reads as 1000.0 would be refused here. This loader
adds YAML 1.2's exponent forms (`1e3`, `5E-2`, `-8e-05`) to the floats; everything else is
PyYAML's safe loading.
"""

from __future__ import annotations

import re
from typing import Any

import yaml


class NumberLoader(yaml.SafeLoader):
    """yaml.SafeLoader, with YAML 1.2's exponent floats."""


NumberLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


def load(text: str) -> Any:
    """One YAML document, numbers read as YAML 1.2 and rcl read them.

    Raises:
        yaml.YAMLError: as yaml.safe_load does.
    """
    return yaml.load(text, Loader=NumberLoader)  # noqa: S506 - a SafeLoader subclass

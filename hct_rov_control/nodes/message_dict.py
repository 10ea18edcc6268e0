"""ROS message <-> plain dict, via the rosidl Python API (rosidl_runtime_py is not on PyPI)."""

from __future__ import annotations

import array
from collections.abc import Mapping
from typing import Any

import numpy as np


def _is_message(value: Any) -> bool:
    return hasattr(type(value), 'get_fields_and_field_types')


def message_to_dict(msg: Any) -> dict[str, Any]:
    """Every field of `msg`, nested messages as dicts and arrays as lists."""
    out: dict[str, Any] = {}
    for name in type(msg).get_fields_and_field_types():
        out[name] = _plain(getattr(msg, name))
    return out


def _plain(value: Any) -> Any:
    if _is_message(value):
        return message_to_dict(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (array.array, np.ndarray)):
        return value.tolist()
    if isinstance(value, bytes):
        return list(value)
    return value


def set_message_fields(msg: Any, fields: Mapping[str, Any]) -> Any:
    """Fill `msg` from a (nested) dict of field values; unknown fields raise KeyError."""
    known = type(msg).get_fields_and_field_types()
    for name, value in fields.items():
        if name not in known:
            raise KeyError(f'{type(msg).__name__} has no field {name!r}')
        current = getattr(msg, name)
        if _is_message(current) and isinstance(value, Mapping):
            set_message_fields(current, value)
        elif isinstance(current, list) and value and isinstance(value[0], Mapping):
            item_type = _sequence_item_type(msg, name)
            setattr(msg, name, [set_message_fields(item_type(), v) for v in value])
        else:
            setattr(msg, name, value)
    return msg


def _sequence_item_type(msg: Any, name: str) -> type:
    # `_fields_and_field_types` names e.g. 'sequence<geometry_msgs/Pose>'.
    spec = type(msg).get_fields_and_field_types()[name]
    inner = spec[spec.index('<') + 1: spec.rindex('>')].split(',')[0]
    pkg, cls = inner.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[cls])
    return getattr(module, cls)

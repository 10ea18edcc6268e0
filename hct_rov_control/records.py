"""Frozen dataclasses that are built at every control step, made cheap to build.

A frozen dataclass's generated `__init__` sets each field through `object.__setattr__` (its
own `__setattr__` refuses): 2.3-2.9 us for twelve fields, against 0.6 us for writing them into
the instance's `__dict__`. The loop builds about a dozen such records a step (the allocation,
the control output, the reference, the estimate, the sensors' sample...): with the generated
`__init__` they took about 7 % of a ground-truth step of the in-process loop.

`fast_init` swaps in an `__init__` with the same signature that writes the `__dict__`. Nothing
else changes: assigning to a field still raises `FrozenInstanceError`, and equality, hashing,
`repr`, `dataclasses.replace`, `fields` and `asdict` are the dataclass's own.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

T = TypeVar('T')


def fast_init(cls: type[T]) -> type[T]:
    """Give the frozen dataclass `cls` an `__init__` that fills its `__dict__` directly.

    Only for what the generated `__init__` does no more than assign: a frozen dataclass with
    a `__dict__`, every field in `__init__`, plain defaults (no default_factory, no kw_only) and
    no `__post_init__`.

    Raises:
        TypeError: `cls` is not such a dataclass (names the class and why).
    """
    params = getattr(cls, '__dataclass_params__', None)
    why = ('not a dataclass' if params is None else
           'not frozen' if not params.frozen else
           'has __slots__' if '__slots__' in cls.__dict__ else
           'has __post_init__' if hasattr(cls, '__post_init__') else '')
    fields = dataclasses.fields(cls) if params is not None else ()  # type: ignore[arg-type]
    for f in fields:
        if not why and (not f.init or f.kw_only or
                        f.default_factory is not dataclasses.MISSING):
            why = f'field {f.name!r} is not a plain positional-or-keyword one'
    if why:
        raise TypeError(f'fast_init({cls.__name__}): {why}')
    defaults = {f'_default_{f.name}': f.default for f in fields
                if f.default is not dataclasses.MISSING}
    signature = ', '.join(f.name if f.default is dataclasses.MISSING else
                          f'{f.name}=_default_{f.name}' for f in fields)
    body = ''.join(f'    d[{f.name!r}] = {f.name}\n' for f in fields) or '    pass\n'
    namespace: dict = {}
    exec(f'def __init__(self, {signature}):\n    d = self.__dict__\n{body}', defaults,
         namespace)
    init = namespace['__init__']
    init.__qualname__ = f'{cls.__qualname__}.__init__'
    cls.__init__ = init  # type: ignore[method-assign]
    return cls

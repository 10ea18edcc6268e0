"""fast_init: a frozen dataclass's cheaper __init__ changes nothing else about it."""

from __future__ import annotations

import dataclasses
import inspect
import pickle
from dataclasses import dataclass, field

import numpy as np
import pytest

from hct_rov_control.allocation import Allocation
from hct_rov_control.control import TrackingError
from hct_rov_control.controller import Commands, ControlOutput, Reference
from hct_rov_control.dynamics import Payload
from hct_rov_control.estimation import Estimate, Measurement
from hct_rov_control.payload import PayloadEstimate
from hct_rov_control.records import fast_init
from hct_rov_control.state import StateUpdate
from hct_rov_control.trajectory import Setpoint
from hct_rov_sim.hardware import Measurements


@fast_init
@dataclass(frozen=True)
class Sample:
    t: float
    values: np.ndarray
    source: str = 'plan'
    weight: float = 1.0


@dataclass(frozen=True)
class Generated:  # the same, with the dataclass's own __init__
    t: float
    values: np.ndarray
    source: str = 'plan'
    weight: float = 1.0


def test_a_record_builds_as_the_dataclass_would():
    values = np.arange(3.0)
    for args, kwargs in (((0.5, values), {}), ((0.5, values, 'cells'), {'weight': 2.0}),
                         ((), {'values': values, 't': 0.5, 'source': 'x'})):
        got, want = vars(Sample(*args, **kwargs)), vars(Generated(*args, **kwargs))
        assert list(got) == list(want)  # the fields, in their order
        for name, value in want.items():
            assert got[name] is value or got[name] == value, name
    assert inspect.signature(Sample).parameters.keys() == \
        inspect.signature(Generated).parameters.keys()
    with pytest.raises(TypeError, match="missing 1 required positional argument: 'values'"):
        Sample(0.5)
    with pytest.raises(TypeError, match="unexpected keyword argument 'mass'"):
        Sample(0.5, values, mass=1.0)


def test_a_record_stays_frozen_and_a_dataclass():
    a = Sample(1.0, None, 'cells')
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.t = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        del a.source
    b = dataclasses.replace(a, weight=3.0)
    assert (b.t, b.source, b.weight) == (1.0, 'cells', 3.0) and a.weight == 1.0
    assert a == Sample(1.0, None, 'cells') and hash(a) == hash(Sample(1.0, None, 'cells'))
    assert repr(a) == "Sample(t=1.0, values=None, source='cells', weight=1.0)"
    assert pickle.loads(pickle.dumps(a)) == a


@pytest.mark.parametrize('cls', [Allocation, TrackingError, Commands, Reference, ControlOutput,
                                 Payload, Measurement, Estimate, PayloadEstimate, StateUpdate,
                                 Setpoint, Measurements])
def test_the_control_steps_records_keep_their_fields_order_and_defaults(cls):
    params = list(inspect.signature(cls).parameters.values())
    fields = dataclasses.fields(cls)
    assert [p.name for p in params] == [f.name for f in fields]
    assert [p.default for p in params] == [
        inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
        for f in fields]
    assert cls.__dataclass_params__.frozen


def test_what_the_generated_init_does_more_than_assign_is_refused():
    @dataclass
    class Mutable:
        x: int

    @dataclass(frozen=True)
    class Derived:
        x: int

        def __post_init__(self) -> None:
            pass

    @dataclass(frozen=True)
    class Factory:
        x: list = field(default_factory=list)

    @dataclass(frozen=True)
    class Hidden:
        x: int = field(init=False, default=0)

    @dataclass(frozen=True, kw_only=True)
    class KeywordOnly:
        x: int

    @dataclass(frozen=True, slots=True)
    class Slotted:
        x: int

    for cls, why in ((int, 'not a dataclass'), (Mutable, 'not frozen'),
                     (Derived, 'has __post_init__'), (Factory, "field 'x'"),
                     (Hidden, "field 'x'"), (KeywordOnly, "field 'x'"),
                     (Slotted, 'has __slots__')):
        with pytest.raises(TypeError, match=f'fast_init\\({cls.__name__}\\): {why}'):
            fast_init(cls)

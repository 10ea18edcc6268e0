# The compiled core (native/*.hpp, pybind11): its names are typed Any here; the numpy
# specifications beside each module are the typed contract, checked by the tests.
from typing import Any

def __getattr__(name: str) -> Any: ...

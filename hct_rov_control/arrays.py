"""The array types of the suite's signatures (no rclpy)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: A float array [unit in the name or the docstring].
FloatArray = np.ndarray
#: What a function that takes a vector accepts: a list or a numpy array.
Vector = Sequence[float] | np.ndarray

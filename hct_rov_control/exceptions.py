"""Typed errors of the hct_rov suite. Each carries the data that made it fail.

Nodes catch `HctRovError`, report it on /diagnostics, command a safe state and keep running;
the CLI prints it on one line and exits non-zero.
"""

from __future__ import annotations

from typing import Any


class HctRovError(Exception):
    """Base class of every error the suite raises on purpose."""


class ModelError(HctRovError):
    """A model or configuration value is missing, malformed or non-physical.

    Attributes:
        parameter: dotted parameter name, e.g. ``cables.anchors``.
        value: the offending value as it was given.
        reason: what is wrong with it.
    """

    def __init__(self, parameter: str, value: Any, reason: str) -> None:
        self.parameter = parameter
        self.value = value
        self.reason = reason
        super().__init__(f'{parameter}: {reason} (got {_short(value)})')

    def __reduce__(self):  # pickles (a worker process's error reaches its parent whole)
        return type(self), (self.parameter, self.value, self.reason)


class ConfigFileError(ModelError):
    """A parameters file cannot be read or does not have the ROS parameters layout."""


class GoalRejected(HctRovError):
    """A goal pose or mission waypoint cannot be accepted.

    Attributes:
        field: which part of the goal is wrong (``position``, ``frame_id``, ``roll``, ...).
        value: the offending value.
        reason: what is wrong with it.
    """

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f'goal rejected: {field}: {reason} (got {_short(value)})')

    def __reduce__(self):
        return type(self), (self.field, self.value, self.reason)


class AllocationInfeasible(HctRovError):
    """The wanted wrench cannot be produced within the actuator limits.

    The allocator itself returns a best-effort result instead of raising; this is raised by
    callers that require feasibility (goal checks, offline verification).

    Attributes:
        wrench_wanted: the requested wrench [N, N m] (6,).
        wrench_error: the part of it no actuator set could produce (6,).
        where: a description of the pose or time at which it happened.
    """

    def __init__(self, wrench_wanted: Any, wrench_error: Any, where: str = '') -> None:
        self.wrench_wanted = wrench_wanted
        self.wrench_error = wrench_error
        self.where = where
        super().__init__(f'wrench not achievable{" " + where if where else ""}: '
                         f'error {_short(wrench_error)}')

    def __reduce__(self):
        return type(self), (self.wrench_wanted, self.wrench_error, self.where)


class EstimationError(HctRovError):
    """The pose estimate could not be computed from the given measurements."""


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    if hasattr(value, 'tolist'):
        text = repr(value.tolist())
    return text if len(text) <= limit else text[: limit - 3] + '...'

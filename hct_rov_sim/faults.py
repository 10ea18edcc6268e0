"""Fault injection: `KIND:INDEX@TIME_S`, replayable from the shell (no rclpy).

KIND is thruster (stops: no force whatever the command), cable (breaks: no tension), slack
(the winch's drum slips and free-spools: the cable is whole but slack, whatever the command),
encoder or load_cell (the channel reads NaN from then on), imu (the IMU reads NaN), pressure
(the depth sensor reads NaN), or drop (the object falls off the gripper: the world holds no
payload from then on, whatever the plan says; a surprise, not a fault of the vehicle's).
INDEX is 1-based (the n-th cable or thruster of the model; imu, pressure and drop take 1).
TIME_S is simulated time from the mission start [s].
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import HctRovModel

KINDS = ('thruster', 'cable', 'slack', 'encoder', 'load_cell', 'imu', 'pressure', 'drop')
_SPEC = re.compile(r'^(?P<kind>[a-z_]+):(?P<index>[0-9]+)@(?P<t>[^@]+)$')


@dataclass(frozen=True)
class Fault:
    kind: str
    index: int      #: 1-based
    t: float        #: [s] from the mission start

    @staticmethod
    def parse(text: str, model: HctRovModel) -> 'Fault':
        """`KIND:INDEX@TIME_S`, checked against the model.

        Raises:
            ModelError: naming `--fault` and the text, with what is wrong.
        """
        match = _SPEC.match(text.strip())
        if not match:
            raise ModelError('--fault', text, 'expected KIND:INDEX@TIME_S, e.g. cable:2@60')
        kind, index = match['kind'], int(match['index'])
        try:
            t = float(match['t'])
        except ValueError:
            raise ModelError('--fault', text, f'time {match["t"]!r} is not a number') from None
        if kind not in KINDS:
            raise ModelError('--fault', text, f'unknown kind {kind!r}; known: {", ".join(KINDS)}')
        count = {'thruster': model.p, 'imu': 1, 'pressure': 1, 'drop': 1}.get(kind, model.m)
        if not 1 <= index <= count:
            raise ModelError('--fault', text, f'{kind} index must be in 1..{count} (1-based)')
        if not (math.isfinite(t) and t >= 0):
            raise ModelError('--fault', text, 'time must be finite and >= 0 [s]')
        return Fault(kind, index, t)

    def target(self, model: HctRovModel) -> str:
        """What fails: an actuator's name, or the sensor channel."""
        if self.kind == 'thruster':
            return model.thrusters.names[self.index - 1]
        if self.kind in ('imu', 'pressure', 'drop'):
            return {'drop': 'payload'}.get(self.kind, self.kind)
        cable = model.cables.names[self.index - 1]
        return cable if self.kind in ('cable', 'slack') else f'{self.kind}:{cable}'

    def describe(self, model: HctRovModel) -> dict[str, object]:
        return {'kind': self.kind, 'index': self.index, 'target': self.target(model), 't': self.t}

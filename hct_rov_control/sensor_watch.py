"""Sensor channels left out of the estimate, said as actuator faults are: once when a channel
goes out (with its time, its name and why), once when it comes back. No rclpy here.

Channels: `winches/encoders` and `winches/load_cells` (the whole topic missing or stale: no
estimate at all), `encoder:<cable>` and `load_cell:<cable>` (one reading NaN or out of range),
`imu` and `pressure`. A cable whose load cell is out is one whose break can no longer be
detected (the actuator monitor's evidence is gone), and the reason says so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class SensorEvent:
    """kind "excluded" or "restored"; the channel; the sample's instant [s]; why."""

    kind: str
    channel: str
    t: float
    reason: str


class SensorWatch:
    """Turns each estimate's set of left-out channels into events on its changes."""

    def __init__(self) -> None:
        self.out: dict[str, str] = {}  #: channel -> why it is out

    def update(self, t: float, judged: Mapping[str, str], evaluated: set[str] | None = None
               ) -> list[SensorEvent]:
        """`judged`: the channels out at the instant t [s], with why; `evaluated`: the
        channels this estimate could judge (default: all; a step without encoders cannot say
        anything of the IMU, and leaves it as it was)."""
        events: list[SensorEvent] = []
        if not self.out and not judged:  # nothing was out, nothing is: the usual estimate
            return events
        for channel in sorted(set(self.out) | set(judged)):
            if evaluated is not None and channel not in evaluated and channel not in judged:
                continue
            was, now = self.out.get(channel), judged.get(channel)
            if now is not None and was is None:
                events.append(SensorEvent('excluded', channel, t, now))
                self.out[channel] = now
            elif now is None and was is not None:
                events.append(SensorEvent('restored', channel, t, 'reads in range again'))
                del self.out[channel]
        return events


_EXCLUDED = ('sensor ', ' left out of the estimate: ')
_RESTORED = ('sensor ', ' back in the estimate: ')


def sensor_message(event: SensorEvent) -> str:
    """What estimator_node says on /diagnostics (one wording, parsed back by a bag reader)."""
    head, sep = _EXCLUDED if event.kind == 'excluded' else _RESTORED
    return f'{head}{event.channel}{sep}{event.reason}'


def sensor_event_in_message(text: str) -> tuple[str, str, str] | None:
    """(kind, channel, reason) from a `sensor_message`; None from any other text."""
    for kind, (head, sep) in (('excluded', _EXCLUDED), ('restored', _RESTORED)):
        if text.startswith(head) and sep in text:
            channel, _, reason = text[len(head):].partition(sep)
            if channel and ' ' not in channel:
                return kind, channel, reason
    return None


def load_cell_reason(cable: str, value: float) -> str:
    return (f'reads {value:.4g} N (NaN or out of range); a break of {cable} can no longer be '
            'detected')

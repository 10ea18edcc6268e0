"""A recorded flight's sensor samples, for the calibration (no rclpy): one row per winch sample
of a rosbag2, with the IMU, the depth and the ESC telemetry of the same instant."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hct_rov_control.calibration import FlightSamples
from hct_rov_control.exceptions import HctRovError
from hct_rov_control.messages import by_name, payload_fraction, planned_payload, state_input
from hct_rov_control.model import HctRovModel
from hct_rov_control.recording import Stream, read_streams

FloatArray = np.ndarray

#: What the calibration reads, relative to the namespace: (topic, required).
TOPICS = (('winches/encoders', True), ('winches/load_cells', True), ('imu', True),
          ('pressure', True), ('thrusters/state', False), ('thrusters/command', False),
          ('reference', False))
#: A sample of another stream this much older than the winch sample is not of its instant [s].
MAX_SKEW = 0.02


class FlightBagError(HctRovError):
    """The bag lacks a topic the calibration needs (names it)."""


def samples_from_bag(bag: Path, model: HctRovModel, namespace: str = '/hct_rov'
                     ) -> FlightSamples:
    """The flight's samples, with the plan's payload at each (the mass in water at the
    gripper its reference carries; NaN while the plan holds an object of unknown mass).

    Raises:
        FlightBagError: a required topic has no message, or no thrusts are recorded.
        ModelError: a message's names are not the model's.
    """
    streams = read_streams(bag, namespace, [t for t, _ in TOPICS])
    for topic, required in TOPICS:
        if required and not streams[topic].msgs:
            raise FlightBagError(f'{bag}: no {namespace.rstrip("/")}/{topic} messages')
    thrust_topic = 'thrusters/state' if streams['thrusters/state'].msgs else 'thrusters/command'
    if not streams[thrust_topic].msgs:
        raise FlightBagError(f'{bag}: no thrusters/state or thrusters/command messages')
    winch = streams['winches/encoders']
    t = winch.t
    m, p = model.m, model.p
    encoders = _values(model, 'winches/encoders', winch, t, (m,))
    cells = _values(model, 'winches/load_cells', streams['winches/load_cells'], t, (m,))
    rotations = _values(model, 'imu', streams['imu'], t, (3, 3))
    depth = _values(model, 'pressure', streams['pressure'], t, ())
    field = 'effort' if thrust_topic == 'thrusters/state' else 'force'
    thrusts = _aligned(streams[thrust_topic], t, (p,), lambda msg: by_name(
        msg, field, model.thrusters.names, thrust_topic), skew=np.inf)
    payload = _aligned(streams['reference'], t, (), _known_payload, skew=np.inf) \
        if streams['reference'].msgs else np.zeros(len(t))
    return FlightSamples(t, encoders, cells, rotations, depth, thrusts, payload)


def _known_payload(reference) -> float:
    """The plan's mass in water at the gripper [kg], NaN while it holds one of unknown mass."""
    kg = planned_payload(reference)
    if kg is not None:
        return kg
    return 0.0 if payload_fraction(reference) <= 0.0 else float('nan')


def _values(model: HctRovModel, topic: str, stream: Stream, t: FloatArray,
            shape: tuple[int, ...]) -> FloatArray:
    def decode(msg) -> FloatArray:
        try:
            value = state_input(model, topic, msg)
        except ValueError:  # an implausible reading: not read
            return np.full(shape, np.nan)
        if isinstance(value, tuple):  # (oRb, rate)
            value = value[0]
        return np.full(shape, np.nan) if value is None else np.asarray(value, dtype=float)
    return _aligned(stream, t, shape, decode)


def _aligned(stream: Stream, t: FloatArray, shape: tuple[int, ...], decode,
             skew: float = MAX_SKEW) -> FloatArray:
    """The stream's latest value at or before each instant of t, NaN where none is within
    `skew` [s].

    Raises:
        ModelError: a message's names are not the model's (`messages.by_name`).
    """
    out = np.full((len(t),) + shape, np.nan)
    index = stream.at(t)
    for row, k in enumerate(index):
        if k >= 0 and t[row] - stream.t[k] <= skew:
            out[row] = decode(stream.msgs[k])
    return out

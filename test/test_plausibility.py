"""Sensor values that are finite but impossible are not readings (plain pytest, no rclpy):
an IMU attitude beyond what a hung vehicle can reach, a pressure that puts the sensor
metres out of the pool. `state_input` refuses them, and the nodes and `hct-rov replay` drop
the sample as they drop a malformed one."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.messages import (MAX_PLAUSIBLE_TILT, PRESSURE_HEIGHT_MARGIN,
                                      state_input)


def imu(roll: float, pitch: float, yaw: float = 0.3):
    q = pin.Quaternion(pin.rpy.rpyToMatrix(roll, pitch, yaw))
    return SimpleNamespace(orientation=SimpleNamespace(x=q.x, y=q.y, z=q.z, w=q.w),
                           angular_velocity=SimpleNamespace(x=0.0, y=0.0, z=0.0),
                           angular_velocity_covariance=[0.0] * 9)


# Tilts across the whole sphere, on both sides of the bound (none on it), about both axes.
TILTS = [(r, p) for r in np.linspace(-math.pi, math.pi, 12) for p in np.linspace(-1.5, 1.5, 7)]


@pytest.mark.parametrize('roll, pitch', TILTS)
def test_an_imu_attitude_is_taken_only_within_the_tilt_a_hung_vehicle_can_reach(lirmm, roll,
                                                                                 pitch):
    tilt = math.acos(math.cos(roll) * math.cos(pitch))  # body z against world z
    if tilt < MAX_PLAUSIBLE_TILT:
        R, _ = state_input(lirmm, 'imu', imu(roll, pitch))
        np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(roll, pitch, 0.3), atol=1e-9)
    else:
        with pytest.raises(ValueError, match=r'imu: an attitude tilted \d+ deg.*implausible'):
            state_input(lirmm, 'imu', imu(roll, pitch))


@pytest.mark.parametrize('height', [-3.0, -2.01, -1.99, 0.0, 0.5, 1.0, 2.9, 3.1, 11.3])
def test_a_pressure_is_taken_only_within_the_pool_and_its_margins(lirmm, height):
    water = lirmm.water
    msg = SimpleNamespace(fluid_pressure=water.pressure(height))
    inside = -PRESSURE_HEIGHT_MARGIN <= height <= water.surface_height + PRESSURE_HEIGHT_MARGIN
    if inside:
        assert state_input(lirmm, 'pressure', msg) == pytest.approx(height)
    else:
        with pytest.raises(ValueError, match=r'pressure: .* Pa puts the sensor at z = .* '
                                             r'outside the pool .*implausible'):
            state_input(lirmm, 'pressure', msg)


def test_zero_pascal_and_nan_pressure(lirmm):
    """0 Pa (a dead sensor, a stranger) is refused; NaN stays the estimator's to leave out."""
    with pytest.raises(ValueError, match='0 Pa'):
        state_input(lirmm, 'pressure', SimpleNamespace(fluid_pressure=0.0))
    assert math.isnan(state_input(lirmm, 'pressure', SimpleNamespace(fluid_pressure=math.nan)))


@pytest.mark.parametrize('kg', [0.0, 250.0, 464.0, 466.0, 5000.0, 1e9])
def test_a_payload_estimate_beyond_what_every_actuator_could_lift_is_refused(lirmm, kg):
    """A stranger's `payload_estimate` of 1e9 kg made the estimate diverge. The bound is the
    model's: every cable at its rating and every thruster at its largest thrust, straight up
    (465 kg here), not a constant."""
    from hct_rov_control.dynamics import max_lift_kg

    lift = max_lift_kg(lirmm)
    assert lift == pytest.approx((4 * 1000.0 + float(np.sum(np.maximum(
        np.abs(lirmm.thrusters.force_min), lirmm.thrusters.force_max)))) / lirmm.gravity)
    msg = SimpleNamespace(mass_in_water=kg)
    if kg <= lift:
        assert state_input(lirmm, 'payload_estimate', msg) == kg
    else:
        with pytest.raises(ValueError, match=r'payload_estimate: .* kg, beyond the 465 kg'):
            state_input(lirmm, 'payload_estimate', msg)

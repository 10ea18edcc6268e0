"""Physics of the simulated vehicle, thrusters, winches and sensors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.dynamics import Payload
from hct_rov_control.kinematics import cable_geometry
from hct_rov_control.model import model_from_parameters
from hct_rov_sim.actuators import (MODE_HOLD, MODE_LENGTH, MODE_SLACK, MODE_TENSION,
                                   ThrusterSettings, Thrusters, Winches, WinchSettings)
from hct_rov_sim.plant import Environment, Plant
from hct_rov_sim.sensors import NoiseSettings, Sensors

DT = 1e-3


def run(plant, seconds, wrench=None):
    wrench = np.zeros(6) if wrench is None else wrench
    for _ in range(int(round(seconds / DT))):
        plant.step(DT, wrench)


def test_neutral_vehicle_without_actuation_stays_at_rest(lirmm):
    plant = Plant(lirmm)
    run(plant, 5.0)
    np.testing.assert_allclose(plant.pose, lirmm.home, atol=1e-12)
    np.testing.assert_allclose(plant.nu, 0.0, atol=1e-12)


def test_energy_is_conserved_without_damping(lirmm):
    plant = Plant(lirmm)
    plant.nu = np.array([0.2, -0.1, 0.05, 0.3, -0.2, 0.4])
    e0 = plant.energy()
    run(plant, 5.0)
    assert abs(plant.energy() - e0) / e0 < 2e-3
    # Angular momentum about the COM is conserved too (no external moment).
    assert plant.pose[0] != pytest.approx(lirmm.home[0])  # it did move


def test_energy_drift_shrinks_with_the_step(lirmm):
    drifts = []
    for dt in (2e-3, 1e-3, 5e-4):
        plant = Plant(lirmm)
        plant.nu = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.4])
        e0 = plant.energy()
        for _ in range(int(2.0 / dt)):
            plant.step(dt, np.zeros(6))
        drifts.append(abs(plant.energy() - e0))
    assert drifts[0] > drifts[1] > drifts[2]


def test_constant_wrench_accelerates_through_the_full_inertia(lirmm):
    plant = Plant(lirmm, pose=np.r_[lirmm.home[:3], 0.1, -0.05, 0.3])
    wrench = np.array([10.0, -5.0, 3.0, 1.0, 2.0, -1.5])
    plant.step(DT, wrench)
    R = plant.oMb.rotation
    # At rest there is no Coriolis term: nu_dot = M^-1 tau in body axes.
    f_body, m_body = R.T @ wrench[:3], R.T @ wrench[3:]
    expected = np.linalg.solve(plant.body.mass_matrix(pin.SE3ToXYZQUAT(plant.oMb)),
                               np.r_[f_body, m_body])
    np.testing.assert_allclose(plant.nu_dot, expected, rtol=1e-3)
    np.testing.assert_allclose(plant.nu_dot[:3], f_body / lirmm.vehicle.mass, rtol=1e-3)
    np.testing.assert_allclose(plant.nu_dot[3:], np.linalg.solve(lirmm.vehicle.inertia, m_body),
                               rtol=1e-3)


@pytest.mark.parametrize('inertial', [0.0, 15.0])
def test_unsupported_payload_sinks_at_the_right_rate(lirmm, inertial):
    plant = Plant(lirmm)
    plant.set_payload(Payload(mass_in_water=15.0, inertial_mass=inertial))
    run(plant, 1.0)
    a = 15.0 * 9.81 / (lirmm.vehicle.mass + inertial)
    # The payload hangs below the origin on the z axis: it pulls straight down, no tilt.
    # Semi-implicit Euler falls a (T^2 + T dt) / 2: within dt / T = 1e-3 of the exact drop.
    assert lirmm.home[2] - plant.pose[2] == pytest.approx(0.5 * a * 1.0**2, rel=1.5e-3)
    np.testing.assert_allclose(plant.pose[3:5], 0.0, atol=1e-9)


def test_floor_contact_stops_a_sinking_vehicle(lirmm):
    plant = Plant(lirmm, Environment(floor_z=0.5))
    plant.set_payload(Payload(mass_in_water=250.0))
    run(plant, 4.0)
    assert plant.pose[2] == pytest.approx(0.5 - 250 * 9.81 / 2e5, abs=2e-3)


def test_damping_slows_a_moving_vehicle(lirmm):
    params = dict(lirmm.parameters)
    params['vehicle.damping_linear'] = [50.0] * 6
    model = model_from_parameters(params)
    plant = Plant(model)
    plant.nu = np.array([0.2, 0, 0, 0, 0, 0])
    run(plant, 1.0)
    assert plant.nu[0] == pytest.approx(0.2 * np.exp(-50.0 / 76.35), rel=2e-3)


def test_current_drags_a_damped_vehicle_along(lirmm):
    params = dict(lirmm.parameters)
    params['vehicle.damping_linear'] = [100.0] * 6
    plant = Plant(model_from_parameters(params), Environment(current=np.array([0.1, 0, 0])))
    run(plant, 10.0)
    assert plant.twist_world[0] == pytest.approx(0.1, rel=1e-3)


def test_thruster_lag_saturation_deadband_and_failure(lirmm):
    thrusters = Thrusters(lirmm, ThrusterSettings(time_constant=0.05, deadband=0.5))
    thrusters.set_command(np.r_[100.0, -100.0, 0.3, 10.0, np.nan, 0, 0, 0])
    np.testing.assert_allclose(thrusters.command[:5], [60.0, -70.0, 0.0, 10.0, 0.0])
    for _ in range(50):  # one time constant
        f = thrusters.step(DT)
    assert f[3] == pytest.approx(10.0 * (1 - np.exp(-1.0)), rel=1e-3)
    thrusters.fail(3)
    assert thrusters.step(DT)[3] == 0.0


def test_winch_tension_mode_tracks_the_command(lirmm):
    geometric = cable_geometry(lirmm, lirmm.home).lengths
    settings = WinchSettings()
    winches = Winches(lirmm, Winches.initial_lengths(geometric, np.full(4, 50.0), settings),
                      settings)
    np.testing.assert_allclose(winches.compute_tension(geometric, DT), 50.0, rtol=1e-9)
    winches.set_command([MODE_TENSION] * 4, geometric, [200.0] * 4)
    for _ in range(1000):
        winches.compute_tension(geometric, DT)
        winches.step(DT)
    np.testing.assert_allclose(winches.tension, 200.0, rtol=1e-3)
    assert np.all(winches.paid_out < geometric)


def winches_at_home(lirmm, tension):
    """Winches in tension mode holding `tension` [N] at home, and their cables' distances [m]."""
    geometric = cable_geometry(lirmm, lirmm.home).lengths
    settings = WinchSettings()
    winches = Winches(lirmm, Winches.initial_lengths(geometric, np.full(lirmm.m, tension),
                                                     settings), settings)
    winches.set_command([MODE_TENSION] * lirmm.m, geometric, [tension] * lirmm.m)
    return winches, geometric.copy()


@pytest.mark.parametrize('speed', [0.1, 0.3, 0.45])
@pytest.mark.parametrize('rise_time', [0.1, 0.3, 0.6])
def test_a_slack_drum_meets_a_cable_end_that_stops_nearly_at_rest(lirmm, speed, rise_time):
    """The cable end moves toward the anchor at `speed` [m/s] for `rise_time` [s] (a vehicle
    freed of its load), then stops dead. The drum takes the slack up, but never reels in
    faster than it could slow to TAKE_UP_SPEED within what is left: it meets the taut cable
    at that speed at most (and a step's acceleration), whatever the vehicle did."""
    from hct_rov_sim.actuators import TAKE_UP_SPEED
    winches, distance = winches_at_home(lirmm, 25.0)
    settings = winches.settings
    taut_at = None
    for k in range(int(3.0 / DT)):
        if k * DT < rise_time:
            distance = distance - speed * DT
        tension = winches.compute_tension(distance, DT)
        if k * DT > rise_time and taut_at is None and np.all(tension > 0.0):
            taut_at = k * DT
            # The drum's closing speed on the cable end, now at rest.
            assert np.all(-winches.speed <= TAKE_UP_SPEED + 2 * settings.max_acceleration * DT)
        winches.step(DT)
    assert taut_at is not None, 'the slack was never taken up'
    np.testing.assert_allclose(winches.tension, 25.0, rtol=0.05)


@pytest.mark.parametrize('speed', [0.005, 0.02, 0.04])
def test_a_drum_takes_up_a_cable_end_drifting_toward_its_anchor(lirmm, speed):
    """A vehicle drifting toward an anchor slower than TAKE_UP_SPEED: its cable is kept taut
    near its command, not left just slack."""
    winches, distance = winches_at_home(lirmm, 25.0)
    for _ in range(int(2.0 / DT)):
        distance = distance - speed * DT
        winches.compute_tension(distance, DT)
        winches.step(DT)
    np.testing.assert_allclose(winches.tension, 25.0, rtol=0.2)


def test_slack_cable_carries_nothing_and_a_broken_cable_stays_broken(lirmm):
    geometric = cable_geometry(lirmm, lirmm.home).lengths
    winches = Winches(lirmm, geometric + 0.01)  # paid out past the distance
    np.testing.assert_allclose(winches.compute_tension(geometric, DT), 0.0)
    winches = Winches(lirmm, Winches.initial_lengths(geometric, np.full(4, 300.0), WinchSettings()))
    winches.set_command([MODE_SLACK] * 4, geometric, [0.0] * 4)
    for _ in range(500):
        winches.compute_tension(geometric, DT)
        winches.step(DT)
    np.testing.assert_allclose(winches.tension, 0.0)
    winches = Winches(lirmm, Winches.initial_lengths(geometric, np.full(4, 300.0), WinchSettings()))
    winches.set_command([MODE_HOLD] * 4, geometric, [0.0] * 4)
    winches.break_cable(1)
    t = winches.compute_tension(geometric, DT)
    assert t[1] == 0.0 and t[0] == pytest.approx(300.0)


def test_malformed_winch_command_holds(lirmm):
    winches = Winches(lirmm, np.full(4, 3.0))
    winches.set_command([MODE_TENSION, 7, MODE_TENSION, MODE_TENSION], [3.0, 3.0, np.nan, 3.0],
                        [100.0] * 4)
    assert list(winches.mode) == [MODE_TENSION, MODE_HOLD, MODE_HOLD, MODE_TENSION]


def test_sensors_are_seeded_and_quantised():
    a, b = Sensors(NoiseSettings(seed=4)), Sensors(NoiseSettings(seed=4))
    lengths = np.array([3.0, 3.1, 3.2, 3.3])
    np.testing.assert_array_equal(a.encoders(lengths), b.encoders(lengths))
    counts = a.encoders(lengths) / 1.5e-4
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    clean = Sensors(NoiseSettings.noiseless())
    np.testing.assert_array_equal(clean.encoders(lengths), lengths)
    noisy = np.array([a.load_cells(np.zeros(4)) for _ in range(2000)])
    assert noisy.std() == pytest.approx(2.0, rel=0.1)


def test_sensor_noise_drawn_in_blocks_is_the_generators_own_sequence():
    """The sensors take their normals from the generator 4096 at a time: the readings are
    bit for bit those of one `rng.normal` call per reading, in the same order, across the
    blocks' seams (the in-process loop and the graph's results did not move by a bit)."""
    settings = NoiseSettings(seed=9)
    sensors, rng = Sensors(settings), np.random.default_rng(9)
    lengths, tensions = np.array([3.0, 3.1, 3.2, 3.3]), np.array([100.0, 0.0, 250.0, 50.0])
    res = settings.encoder_resolution
    oMb = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.zeros(3))
    for _ in range(1500):  # 1500 x 15 draws: six blocks
        R, rate = sensors.imu(oMb, np.ones(3))
        np.testing.assert_array_equal(
            R, oMb.rotation @ pin.exp3(rng.normal(0.0, settings.imu_angle_noise, 3)))
        np.testing.assert_array_equal(rate, 1.0 + rng.normal(0.0, settings.imu_rate_noise, 3))
        np.testing.assert_array_equal(sensors.encoders(lengths), np.round(
            (lengths + rng.normal(0.0, settings.encoder_noise, 4)) / res) * res)
        np.testing.assert_array_equal(sensors.load_cells(tensions), tensions + 0.0 +
                                      rng.normal(0.0, settings.load_cell_noise, 4))
        assert sensors.depth(-1.0) == -1.0 + float(rng.normal(0.0, settings.depth_noise))


def test_force_to_pwm_table(lirmm):
    from hct_rov_control.esc import ForceToPwm
    from hct_rov_control.exceptions import ModelError
    table = ForceToPwm.from_parameters(lirmm.parameters)
    np.testing.assert_allclose(table(np.array([-70.0, 0.0, 60.0, 100.0, -100.0])),
                               [1100.0, 1500.0, 1900.0, 1900.0, 1100.0])
    assert 1525.0 < table(np.array([30.0]))[0] < 1900.0
    with pytest.raises(ModelError, match='esc.pwm_us'):
        ForceToPwm([0.0, 1.0], [1500.0, 1400.0])
    with pytest.raises(ModelError, match='esc.force_N'):
        ForceToPwm([0.0, 1.0, 2.0], [1500.0, 1600.0])


def test_plant_gravity_shortcut_matches_the_dynamics_functions(lirmm):
    from hct_rov_control.dynamics import hydrostatic_wrench, payload_wrench
    params = dict(lirmm.parameters)
    params.update({'vehicle.com': [0.01, -0.02, -0.05], 'vehicle.cob': [0.0, 0.01, 0.04],
                   'vehicle.displaced_mass': 78.0})
    model = model_from_parameters(params)
    plant = Plant(model, pose=np.r_[1.0, 1.0, 0.5, 0.2, -0.3, 1.1])
    plant.set_payload(Payload(mass_in_water=15.0))
    R = plant.oMb.rotation
    expected = hydrostatic_wrench(model, R) + payload_wrench(model, R, plant.payload)
    r = R @ plant._lever_sum
    np.testing.assert_allclose([0, 0, plant._vertical_force, r[1], -r[0], 0], expected, atol=1e-9)


def _hang(hw, lirmm, kg: float, steps: int):
    """`kg` [kg in water] hanging still for `steps` 1 ms steps, the winches in tension mode on
    the static allocation; returns the last allocation."""
    from hct_rov_control.allocation import Allocator
    from hct_rov_control.dynamics import RigidBody, required_wrench

    hw.set_payload(kg)
    allocator, body = Allocator(lirmm), RigidBody(lirmm, Payload(mass_in_water=kg))
    for _ in range(steps):
        r = allocator.solve(hw.plant.pose, required_wrench(body, hw.plant.oMb, np.zeros(6),
                                                           np.zeros(6)))
        hw.command_winches(np.full(lirmm.m, MODE_TENSION), r.cable_lengths, r.tensions)
        hw.command_thrusters(r.thrusts)
        hw.step(1e-3)
    return r


def test_drums_locked_under_a_moving_loaded_vehicle_slip_at_the_rating(lirmm):
    """The safe hold (MODE_HOLD) mid-move: 250 kg going down at 0.3 m/s when the drums lock.
    The brakes slip at tension_max, so no cable is overloaded (a rigid lock: 1.5 kN on the
    1 kN cables), and the vehicle stops within a few centimetres."""
    from hct_rov_sim.hardware import SimulatedHardware

    pose = lirmm.home.copy()
    pose[2] = 0.4
    hw = SimulatedHardware(lirmm, {}, pose)
    _hang(hw, lirmm, 250.0, 2000)
    hw.plant.nu[:3] = hw.plant.oMb.rotation.T @ np.array([0.0, 0.0, -0.3])
    z0 = hw.plant.pose[2]
    hw.safe_state()
    peak, lowest = 0.0, z0
    for _ in range(3000):
        hw.step(1e-3)
        peak = max(peak, float(np.max(hw.winches.tension / lirmm.cables.tension_max)))
        lowest = min(lowest, hw.plant.pose[2])
    assert peak <= 1.0 + 1e-9
    assert z0 - lowest < 0.1
    assert np.linalg.norm(hw.plant.twist_world[:3]) < 0.02  # stopped


@pytest.mark.parametrize('native', [True, False], ids=['compiled', 'python'])
@pytest.mark.parametrize('mode', [MODE_TENSION, MODE_LENGTH, MODE_HOLD],
                         ids=['tension', 'length', 'hold'])
@pytest.mark.parametrize('speed', [0.3, 0.8, 1.5])
def test_no_drum_lets_its_cable_exceed_the_rating_whatever_drives_the_vehicle(
        lirmm, native, mode, speed):
    """250 kg hanging on the cables, then thrown away from the anchors at `speed` [m/s]
    (faster than the winches' 0.5 m/s pay-out from 0.8 m/s), in each winch mode: a holding
    brake slips at tension_max, a driven drum yields `sim.winch_overload` (25 %) above it,
    so the true tension never exceeds the rating by more than that, compiled simulator and
    its Python specification alike."""
    from hct_rov_sim.hardware import SimulatedHardware

    pose = lirmm.home.copy()
    pose[2] = 0.6
    hw = SimulatedHardware(lirmm, {}, pose, native=native)
    r = _hang(hw, lirmm, 250.0, 1500)
    hw.command_winches(np.full(lirmm.m, mode), r.cable_lengths, r.tensions)
    hw.plant.nu[:3] = hw.plant.oMb.rotation.T @ np.array([0.0, 0.0, -speed])
    peak = 0.0
    for _ in range(1500):
        hw.step(1e-3)
        peak = max(peak, float(np.max(hw.winches.tension / lirmm.cables.tension_max)))
    bound = 1.0 if mode == MODE_HOLD else 1.0 + hw.winches.settings.overload
    assert peak <= bound + 1e-9, peak
    if speed > 0.5:  # out-running the pay-out: the drums do yield, at their bound
        assert peak > bound - 0.05, peak

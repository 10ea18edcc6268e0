"""The compiled inner step of the simulated hardware against its Python specification: the
same state to 1e-9 m (floating-point reassociation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.model import (default_config_path, load_model, model_from_parameters,
                                    read_parameters_file)
from hct_rov_sim.actuators import MODE_HOLD, MODE_LENGTH, MODE_SLACK, MODE_TENSION
from hct_rov_sim.closed_loop import run_scenario
from hct_rov_sim.faults import Fault
from hct_rov_sim.hardware import SimulatedHardware
from hct_rov_sim.sensors import NoiseSettings

REFERENCE = Path(__file__).parent / 'data' / 'paper_hct_250kg_python_sim.npz'


def pair(model, params, pose=None, **kwargs):
    pose = model.home if pose is None else pose
    return [SimulatedHardware(model, params, pose, native=native, **kwargs)
            for native in (False, True)]


def assert_same(a: SimulatedHardware, b: SimulatedHardware, atol: float = 1e-9) -> None:
    np.testing.assert_allclose(b.plant.pose, a.plant.pose, rtol=0, atol=atol)
    np.testing.assert_allclose(b.plant.nu, a.plant.nu, rtol=0, atol=1e3 * atol)
    np.testing.assert_allclose(b.winches.paid_out, a.winches.paid_out, rtol=0, atol=atol)
    np.testing.assert_allclose(b.winches.speed, a.winches.speed, rtol=0, atol=1e3 * atol)
    # Tension is EA/L times the stretch: 4e5 N/m on these cables.
    np.testing.assert_allclose(b.winches.tension, a.winches.tension, rtol=0, atol=1e6 * atol)
    np.testing.assert_allclose(b.thrusters.force, a.thrusters.force, rtol=0, atol=atol)
    assert b.plant.t == a.plant.t


@pytest.fixture(scope='module')
def params():
    return read_parameters_file(default_config_path())


@pytest.fixture(scope='module')
def world(params):
    """Everything the plant models, switched on: added mass, waves, a current, a disturbance,
    a thruster at 60 %, and the pool's walls and surface close by."""
    p = {**params, 'vehicle.added_mass': [40.0, 50.0, 60.0, 3.0, 3.0, 2.0]}
    return model_from_parameters(p), {
        **p, 'sim.current': [0.05, -0.03, 0.0], 'sim.disturbance': [4.0, -3.0, -15.0, 0.0, 0.0, 1.5],
        'sim.wave_amplitude': [5.0, 2.0, 3.0, 0.5, 0.5, 0.2], 'sim.wave_period': 2.0,
        'sim.truth.thruster_efficiency': [1.0, 1.0, 0.6, 1.0, 1.0, 1.0, 1.0, 1.0]}


MIXES = {'tension': (MODE_TENSION,) * 4, 'length': (MODE_LENGTH,) * 4,
         'hold and tension': (MODE_HOLD, MODE_TENSION) * 2,
         'slack, tension, length': (MODE_SLACK, MODE_TENSION, MODE_TENSION, MODE_LENGTH),
         'hold': (MODE_HOLD,) * 4}
FAULTS = {'none': (), 'thruster 3 dead': (Fault('thruster', 3, 0.0),),
          'cable 2 broken': (Fault('cable', 2, 0.0),), 'winch 4 slipping': (Fault('slack', 4, 0.0),)}


@pytest.mark.parametrize('fault', FAULTS)
@pytest.mark.parametrize('mix', MIXES)
def test_every_winch_mode_and_fault_steps_as_the_python_specification(world, mix, fault):
    """1 s of noisy commands around a hang, with a payload grasped and released. (Longer runs
    drift apart at the rate a chattering slack-taut cable amplifies rounding, not a model
    difference: 1e-13 m grows to 1e-9 m in 4 s of random hold commands at the surface.)"""
    model, params = world
    rng = np.random.default_rng(7)
    hws = pair(model, params)
    base = hws[0].winches.paid_out.copy()
    for hw in hws:
        hw.set_payload(60.0, 30.0)
        for f in FAULTS[fault]:
            hw.inject(f)
    peak = 0.0
    for tick in range(100):
        thrusts = rng.uniform(-10.0, 10.0, model.p)
        lengths = base + rng.uniform(-0.01, 0.01, model.m)
        tensions = rng.uniform(150.0, 450.0, model.m)
        if tick == 10:  # one command beyond the rating, and one malformed
            tensions[0], lengths[1] = 1500.0, np.nan
        for hw in hws:
            hw.command_thrusters(thrusts)
            hw.command_winches(MIXES[mix], lengths, tensions)
            if tick == 70:
                hw.set_payload(0.0)
            hw.step(1e-3, 10)
        assert_same(*hws)
        peak = max(peak, float(hws[1].winches.tension.max()))
    assert peak > 50.0  # the cables did carry load


def test_contacts_and_the_surface_step_as_the_python_specification(world, params):
    model, _ = world
    # Start 0.2 m under the surface with the walls 5 cm away: the thrusters push up and aside.
    pose = model.home.copy()
    pose[2] = 0.95
    walls = [pose[0] - 0.05, pose[0] + 1.0, pose[1] - 1.0, pose[1] + 0.05]
    hws = pair(model, {**world[1], 'sim.walls': walls, 'sim.floor_z': pose[2] - 0.02}, pose)
    for tick in range(300):
        push = np.full(model.p, 30.0 if tick < 150 else -30.0)
        for hw in hws:
            hw.command_thrusters(push)
            hw.command_winches([MODE_SLACK] * model.m, hw.winches.paid_out, np.zeros(model.m))
            hw.step(1e-3, 10)
        assert_same(*hws)
    assert hws[1].plant.submerged_fraction() < 1.0 or hws[0].plant.floor_wrench().any()


def test_the_compiled_commands_are_the_python_specification_to_the_bit(world):
    """Thrust commands through the deadband, past the limits, NaN and inf; winch commands in
    every mode, malformed ones (NaN, an unknown mode) and tensions out of range: the compiled
    `command_*` leave exactly the arrays `Thrusters`/`Winches.set_command` do (from one state:
    a malformed entry holds the drum at its paid-out length, which the two steps give to 1e-9,
    not to the bit)."""
    model, params = world
    rng = np.random.default_rng(3)
    python, compiled = pair(model, params)
    for trial in range(400):
        forces = rng.uniform(-90.0, 80.0, model.p)
        forces[rng.random(model.p) < 0.2] = rng.uniform(-0.6, 0.6)  # around the deadband
        forces[rng.random(model.p) < 0.05] = rng.choice([np.nan, np.inf, -np.inf, -0.0])
        modes = rng.integers(-1, 5, model.m)
        lengths = rng.uniform(2.0, 4.0, model.m)
        tensions = rng.uniform(-50.0, 1200.0, model.m)
        lengths[rng.random(model.m) < 0.1] = np.nan
        tensions[rng.random(model.m) < 0.1] = np.nan
        for hw in (python, compiled):
            hw.command_thrusters(forces.tolist() if trial % 2 else forces)
            hw.command_winches(modes, lengths, tensions)
        a, b = python.thrusters.command, compiled.thrusters.command
        assert a.dtype == b.dtype and np.array_equal(a, b) and \
            np.array_equal(np.signbit(a), np.signbit(b)), (trial, a, b)
        for name in ('mode', 'length_cmd', 'tension_cmd'):
            a, b = getattr(python.winches, name), getattr(compiled.winches, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), (trial, name, a, b)
    with pytest.raises(ValueError, match='forces: expected 8 entries, got 7'):
        compiled.command_thrusters(np.zeros(model.p - 1))
    with pytest.raises(ValueError, match='lengths: expected 4 entries, got 3'):
        compiled.command_winches([0] * 4, [3.0] * 3, [10.0] * 4)


NOISES = {'default': None, 'noiseless': NoiseSettings.noiseless(),
          'some off': NoiseSettings(imu_angle_noise=0.0, load_cell_noise=0.0, seed=4),
          'no quantisation': NoiseSettings(encoder_resolution=0.0, imu_rate_noise=0.0)}


@pytest.mark.parametrize('noise', NOISES)
def test_the_compiled_sensors_are_the_python_specification(world, noise):
    """The same states through both: every reading to the bit, the IMU's rotation to its
    last bits (Eigen's 3x3 product, not numpy's), with the world's offsets, scales and
    biases, and dead sensors; the two draw the same normals, sample after sample."""
    model, params = world
    params = {**params, 'sim.truth.encoder_offset': [0.01, -0.02, 0.0, 0.003],
              'sim.truth.load_cell_scale': [1.0, 1.05, 0.97, 1.0],
              'sim.truth.load_cell_bias': [0.0, 3.0, -2.0, 0.5], 'sim.noise.load_cell_bias': 1.5}
    rng = np.random.default_rng(8)
    python, compiled = pair(model, params, noise=NOISES[noise])
    for sample in range(300):
        if sample in (100, 150, 200):  # an encoder, a load cell, then the IMU die
            kind = {100: 'encoder', 150: 'load_cell', 200: 'imu'}[sample]
            for hw in (python, compiled):
                hw.inject(Fault(kind, 2, 0.0))
        oMb = pin.SE3(pin.exp3(rng.normal(0, 0.3, 3)), rng.uniform(0.5, 2.5, 3))
        nu, paid_out, tension = rng.normal(0, 0.2, 6), rng.uniform(1, 4, 4), rng.uniform(-5, 900, 4)
        for hw in (python, compiled):
            hw.plant.oMb, hw.plant.nu = oMb.copy(), nu.copy()
            hw.winches.paid_out[:], hw.winches.tension[:] = paid_out, tension
        a, b = python.measure(), compiled.measure()
        for name in ('encoders', 'load_cells', 'imu_rate', 'depth'):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), \
                (sample, name, getattr(a, name), getattr(b, name))
        np.testing.assert_allclose(b.imu_rotation, a.imu_rotation, rtol=0, atol=1e-15)
        assert bool(np.isnan(b.encoders[1])) == (sample >= 100)
        assert bool(np.isnan(b.imu_rotation).all()) == (sample >= 200)


def test_a_step_of_a_malformed_state_is_refused_with_the_field_named(world):
    model, params = world
    hw = SimulatedHardware(model, params, model.home)
    hw.thrusters.force = np.zeros(model.p + 1)
    with pytest.raises(ValueError, match='thruster state: expected 8 entries'):
        hw.step(1e-3, 10)


def test_the_paper_mission_flies_within_0_1_mm_of_the_python_1_khz_reference(params):
    """The compiled step against the trajectory of the Python simulator at 1 kHz (stored:
    test/data/paper_hct_250kg_python_sim.npz, made before the step was compiled, with the
    paper's controller: no disturbance observer, no weigh holds)."""
    model = load_model(None)
    mission = default_config_path().parent / 'missions' / 'paper.yaml'
    from hct_rov_sim.robustness import PAPERS_CONTROLLER
    result = run_scenario(model, params, 'hct', 250.0, mission,
                          node_params={'allocator_node': PAPERS_CONTROLLER})
    ref = np.load(REFERENCE)['rows']
    c = {n: k for k, n in enumerate(result.columns)}
    rows = result.rows[::10]
    assert rows.shape[0] == ref.shape[0]
    np.testing.assert_allclose(rows[:, c['t']], ref[:, 0], atol=1e-9)
    xyz = rows[:, [c['true_x'], c['true_y'], c['true_z']]]
    assert float(np.max(np.linalg.norm(xyz - ref[:, 1:4], axis=1))) < 1e-4
    rpy = rows[:, [c['true_roll'], c['true_pitch'], c['true_yaw']]]
    assert float(np.max(np.abs(rpy - ref[:, 4:7]))) < 1e-4
    assert result.summary['success']

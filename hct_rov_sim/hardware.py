"""The simulated hardware: plant, T200s, winches and sensors stepped together (no rclpy).

This is what the mock hardware node wraps and what the in-process closed loop drives, so both
run the same physics. A real winch or ESC driver replaces it by speaking the same topics (see
the real-hardware contract, docs/hardware.md).
"""

from __future__ import annotations

import math

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from hct_rov_control.dynamics import Payload, configuration
from hct_rov_control.kinematics import fill_wrench_matrix_at
from hct_rov_control.model import HctRovModel
from hct_rov_control.records import fast_init
from hct_rov_sim import _native
from hct_rov_sim.actuators import ThrusterSettings, Thrusters, Winches, WinchSettings
from hct_rov_sim.plant import Environment, Plant
from hct_rov_sim.sensors import NoiseSettings, Sensors
from hct_rov_sim.truth import Truth

FloatArray = np.ndarray


@fast_init
@dataclass(frozen=True)
class Measurements:
    """One sample of every sensor, plus the ground truth (for evaluation only)."""

    t: float
    encoders: FloatArray        #: paid-out cable lengths [m] (m,)
    load_cells: FloatArray      #: tensions [N] (m,)
    imu_rotation: FloatArray    #: oRb (3, 3)
    imu_rate: FloatArray        #: body angular rate [rad/s] (3,)
    depth: float                #: height of the body origin [m]
    true_pose: pin.SE3
    true_twist: FloatArray      #: world axes [m/s, rad/s] (6,)
    true_tensions: FloatArray   #: [N] (m,)
    true_thrusts: FloatArray    #: [N] (p,)


class SimulatedHardware:
    """Everything below the command topics, stepped at a fixed dt.

    `model` is what the controller believes; `sim.truth.*` in `params` (hct_rov_sim.truth)
    makes the world differ from it: the plant, actuators and sensors follow `self.world`.

    `native`: step with the compiled inner step (hct_rov_sim/native/hardware.hpp, about 50x
    faster); False steps the Python objects' own `step` methods, its readable specification
    (the two agree to 1e-9: test_native_sim.py).
    """

    def __init__(self, model: HctRovModel, params: Mapping[str, Any], pose: FloatArray,
                 initial_tensions: FloatArray | None = None, noise: NoiseSettings | None = None,
                 native: bool = True) -> None:
        self.model = model
        self.truth = Truth.from_parameters(params, model)
        # The model's parameters under the simulation's: a node passes only its sim.* ones.
        world_params = self.truth.world_parameters({**model.parameters, **params})
        self.world = world = self.truth.world_model(model, world_params)
        self.plant = Plant(world, Environment.from_parameters(world_params), pose)
        self.thrusters = Thrusters(world, ThrusterSettings.from_parameters(params),
                                   self.truth.per_item('thruster_efficiency', model.p, 1.0))
        settings = WinchSettings.from_parameters(world_params)
        self._W = np.empty((6, model.m + model.p))
        geometric = self._geometry()
        tensions = model.cables.tension_min if initial_tensions is None else initial_tensions
        self.winches = Winches(model, Winches.initial_lengths(geometric, tensions, settings),
                               settings)
        self.winches.compute_tension(geometric, 1e-3)
        self.sensors = Sensors(noise or NoiseSettings.from_parameters(params))
        self._cell_bias = self.truth.per_item('load_cell_bias', model.m, 0.0)
        self._cell_scale = self.truth.per_item('load_cell_scale', model.m, 1.0)
        self._encoder_offset = self.truth.per_item('encoder_offset', model.m, 0.0)
        self.dead_encoders = np.zeros(model.m, dtype=bool)
        self.dead_load_cells = np.zeros(model.m, dtype=bool)
        self.dead_imu = False
        self.dead_depth = False
        self.payload_dropped = False  #: a `drop` fault: the object fell off the gripper
        self._native = self._compiled(world, settings) if native else None
        n = self.sensors.s
        self._sensor_model = _native.SensorModel(
            n.encoder_resolution, n.encoder_noise, n.load_cell_noise, n.load_cell_bias,
            n.imu_angle_noise, n.imu_rate_noise, n.depth_noise, self._encoder_offset,
            self._cell_scale, self._cell_bias) if native else None

    def _compiled(self, world: HctRovModel, settings: WinchSettings) -> _native.Hardware:
        env = self.plant.env
        v = world.vehicle
        hw = _native.Hardware(
            world.cables.anchors, world.cables.attachments, world.thrusters.body_wrench,
            water=dict(current=env.current, disturbance=env.disturbance,
                       wave_amplitude=env.wave_amplitude, wave_period=env.wave_period,
                       floor_z=env.floor_z, floor_stiffness=env.floor_stiffness,
                       floor_damping=env.floor_damping, walls=env.walls,
                       hull_height=float(env.hull_size[2]), hull_center=env.hull_center,
                       surface_z=env.surface_z, displaced_weight=v.displaced_mass * world.gravity,
                       cob=v.cob),
            reels=dict(axial_stiffness=settings.axial_stiffness,
                       damping_ratio=settings.damping_ratio, bandwidth=settings.bandwidth,
                       max_speed=settings.max_speed, max_acceleration=settings.max_acceleration,
                       slack_margin=settings.slack_margin,
                       tension_max=self.model.cables.tension_max, overload=settings.overload,
                       vehicle_mass=self.model.vehicle.mass),
            thruster_time_constant=self.thrusters.settings.time_constant)
        self._compiled_body(hw)
        return hw

    def _compiled_body(self, hw: _native.Hardware) -> None:
        hw.set_body(self.plant.body.native)  # the plant's body, compiled once for both

    def _geometry(self) -> FloatArray:
        oMb = self.plant.oMb
        return fill_wrench_matrix_at(self.world, oMb.translation, oMb.rotation, self._W)

    @property
    def t(self) -> float:
        return self.plant.t

    def command_thrusters(self, forces: FloatArray) -> None:
        if self._native is None:
            self.thrusters.set_command(forces)
            return
        th = self.thrusters  # Thrusters.set_command compiled (its numpy costs more, per tick)
        _native.command_thrusters(np.asarray(forces, dtype=float), th.settings.deadband,
                                  th.model.thrusters.force_min, th.model.thrusters.force_max,
                                  th.command)

    def command_winches(self, modes, lengths, tensions) -> None:
        w = self.winches
        if self._native is None:
            w.set_command(modes, lengths, tensions)
            return
        _native.command_winches(np.asarray(modes, dtype=np.int64), np.asarray(lengths, dtype=float),
                                np.asarray(tensions, dtype=float), w.paid_out,
                                w.model.cables.tension_max, w.mode, w.length_cmd, w.tension_cmd)
        w.commanded()

    def safe_state(self) -> None:
        """Thrusters at zero, winches holding their length."""
        self.thrusters.set_command(np.zeros(self.model.p))
        self.winches.hold()

    def inject(self, fault) -> None:
        """Apply a `hct_rov_sim.faults.Fault`: the actuator stops or slips, the sensor reads
        NaN, or the object falls off the gripper."""
        k = fault.index - 1
        if fault.kind == 'drop':
            self.release()
        elif fault.kind == 'thruster':
            self.thrusters.fail(k)
        elif fault.kind == 'cable':
            self.winches.break_cable(k)
        elif fault.kind == 'slack':
            self.winches.slip(k)
        elif fault.kind == 'encoder':
            self.dead_encoders[k] = True
        elif fault.kind == 'load_cell':
            self.dead_load_cells[k] = True
        elif fault.kind == 'pressure':
            self.dead_depth = True
        else:
            self.dead_imu = True

    @property
    def out_of_service(self) -> tuple[str, ...]:
        """The actuators a fault has put out: the broken or slipping cables, the stopped
        thrusters."""
        cables = np.asarray(self.winches.broken) | np.asarray(self.winches.slipped)
        return tuple([n for n, k in zip(self.model.cables.names, cables) if k] +
                     [n for n, k in zip(self.model.thrusters.names, self.thrusters.failed) if k])

    def release(self) -> None:
        """The gripper opens on the suite's command: the world holds no payload from now on
        (the object stays where it was let go)."""
        self.set_payload(0.0)
        self.payload_dropped = True

    def set_payload(self, mass_in_water: float, inertial_mass: float = 0.0) -> None:
        """The mass in water at the gripper [kg], as the world has it (none once dropped)."""
        if self.payload_dropped:
            mass_in_water = inertial_mass = 0.0
        if mass_in_water != self.plant.payload.mass_in_water:
            self.plant.set_payload(Payload(mass_in_water, inertial_mass))
            if self._native is not None:
                self._compiled_body(self._native)

    def step(self, dt: float, n: int = 1) -> None:
        """Advance everything by n steps of dt [s], each: cable tensions at the current pose,
        thrust lag, the rigid body, then the reels."""
        if self._native is None:
            for _ in range(n):
                self._step_python(dt)
            return
        p, w, th = self.plant, self.winches, self.thrusters
        q = configuration(p.oMb)
        p.t = self._native.step(
            n, dt, p.t, q, p.nu, p.nu_dot, w.paid_out, w.speed, w.tension, w._last_geometric,
            w._geometric_rate, w.mode, w.length_cmd, w.tension_cmd, w.broken, w.slipped,
            th.force, th.command, th.efficiency, th.failed)
        p.oMb = pin.XYZQUATToSE3(q)

    def _step_python(self, dt: float) -> None:
        m = self.model.m
        geometric = self._geometry()
        tension = self.winches.compute_tension(geometric, dt)
        force = self.thrusters.step(dt)
        self.plant.step(dt, self._W[:, :m] @ tension + self._W[:, m:] @ force)
        self.winches.step(dt)

    def measure(self) -> Measurements:
        p, w = self.plant, self.winches
        if self._sensor_model is None:  # the sensors' Python specification
            R, rate = self.sensors.imu(p.oMb, p.nu[3:])
            if self.dead_imu:
                R, rate = np.full((3, 3), np.nan), np.full(3, np.nan)
            encoders = self.sensors.encoders(w.paid_out + self._encoder_offset)
            encoders[self.dead_encoders] = np.nan
            load_cells = self.sensors.load_cells(self._cell_scale * w.tension + self._cell_bias)
            load_cells[self.dead_load_cells] = np.nan
            depth = self.sensors.depth(float(p.oMb.translation[2]))
        else:  # compiled (native/sensors.hpp): the same normals, the same numbers
            encoders, load_cells, R, rate, depth = _native.measure(
                self._sensor_model, self.sensors.standard_normals(self._sensor_model.normals),
                p.oMb.rotation, p.nu[3:], w.paid_out, w.tension, float(p.oMb.translation[2]),
                self.dead_encoders, self.dead_load_cells, self.dead_imu)
        return Measurements(
            t=p.t, encoders=encoders, load_cells=load_cells, imu_rotation=R, imu_rate=rate,
            depth=math.nan if self.dead_depth else depth, true_pose=p.oMb.copy(), true_twist=p.twist_world,
            true_tensions=w.tension.copy(), true_thrusts=self.thrusters.force.copy())

"""The range of every scalar number a node declares: what `ros2 param describe` shows, and
what rclpy refuses outside of (from the file at start too, or from `ros2 param set`).

This table is the one place a bound is written. `nodes.common.declare` looks a number's
range up here, and refuses to declare one that has none: a new numeric parameter cannot ship
without its range. The core's own checks (a ModelError naming the field and the value), which
are the rule where rclpy is not in the way (the offline loader, `--set`), take their upper
bound from here too (`model.positive_parameter`), so the two cannot drift apart. A parameter
whose value is "-1 for none" has -1 as its low end. Arrays have no range in ROS 2; the core
checks them.

No rclpy, and no import of the suite's own modules: every core may read it.
"""

from __future__ import annotations

#: The largest QP weight accepted: beyond it the QP's conditioning (with weights of 1 next to
#: it) no longer gives a usable solution in double precision.
MAX_WEIGHT = 1e12
#: The largest mass in water at the gripper the suite takes [kg]: ten times what the four
#: 1 kN cables can lift, so every physical payload (one beyond capacity included, which the
#: controller abandons safely) is accepted and nonsense (1e9 kg, which turned the simulation
#: to NaN) is not.
MAX_PAYLOAD_KG = 1.0e4

#: The largest time a node waits for or runs anything [s] (a day).
DAY = 86400.0

RANGES: dict[str, tuple[float, float]] = {
    # the shared model's scalars (a per-actuator list, where one is allowed, has none)
    'vehicle.mass': (0.0, 1e5),                 # [kg]
    'vehicle.displaced_mass': (0.0, 1e5),       # [kg]
    'cables.tension_min': (0.0, 1e5),           # [N]
    'cables.tension_max': (0.0, 1e5),           # [N]
    # (a calibration's: within what any survey, drum or load cell could be off by)
    'cables.encoder_offsets': (-1.0, 1.0),      # [m]
    'cables.load_cell_bias': (-1e3, 1e3),       # [N]
    'cables.load_cell_scale': (0.5, 2.0),       # [-]
    'imu.heading_offset': (-3.1416, 3.1416),    # [rad]
    'thrusters.force_min': (-1e4, 0.0),         # [N]
    'thrusters.force_max': (0.0, 1e4),          # [N]
    'environment.gravity': (0.0, 30.0),         # [m/s^2]
    'environment.water_density': (0.0, 3000.0),  # [kg/m^3]
    'environment.surface_height': (-1e4, 1e4),  # [m] in the world frame
    'environment.surface_pressure': (0.0, 1e7),  # [Pa]
    # allocator_node
    'rate': (0.0, 2000.0),                      # [Hz] (trajectory_node: at most 1000)
    'input_timeout': (0.0, 10.0),               # [s]
    'command_max_age': (0.0, 10.0),             # [s]
    'capacity_rate': (0.0, 100.0),              # [Hz]; 0: not published
    'allocation.cable_weight': (0.0, MAX_WEIGHT),
    'allocation.thruster_weight': (0.0, MAX_WEIGHT),
    'allocation.slack_weight': (1.0, MAX_WEIGHT),
    'allocation.slack_weight_best_effort': (1.0, MAX_WEIGHT),
    'allocation.smoothing_weight': (0.0, MAX_WEIGHT),
    'allocation.wrench_tolerance': (0.0, 100.0),  # [N, N m]
    'control.disturbance_bandwidth': (0.0, 50.0),  # [rad/s]
    'control.max_approach_speed': (0.0, 2.0),   # [m/s]
    'control.max_approach_rate': (0.0, 3.0),    # [rad/s]
    'control.max_cable_speed': (0.0, 5.0),      # [m/s]
    'control.weigh_settle': (0.0, 60.0),        # [s]
    'safety.proof_tension': (0.0, 500.0),       # [N]
    'safety.imu_out_tension': (0.0, 500.0),     # [N]
    'safety.check_period': (0.0, 60.0),         # [s]
    'safety.drop_fraction': (0.0, 0.9),         # [-]
    'safety.drop_time': (0.0, 60.0),            # [s]
    # allocator_node's actuator monitor (read-only)
    'health.detection_time': (0.0, 10.0),       # [s]
    'health.cable_min_command': (0.0, 1e4),     # [N]
    'health.cable_loss_fraction': (0.0, 0.99),  # [-]
    'health.thrust_tolerance': (0.0, 100.0),    # [N]
    'health.thrust_tolerance_fraction': (0.0, 1.0),  # [-]
    'health.thrust_settle_time': (0.0, 10.0),   # [s]
    'health.thruster_time_constant': (0.0, 5.0),  # [s]
    'health.abort_time': (0.0, 60.0),           # [s]
    'health.abort_force_tolerance': (0.0, 1e4),  # [N]
    'health.abort_moment_tolerance': (0.0, 1e3),  # [N m]
    'health.abort_position_error': (0.0, 10.0),  # [m]
    'health.arming_time': (0.0, 60.0),          # [s]
    'health.telemetry_latency': (0.0, 2.0),     # [s]
    'health.max_gap': (0.0, 2.0),               # [s]
    'health.sample_timeout': (0.0, 10.0),       # [s]
    'health.take_up_time': (0.0, 60.0),         # [s]
    'health.retest_time': (0.0, 3600.0),        # [s]
    'health.recovery_time': (0.0, 60.0),        # [s]
    'health.thruster_probe_force': (0.0, 100.0),  # [N]
    # estimator_node
    'pose_rate': (0.0, 2000.0),                 # [Hz]
    'twist_cutoff': (0.0, 1000.0),              # [Hz]
    'estimator.encoder_sigma': (0.0, 0.1),      # [m]
    'estimator.geometry_sigma': (0.0, 0.1),     # [m]
    'estimator.load_cell_sigma': (0.0, 1000.0),  # [N]
    'estimator.thrust_sigma': (0.0, 100.0),     # [N]
    'estimator.force_sigma': (0.0, 1e4),        # [N]
    'estimator.moment_sigma': (0.0, 1e3),       # [N m]
    'estimator.imu_sigma': (0.0, 0.5),          # [rad]
    'estimator.depth_sigma': (0.0, 1.0),        # [m]
    'estimator.imu_gate': (0.0, 3.1416),        # [rad]
    'estimator.depth_gate': (0.0, 20.0),        # [m]
    'estimator.axial_stiffness': (0.0, 1e12),   # cable EA [N]
    'estimator.slack_tension': (0.0, 1000.0),   # [N]
    'estimator.tolerance': (0.0, 1.0),          # [-]
    'estimator.ill_conditioned': (1.0, 1e16),   # condition number [-]
    'estimator.max_position_sigma': (0.0, 10.0),  # [m]
    'estimator.max_iterations': (1, 1000),
    'state_filter.accel_noise': (0.0, 100.0),   # [m/s^2 / sqrt(Hz)]
    'state_filter.bias_noise': (0.0, 1e4),      # [N / sqrt(Hz)]
    'state_filter.min_sigma': (0.0, 1.0),       # [m]
    'state_filter.rate_sigma': (0.0, 10.0),     # [rad/s]
    # trajectory_node
    'arrival_timeout': (0.0, 600.0),            # [s]
    'exit_after_mission': (-1.0, DAY),          # [s]; -1: never
    'mission.tolerance': (0.0, 1.0),            # [m]
    'mission.settle_speed': (0.0, 1.0),         # [m/s]
    'mission.settle_time': (0.0, 60.0),         # [s]
    'mission_payload_kg': (-1.0, MAX_PAYLOAD_KG),  # [kg]; -1: the file's
    'mission_start_delay': (0.0, DAY),          # [s]
    'path_points': (2, 10000),
    'trajectory.max_linear_velocity': (0.0, 5.0),       # [m/s]
    'trajectory.max_angular_velocity': (0.0, 6.3),      # [rad/s]
    'trajectory.max_linear_acceleration': (0.0, 10.0),  # [m/s^2]
    'trajectory.max_angular_acceleration': (0.0, 20.0),  # [rad/s^2]
    'trajectory.min_duration': (0.0, DAY),      # [s]
    'workspace.max_roll_pitch': (0.0, 1.5708),  # [rad]
    'goal_2d.depth': (-1.0, 100.0),             # [m]; negative: keep the current
    # mock_hardware_node
    'publish_rate': (0.0, 10000.0),             # [Hz]
    'command_timeout': (0.0, 60.0),             # [s]
    'lockstep_timeout': (0.0, 60.0),            # [s]
    'real_time_factor': (0.0, 1000.0),          # [-]; 0: as fast as the graph goes
    'clock_subscribers': (0, 1000),
    'sim_duration': (0.0, DAY),                 # [s]; 0: never exits
    'sim.dt': (0.0, 0.01),                      # [s]
    'sim.control_rate': (0.0, 10000.0),         # [Hz]
    'sim.settle_time': (0.0, DAY),              # [s]
    'sim.floor_z': (-100.0, 100.0),             # [m]
    'sim.wave_period': (0.0, DAY),              # [s]
    'sim.thruster_time_constant': (0.0, 10.0),  # [s]
    'sim.thruster_deadband': (0.0, 100.0),      # [N]
    'sim.cable_axial_stiffness': (0.0, 1e12),   # cable EA [N]
    'sim.cable_damping_ratio': (0.0, 10.0),     # [-]
    'sim.winch_bandwidth': (0.0, 1e4),          # [rad/s]
    'sim.winch_max_speed': (0.0, 10.0),         # [m/s]
    'sim.winch_max_acceleration': (0.0, 100.0),  # [m/s^2]
    'sim.winch_slack_margin': (0.0, 10.0),      # [m]
    'sim.winch_overload': (0.0, 10.0),          # [-] of tension_max
    'sim.noise.encoder_resolution': (0.0, 0.1),  # [m]
    'sim.noise.encoder_noise': (0.0, 0.1),      # [m]
    'sim.noise.load_cell_noise': (0.0, 1000.0),  # [N]
    'sim.noise.load_cell_bias': (-1000.0, 1000.0),  # [N]
    'sim.noise.imu_angle_noise': (0.0, 0.5),    # [rad]
    'sim.noise.imu_rate_noise': (0.0, 10.0),    # [rad/s]
    'sim.noise.depth_noise': (0.0, 1.0),        # [m]
    'sim.noise.seed': (0, 2**31 - 1),
    # recorder_node
    'discovery_period': (0.0, 60.0),            # [s]
    'flush_period': (0.0, 3600.0),              # [s]
}


def range_of(name: str) -> tuple[float, float] | None:
    """[low, high] of the scalar number `name` (None: not one of the nodes' numbers)."""
    return RANGES.get(name)


def upper(name: str) -> float:
    """The high end of `name`'s range (inf: it has none)."""
    bounds = RANGES.get(name)
    return float(bounds[1]) if bounds else float('inf')

"""Actuator models behind the mock hardware: T200 thrusters and cable winches.

Numbers the paper does not give are ours and marked assumed in config/lirmm_pool.yaml
(`sim.*`): the T200's lag and deadband, the winches' bandwidth, speed and acceleration limits,
and the cables' axial stiffness EA.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hct_rov_control.model import HctRovModel, positive_parameter

FloatArray = np.ndarray

MODE_TENSION, MODE_LENGTH, MODE_HOLD, MODE_SLACK = 0, 1, 2, 3  # as hct_rov_msgs/WinchCommand


@dataclass(frozen=True)
class ThrusterSettings:
    time_constant: float = 0.05   #: first-order lag [s]
    deadband: float = 0.5         #: |command| below this gives no thrust [N]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'ThrusterSettings':
        return ThrusterSettings(positive_parameter(params, 'sim.thruster_time_constant', 0.05),
                                positive_parameter(params, 'sim.thruster_deadband', 0.5, allow_zero=True))


class Thrusters:
    """p T200s: deadband, saturation at force_min..force_max, first-order lag, stuck-at-zero."""

    def __init__(self, model: HctRovModel, settings: ThrusterSettings | None = None,
                 efficiency: FloatArray | None = None) -> None:
        self.model = model
        self.settings = settings or ThrusterSettings()
        #: real thrust / command per thruster (a fouled propeller, a low battery): the ESC
        #: still reports the commanded force, since it only knows the RPM it was asked for
        self.efficiency = np.ones(model.p) if efficiency is None else np.asarray(efficiency, float)
        self.force = np.zeros(model.p)
        self.command = np.zeros(model.p)
        self.failed = np.zeros(model.p, dtype=bool)

    def set_command(self, forces: FloatArray) -> None:
        f = np.asarray(forces, dtype=float)
        # A NaN command is no thrust, never NaN thrust. (minimum/maximum: np.clip's dispatch
        # costs more than the clipping, at the command rate.)
        f = np.where(np.isfinite(f) & (np.abs(f) >= self.settings.deadband), f, 0.0)
        self.command = np.minimum(np.maximum(f, self.model.thrusters.force_min),
                                  self.model.thrusters.force_max)

    def fail(self, index: int) -> None:
        """Thruster `index` (0-based) stops for good."""
        self.failed[index] = True

    def step(self, dt: float) -> FloatArray:
        alpha = 1.0 - math.exp(-dt / self.settings.time_constant)
        self.force += alpha * (self.command - self.force)
        self.force[self.failed] = 0.0
        return self.force if self._nominal else self.force * self.efficiency

    @property
    def _nominal(self) -> bool:
        return bool(np.all(self.efficiency == 1.0))


#: The speed a loose drum may meet its taut cable at, at most [m/s].
TAKE_UP_SPEED = 0.05


@dataclass(frozen=True)
class WinchSettings:
    axial_stiffness: float = 1.2e6   #: EA of the cable [N] (4 mm Dyneema-like)
    damping_ratio: float = 0.02      #: cable damping as a fraction of critical (per metre) [-]
    bandwidth: float = 20.0          #: tension/length loop bandwidth [Hz]
    max_speed: float = 0.5           #: reel speed limit [m/s]
    max_acceleration: float = 2.0    #: reel acceleration limit [m/s^2]
    slack_margin: float = 0.2        #: cable paid out beyond the distance in slack mode [m]
    #: a driven drum (tension or length mode) yields at tension_max (1 + overload) [-]
    overload: float = 0.25

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'WinchSettings':
        d = WinchSettings()
        return WinchSettings(
            positive_parameter(params, 'sim.cable_axial_stiffness', d.axial_stiffness),
            positive_parameter(params, 'sim.cable_damping_ratio', d.damping_ratio, allow_zero=True),
            positive_parameter(params, 'sim.winch_bandwidth', d.bandwidth),
            positive_parameter(params, 'sim.winch_max_speed', d.max_speed),
            positive_parameter(params, 'sim.winch_max_acceleration', d.max_acceleration),
            positive_parameter(params, 'sim.winch_slack_margin', d.slack_margin),
            positive_parameter(params, 'sim.winch_overload', d.overload, allow_zero=True))


class Winches:
    """m winches, each reeling an elastic cable that can only pull.

    The state of winch i is its paid-out (unstretched) length L_i [m] and reel speed [m/s].
    The tension is EA (l_i - L_i) / L_i plus a little damping when the cable is stretched
    (l_i > L_i, l_i the anchor-attachment distance) and exactly zero otherwise: a cable paid
    out past the geometric distance goes slack. Modes, as in hct_rov_msgs/WinchCommand:
    tension (track the commanded tension within the bandwidth), length (servo L to the
    commanded length), hold (lock the drum; the brake slips at the cable's `tension_max`; a
    driven drum yields at `tension_max` (1 + `overload`)),
    slack (free-spool: `slack_margin` of cable beyond the distance, so the cable carries
    nothing).
    """

    def __init__(self, model: HctRovModel, lengths: FloatArray,
                 settings: WinchSettings | None = None) -> None:
        self.model = model
        self.settings = settings or WinchSettings()
        self.paid_out = np.asarray(lengths, dtype=float).copy()
        self.speed = np.zeros(model.m)
        self.mode: np.ndarray = np.full(model.m, MODE_HOLD)
        self.length_cmd = self.paid_out.copy()
        self.tension_cmd: np.ndarray = np.zeros(model.m)
        self.tension: np.ndarray = np.zeros(model.m)
        self.broken = np.zeros(model.m, dtype=bool)
        self.slipped = np.zeros(model.m, dtype=bool)  #: drum free-spools whatever the command
        self._geometric_rate = np.zeros(model.m)
        self._last_geometric: FloatArray | None = None
        self._masks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def set_command(self, modes, lengths, tensions) -> None:
        modes = np.asarray(modes, dtype=int)
        lengths = np.asarray(lengths, dtype=float)
        tensions = np.asarray(tensions, dtype=float)
        bad = ~np.isfinite(lengths) | ~np.isfinite(tensions) | (modes < MODE_TENSION) | \
            (modes > MODE_SLACK)
        clipped = np.minimum(np.maximum(tensions, 0.0), self.model.cables.tension_max)
        self._masks = None
        if not bad.any():  # the usual case, at the command rate: no np.where to pay for
            self.mode, self.length_cmd, self.tension_cmd = modes.copy(), lengths.copy(), clipped
            return
        # A malformed entry holds that winch rather than doing something unspecified.
        self.mode = np.where(bad, MODE_HOLD, modes)
        self.length_cmd = np.where(bad, self.paid_out, lengths)
        self.tension_cmd = np.where(bad, 0.0, clipped)

    def hold(self) -> None:
        self.mode[:] = MODE_HOLD
        self._masks = None

    def commanded(self) -> None:
        """The commands changed in place (the compiled `set_command`): the modes' masks with
        them."""
        self._masks = None

    def _mode_masks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        # Modes change at the command rate, the reels step at the plant rate: cache the masks.
        if self._masks is None:
            m = np.where(self.slipped, MODE_SLACK, self.mode)
            self._masks = (m == MODE_TENSION, m == MODE_LENGTH, m == MODE_SLACK, m == MODE_HOLD)
        return self._masks

    def break_cable(self, index: int) -> None:
        self.broken[index] = True

    def slip(self, index: int) -> None:
        """Winch `index` fails free (a sheared drum key, a released brake): from now on its drum
        free-spools as in slack mode, so the intact cable goes slack and stays so."""
        self.slipped[index] = True
        self._masks = None

    def compute_tension(self, geometric: FloatArray, dt: float) -> FloatArray:
        """Tensions [N] for the given anchor-attachment distances [m]."""
        s = self.settings
        if self._last_geometric is None:
            self._last_geometric = geometric.copy()
        stretch = geometric - self.paid_out
        self._geometric_rate = (geometric - self._last_geometric) / dt
        rate = self._geometric_rate - self.speed
        self._last_geometric = geometric.copy()
        k = s.axial_stiffness / np.maximum(self.paid_out, 1e-3)
        # Damping as a fraction of the critical value for the vehicle's mass on this spring.
        c = 2.0 * s.damping_ratio * np.sqrt(k * self.model.vehicle.mass)
        tension = np.where(stretch > 0.0, np.maximum(k * stretch + c * rate, 0.0), 0.0)
        # Hold: the brake slips at the cable's rated tension, so a vehicle moving when the
        # drums lock is stopped without overloading a cable (a rigid lock took a cable to
        # 1.5 kN on its 1 kN rating: 250 kg moving at 0.3 m/s). A driven drum (tension or
        # length mode) is back-driven at its peak torque, `overload` above the rating: a
        # vehicle driven faster than the winches pay out is not held at any tension (a
        # fuzzed run measured 3.9 kN, a broken cable under 250 kg 1.66 kN on the others).
        hold = self._mode_masks()[3]
        rating = self.model.cables.tension_max * np.where(hold, 1.0, 1.0 + s.overload)
        slipping = tension > rating
        if slipping.any():
            tension = np.where(slipping, rating, tension)
            self.paid_out = np.where(slipping, np.maximum(
                self.paid_out, self.initial_lengths(geometric, rating, s)), self.paid_out)
        tension[self.broken] = 0.0
        self.tension = tension
        return tension

    def step(self, dt: float) -> None:
        """Advance the reels by dt [s] toward their commands."""
        s = self.settings
        wc = 2.0 * math.pi * s.bandwidth
        tension_mode, length_mode, slack_mode, hold_mode = self._mode_masks()
        # Tension control, as a torque-controlled drum does it: follow the cable's own motion
        # (the rate of the anchor-attachment distance) and correct the tension error at the
        # loop bandwidth (dT/dt = k (dl/dt - dL/dt) = -wc (T - T_cmd)).
        k = s.axial_stiffness / np.maximum(self.paid_out, 1e-3)
        wanted = np.where(tension_mode,
                          self._geometric_rate + (self.tension - self.tension_cmd) * wc / k,
                          np.where(length_mode, wc * (self.length_cmd - self.paid_out), 0.0))
        if self._last_geometric is not None:
            # A slack cable in tension mode: the drum has no load to push against, so its
            # torque spins it up toward full speed until the cable is taut again (without this
            # the tension loop's gain, tuned for a stretched cable, took 25 s to take up 0.2 m).
            # It slows down as the slack closes, so as to meet the taut cable nearly at rest
            # (at 1 cm/s, which also takes up a cable that is just not taut). It never reels
            # in faster than it could slow to TAKE_UP_SPEED within the slack left:
            # chasing a vehicle that rises and then stops (a load let go of) snapped the
            # cable taut at 0.3 m/s, and each snap threw the vehicle up again; without the
            # margin a vehicle drifting toward the anchor kept the cable just slack.
            slack = self.paid_out - self._last_geometric
            loose = tension_mode & (slack >= 0.0) & ~self.broken
            closing = np.maximum(np.sqrt(2.0 * s.max_acceleration * np.maximum(slack, 0.0)),
                                 0.01)
            # (At half the drum's deceleration: the other half is the margin for the step.)
            stoppable = np.sqrt(TAKE_UP_SPEED**2 + s.max_acceleration * np.maximum(slack, 0.0))
            wanted = np.where(loose, np.maximum(self._geometric_rate - closing, -stoppable),
                              wanted)
        wanted = np.minimum(np.maximum(wanted, -s.max_speed), s.max_speed)
        step = s.max_acceleration * dt
        speed = self.speed + np.minimum(np.maximum(wanted - self.speed, -step), step)
        speed[hold_mode | slack_mode] = 0.0
        self.speed = speed
        self.paid_out = np.maximum(self.paid_out + speed * dt, 0.01)
        if self._last_geometric is not None and slack_mode.any():
            # Slack: the brake is off and the drum free-spools, so the cable never holds the
            # vehicle back; it keeps `slack_margin` beyond the distance.
            free = np.maximum(self.paid_out, self._last_geometric + s.slack_margin)
            self.paid_out = np.where(slack_mode, free, self.paid_out)

    @staticmethod
    def initial_lengths(geometric: FloatArray, tensions: FloatArray,
                        settings: WinchSettings) -> FloatArray:
        """Paid-out lengths that give `tensions` at the distances `geometric`."""
        # T = EA (l - L) / L  =>  L = l EA / (EA + T)
        return geometric * settings.axial_stiffness / (settings.axial_stiffness + tensions)

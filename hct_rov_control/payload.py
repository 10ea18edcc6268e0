"""The payload's mass in water, weighed with the load cells at each attach or detach.

While the plan transfers an object's weight (its payload ramp, `Reference.payload_fraction`
strictly between 0 and 1) and for `weigh_settle` after, the controller locks the winch drums
(MODE_HOLD): the cables are then stiff (EA/L, about 3e5 N/m each), the vehicle stays within
millimetres, and the load cells read the new weight directly. The vertical force the
actuators exert,

    A_z = sum_i t_i u_i,z + sum_j f_j (R d_j)_z      (load cells t, ESC thrusts f),

is low-passed (`weigh_time_constant`); its change since the weigh began, divided by g, is
the change of the mass at the gripper. Whatever the model gets wrong that does not change
during the weigh (trim, a load-cell bias, the COM) cancels in the difference. Out of the weigh
the estimate follows the disturbance observer's vertical force (hct_rov_control.disturbance),
so a payload that floods or sheds mass later is seen too; in rov mode (no cables to lock) the
observer alone weighs it.

The estimate replaces the plan's payload in the control law from the first weigh on: the
mission's `payload_kg` is only a prior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hct_rov_control.kinematics import actuator_wrench_at
from hct_rov_control.model import HctRovModel
from hct_rov_control.records import fast_init

FloatArray = np.ndarray
#: The share of the object's weight a weigh must see move before it scales it to the whole.
MIN_SHARE = 0.2


@fast_init
@dataclass(frozen=True)
class PayloadEstimate:
    """mass_in_water [kg] and its 1-sigma [kg] at t [s]; source "plan" (the prior, before any
    event), "load_cells" (a weigh hold), "load_cells+observer" (the last weigh plus the
    observer's drift since), "observer" (no weigh: rov mode) or "lost" (the object fell off:
    every cable freed at once); weighing: in a weigh hold."""

    t: float
    mass_in_water: float
    sigma: float
    source: str
    weighing: bool


class PayloadIdentifier:
    """Weigh holds and the running estimate of the mass in water at the gripper.

    Args:
        model: the vehicle.
        settle: time the weigh hold lasts after the plan's ramp ends [s].
        time_constant: low-pass of the actuators' vertical force [s].
        load_cell_sigma: one load cell's noise [N], for the estimate's sigma.
    """

    def __init__(self, model: HctRovModel, settle: float = 0.5, time_constant: float = 0.1,
                 load_cell_sigma: float = 2.0) -> None:
        self.model = model
        self.settle = settle
        self.time_constant = time_constant
        self.load_cell_sigma = load_cell_sigma
        self._force: float | None = None       #: low-passed A_z [N]
        self._last_t: float | None = None
        self._fraction = 0.0
        self._changed_at = -math.inf            #: when the plan's fraction last moved [s]
        #: (A_z [N], mass [kg], plan's share) when the weigh began
        self._base: tuple[float, float, float] | None = None
        self._share = 0.0             #: the plan's share, low-passed as the force is
        self._observer_z0 = 0.0   #: the observer's vertical force at the last weigh [N]
        self.object_kg: float | None = None  #: the whole object, as weighed [kg]
        self.estimate = PayloadEstimate(0.0, 0.0, 0.0, 'plan', False)

    def weighing(self, t: float, fraction: float) -> bool:
        """Whether the drums are to be locked at t [s] for the plan's `fraction` (negative: the
        plan has no payload events)."""
        if fraction >= 0.0 and fraction != self._fraction:
            self._changed_at = t
            self._fraction = fraction
        return 0.0 < fraction < 1.0 or t - self._changed_at < self.settle + 1e-9

    def update(self, t: float, prior_kg: float | None, fraction: float, oMb: pin.SE3,
               tensions: FloatArray | None, thrusts: FloatArray, observer_z: float,
               cables_locked: bool) -> PayloadEstimate:
        """The estimate at t [s].

        Args:
            prior_kg: the plan's mass in water at this instant [kg] (None: unknown).
            fraction: the plan's share of the object's weight at the gripper (negative: none).
            oMb: the estimated pose.
            tensions: the load cells [N] (m,), None when stale.
            thrusts: the ESC-reported (or commanded) thrusts [N] (p,).
            observer_z: the disturbance observer's vertical force [N].
            cables_locked: the drums are locked for this weigh (hct mode, load cells fresh).
        """
        g = self.model.gravity
        weighing = self.weighing(t, fraction)
        force = self._vertical_force(oMb, tensions, thrusts) if tensions is not None else None
        if force is not None:
            # The plan's share through the same low-pass as the force: a ramp then lags both
            # alike, and their ratio has no lag bias.
            dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
            alpha = 1.0 if self._force is None else 1.0 - math.exp(-dt / self.time_constant)
            share = max(fraction, 0.0)
            self._force = force if self._force is None else self._force + alpha * (force - self._force)
            self._share += alpha * (share - self._share)
            self._last_t = t
        if weighing and cables_locked and self._force is not None:
            if self._base is None:  # the weight held, and the plan's share, as the lock began
                # (the drums may lock late in the ramp, the vehicle still moving before)
                self._base = (self._force, self.feedforward(prior_kg, self._share), self._share)
            force0, mass0, share0 = self._base
            mass = max(0.0, mass0 + (self._force - force0) / g)
            if abs(self._share - share0) >= MIN_SHARE:
                # The whole object: the change weighed over the share of it that moved.
                self.object_kg = max(0.0, (mass - mass0) / (self._share - share0))
            # Two low-passed sums of m load cells, each with about dt / (2 tau) of the noise.
            sigma = math.sqrt(self.model.m * 0.01 / self.time_constant) * \
                self.load_cell_sigma / g
            self._observer_z0 = observer_z
            self.estimate = PayloadEstimate(t, mass, sigma, 'load_cells', True)
            return self.estimate
        self._base = None
        if self.object_kg is None and fraction <= 0.0:
            # Before any weight moved, what the observer finds is the vehicle's, not the object's.
            self._observer_z0 = observer_z
        # Pulling down (negative observer force) means heavier than the feedforward.
        drift = -(observer_z - self._observer_z0) / g
        mass = max(0.0, self.feedforward(prior_kg, fraction) + drift)
        source = 'plan' if self.object_kg is None and fraction <= 0.0 else (
            'observer' if self.object_kg is None else 'load_cells+observer')
        self.estimate = PayloadEstimate(t, mass, self.estimate.sigma if self.object_kg
                                        is not None else 0.0, source, weighing)
        return self.estimate

    def lost(self, t: float, observer_z: float) -> None:
        """The object fell off at t [s] (the monitor saw every cable freed at once): nothing
        is carried from now on, whatever the plan says, until a weigh finds otherwise; the
        observer's vertical force [N] now is the new zero of its drift."""
        self.object_kg = 0.0
        self._base = None
        self._observer_z0 = observer_z
        self.estimate = PayloadEstimate(t, 0.0, self.estimate.sigma, 'lost', False)

    def feedforward(self, prior_kg: float | None, fraction: float) -> float:
        """The mass the control law carries [kg]: the weighed object's share (`fraction` of
        it, the plan's ramp), else the plan's prior.

        The observer's drift is not in it: the observer feeds its own estimate forward, and
        counting it twice would double the correction."""
        if self.object_kg is not None and fraction >= 0.0:
            return self.object_kg * fraction
        if self._base is not None and self.estimate.weighing:
            return self.estimate.mass_in_water  # early in a weigh: what the cells read now
        return prior_kg or 0.0

    def _vertical_force(self, oMb: pin.SE3, tensions: FloatArray, thrusts: FloatArray) -> float | None:
        """What the cables and thrusters lift [N]; None when a reading is not finite."""
        force = float(actuator_wrench_at(self.model, oMb.translation, oMb.rotation, tensions,
                                         thrusts)[2])
        return force if math.isfinite(force) else None

"""The mission supervisor: what a fault means at each phase of a payload's handling (no rclpy).

The plan says when the gripper takes an object (its attach ramp, `payload_fraction` from 0 to
1) and when it lets go (a detach ramp). The supervisor decides whether the vehicle may take
it, or keep it, with the actuators it still has, by the capacity model
(hct_rov_control.capacity) at the pose controlled on, with the disturbance box
`capacity.margin`:

- **empty** (before the grasp): at the first instant of an attach ramp, an object whose mass
  in water is beyond what the healthy actuators hold here is refused: the gripper stays open,
  the mission flies on empty (`grasp_refused`);
- **grasping** (the ramp and its weigh hold): a fault found now, or a weigh that finds the
  object heavier than the plan said, that leaves it beyond capacity lets go of it before its
  weight has come on (`grasp_refused`);
- **holding** (carrying it): a fault that leaves the object beyond capacity lets go of it at
  once (`released`), and the control law drops its weight from the feedforward at the same
  instant (no jump);
- with `safety.overload_response: hold` the supervisor neither refuses nor lets go: beyond
  capacity the mission is abandoned and the pose held with what is left (the paper's
  controller; where the rest cannot carry the object, the vehicle sinks with it);
- an object that falls off on its own is `dropped`: heavy, every cable goes slack at once
  (the actuator monitor's `load_lost`); light, the cables stay taut, and the payload estimate
  (the weigh, then the disturbance observer's drift) falls below `safety.drop_fraction` of
  the object for `safety.drop_time` (the plan's object, or the weighed one when the plan has
  none; objects under DROP_MIN_KG are not watched).

A cable commanded below `health.cable_min_command` cannot be judged (its load cell reads
noise). In hct mode every cable is kept at least at `safety.proof_tension`, so that a cable
that broke on the way down is found before the grasp, and one lost under a light object is
found at once (at 5 N its load cell reads noise, and at 20 N a cable broken in the grasp was
mistaken for the one opposite it, thrown slack by the break).
While the IMU is out of the estimate, every cable is kept at `safety.imu_out_tension`: the
kinetostatics then find the orientation from the cables alone, which at a few newtons they
cannot.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from hct_rov_control.arrays import Vector
from hct_rov_control.capacity import LiveCapacity, margin_box
from hct_rov_control.exceptions import ModelError
from hct_rov_control.model import HctRovModel, positive_parameter

RESPONSES = ('release', 'hold')
DROP_MIN_KG = 2.0  #: an object lighter than this in water [kg] is not watched for a drop


class Gripper(str, Enum):
    """What the gripper does with the plan's object."""

    EMPTY = 'empty'                  #: no object (before a grasp, after a detach)
    HOLDING = 'holding'              #: grasping or carrying it
    REFUSED = 'grasp_refused'        #: the suite refused it: the gripper stays open
    RELEASED = 'released'            #: the suite let go of it while carrying
    DROPPED = 'dropped'              #: it fell off on its own


#: The gripper states in which the object is not carried, whatever the plan says.
NOT_CARRIED = (Gripper.REFUSED, Gripper.RELEASED, Gripper.DROPPED)


@dataclass(frozen=True)
class SupervisorSettings:
    overload_response: str = 'release'   #: "release" or "hold"
    proof_tension: float = 25.0          #: cable floor while empty in hct mode [N]
    imu_out_tension: float = 50.0        #: cable floor while the IMU is out [N]
    check_period: float = 1.0            #: capacity re-checked at least this often [s]
    drop_fraction: float = 0.3           #: the estimate's share of the object below which...
    drop_time: float = 1.0               #: ... for this long [s], it has fallen off
    margin: tuple[float, ...] = (0.0,) * 6  #: the disturbance box [N, N m]

    @staticmethod
    def from_parameters(params: Mapping[str, Any]) -> 'SupervisorSettings':
        """`safety.*` and `capacity.margin`.

        Raises:
            ModelError: naming the first bad parameter and its value.
        """
        d = SupervisorSettings()
        response = params.get('safety.overload_response', d.overload_response)
        if response not in RESPONSES:
            raise ModelError('safety.overload_response', response,
                             f'expected one of {", ".join(RESPONSES)}')
        margin = params.get('capacity.margin', d.margin)
        try:
            box = tuple(float(v) for v in margin_box(margin))
        except ModelError as exc:
            raise ModelError('capacity.margin', margin, exc.reason) from None
        return SupervisorSettings(
            response,
            positive_parameter(params, 'safety.proof_tension', d.proof_tension,
                               allow_zero=True),
            positive_parameter(params, 'safety.imu_out_tension', d.imu_out_tension,
                               allow_zero=True),
            positive_parameter(params, 'safety.check_period', d.check_period),
            positive_parameter(params, 'safety.drop_fraction', d.drop_fraction),
            positive_parameter(params, 'safety.drop_time', d.drop_time),
            box)


@dataclass(frozen=True)
class Decision:
    """kind "grasp_refused", "release" or "dropped", at t [s], why (with the figures)."""

    kind: str
    t: float
    reason: str


def supervisor_parameters() -> list[tuple[str, Any, str]]:
    """(name, default, description) of the supervisor's parameters, as a node declares them."""
    d = SupervisorSettings()
    return [
        ('safety.overload_response', d.overload_response, 'An object beyond the capacity of '
         'the healthy actuators: "release" refuses it at the grasp and lets go of it while '
         'carrying (the tensions drop at the same instant); "hold" never does, and holds the '
         'pose with what is left (the paper\'s controller).'),
        ('safety.proof_tension', d.proof_tension, 'Cable floor in hct mode, so that a broken '
         'cable is found before the grasp and under a light object [N]; 0: the model\'s '
         'tension_min.'),
        ('safety.imu_out_tension', d.imu_out_tension, 'Cable floor while the IMU is out of the '
         'estimate [N]; 0: the model\'s tension_min.'),
        ('safety.check_period', d.check_period, 'The capacity is re-checked at least this often '
         'while an object is held [s], and at once on a fault.'),
        ('safety.drop_fraction', d.drop_fraction, 'A held object whose estimated mass stays '
         'below this share of the expected one for safety.drop_time has fallen off.'),
        ('safety.drop_time', d.drop_time, 'How long the estimate stays low before the object '
         'is taken as fallen off [s].'),
    ]


class Supervisor:
    """The gripper's state machine on the capacity model.

    Args:
        model: the vehicle and pool.
        settings: the response and the floors.
    """

    def __init__(self, model: HctRovModel, settings: SupervisorSettings | None = None) -> None:
        self.model = model
        self.settings = settings or SupervisorSettings()
        self.capacity = LiveCapacity(model, self.settings.margin)
        self.gripper = Gripper.EMPTY
        self.decision: Decision | None = None   #: the last one
        self._checked: tuple[float, tuple[str, ...], float] | None = None  #: t, lost, kg
        self._fraction = 0.0
        self._light_since: float | None = None  #: the estimate low since [s]

    def configure(self, settings: SupervisorSettings) -> None:
        if settings.margin != self.settings.margin:
            self.capacity = LiveCapacity(self.model, settings.margin)
        self.settings = settings

    @property
    def carrying(self) -> bool:
        """The gripper holds the plan's object (the control law carries its weight)."""
        return self.gripper not in NOT_CARRIED

    def cable_floor(self, hct: bool, imu_out: bool) -> float:
        """The least tension [N] every cable is commanded now (0: the model's own floor)."""
        floor = self.settings.imu_out_tension if imu_out else 0.0
        if hct:
            floor = max(floor, self.settings.proof_tension)
        return floor

    def weighed(self, t: float, fraction: float, expected_kg: float | None,
                estimate_kg: float | None) -> Decision | None:
        """The payload estimate at t [s] (`estimate_kg`, mass in water [kg]) against the
        object expected at the gripper (`expected_kg`), with the plan's share `fraction`:
        while it is held whole, an estimate below `drop_fraction` of it for `drop_time` means
        it fell off with the cables taut (too light to throw them slack)."""
        if self.gripper is not Gripper.HOLDING or fraction < 1.0 or expected_kg is None or \
                estimate_kg is None or expected_kg < DROP_MIN_KG or \
                estimate_kg >= self.settings.drop_fraction * expected_kg:
            self._light_since = None
            return None
        if self._light_since is None:
            self._light_since = t
        if t - self._light_since < self.settings.drop_time - 1e-9:
            return None
        reason = (f'the payload estimate has read {estimate_kg:.1f} kg of the {expected_kg:.1f} '
                  f'kg object for {t - self._light_since:.1f} s: it fell off')
        self.gripper = Gripper.DROPPED
        self._light_since = None
        self.decision = Decision('dropped', t, reason)
        return self.decision

    def dropped(self, t: float, reason: str) -> Decision | None:
        """The monitor found the object gone at t [s] (every cable freed at once)."""
        if self.gripper is not Gripper.HOLDING:
            return None
        self.gripper = Gripper.DROPPED
        self.decision = Decision('dropped', t, reason)
        return self.decision

    def step(self, t: float, pose: Vector, lost: Sequence[str], fraction: float,
             object_kg: float | None) -> Decision | None:
        """One step at t [s]: the controlled pose [m, rad] (6,), the actuators out (`lost`),
        the plan's share of the object at the gripper (negative: the plan has no object), and
        the object's whole mass in water [kg] as best known (the weigh's, else the plan's;
        None: unknown yet). Returns the decision taken now, if any."""
        if fraction < 0.0:
            return None
        rising = fraction > self._fraction
        self._fraction = fraction
        if fraction == 0.0:
            if self.gripper is not Gripper.EMPTY and not rising:
                self.gripper, self._checked = Gripper.EMPTY, None  # the plan let go of it
            return None
        if self.gripper is Gripper.EMPTY:
            if not rising:
                return None
            self.gripper = Gripper.HOLDING  # a grasp begins
            self._checked = None
        if self.gripper is not Gripper.HOLDING or object_kg is None or \
                self.settings.overload_response == 'hold':
            return None
        lost = tuple(lost)
        due = self._checked is None or self._checked[1] != lost or \
            t - self._checked[0] >= self.settings.check_period - 1e-9 or \
            object_kg > self._checked[2] + 1e-6
        if not due:
            return None
        self._checked = (t, lost, object_kg)
        capacity = self.capacity.at(pose, lost, object_kg)
        top = capacity.max_payload_kg
        if top is not None and capacity.holds(object_kg):
            return None
        grasping = fraction < 1.0
        what = 'none' if top is None else f'{top:.0f} kg'
        with_ = f'without {", ".join(lost)}' if lost else 'with every actuator'
        reason = (f'the object ({object_kg:.0f} kg in water) is beyond the capacity here '
                  f'{with_} ({what}, margin {capacity.margin:.0f})')
        self.gripper = Gripper.REFUSED if grasping else Gripper.RELEASED
        self.decision = Decision('grasp_refused' if grasping else 'release', t, reason)
        return self.decision

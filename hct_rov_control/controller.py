"""From the state and the reference to the actuator commands (no rclpy, no clock).

`Controller` is the control half of the sensors-to-commands pipeline: allocator_node, the
in-process loop and `hct-rov replay` feed it the same inputs and take the same outputs. One
`step(now)` does, in order:

1. staleness: without a reference and a state no older than `input_timeout`, the safe hold;
   while the state answers a sample older than `command_max_age` (a starved estimator
   catching up, or estimates that stopped), no command at all: one computed from it would
   act on a vehicle that has moved since. The hardware goes on with the last commands until
   the hold, and the monitor goes on judging them;
2. the actuator monitor: the commands the hardware is executing against what the load cells
   and the ESCs report; a failed actuator leaves the allocation;
3. on a new estimate, the disturbance observer learns (`control.disturbance_bandwidth`; 0,
   the shipped default, is off);
4. the payload: the plan's, or with `control.weigh_payload` the one the load cells weigh
   in a weigh hold (hct_rov_control.payload);
5. the control law (feedforward + velocity-limited PD on SE(3) + the observer's estimate)
   toward the reference, or toward the pose held once the mission is abandoned;
6. the allocation QP;
7. abandon/hold: short of the wrench for `health.abort_time` (degraded: hold this pose;
   beyond capacity with every actuator healthy: the last pose whose wrench they could give);
8. the commands: thrusts, and per winch a mode (tension; hold in a weigh; slack for a cable
   left out or in rov mode), the reference's cable length and the tension.

Its outputs are the commands, the allocation, the payload estimate, the observer's estimate
and events (an actuator failed, the mission abandoned, a safe hold), each with its time and
reason. The safe hold is thrusters at 0 N and
every winch in MODE_HOLD at the last allocated lengths. Times are seconds of the caller's clock;
an input's `received` time is when it arrived, which staleness is judged on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from hct_rov_control.allocation import Allocation, AllocationSettings, Allocator, Mode, Status
from hct_rov_control.control import ControlLaw, Gains, TrackingError
from hct_rov_control.disturbance import DisturbanceObserver
from hct_rov_control.dynamics import Payload, max_lift_kg
from hct_rov_control.exceptions import HctRovError, ModelError
from hct_rov_control.health import (ActuatorMonitor, HealthSettings, MonitorEvent,
                                    abandon_message, abandon_reason, event_message,
                                    monitor_message)
from hct_rov_control.kinematics import (all_finite, fill_wrench_matrix_at, finite_or, placement,
                                        se3_to_pose)
from hct_rov_control.model import HctRovModel, positive_parameter
from hct_rov_control.parameter_ranges import MAX_PAYLOAD_KG
from hct_rov_control.payload import PayloadEstimate, PayloadIdentifier
from hct_rov_control.records import fast_init
from hct_rov_control.sensor_watch import SensorWatch, load_cell_reason
from hct_rov_control.supervisor import (Gripper, Supervisor, SupervisorSettings,
                                        supervisor_parameters)

FloatArray = np.ndarray


#: A weigh hold locks the drums only while the reference moves slower than this [m/s, rad/s].
WEIGH_MAX_SPEED = 5e-3
#: ... and begins only while the estimated vehicle moves slower than this [m/s, rad/s]: a
#: drum locked under a moving vehicle stops it as a spring, v sqrt(k m) (k about 1e6 N/m
#: vertically over the four cables, m about 400 kg with a 250 kg object): 0.4 kN at this
#: speed, shared by the cables. (The kinetostatic estimate at rest reads 8-9 mm/s.)
LOCK_MAX_SPEED = 0.02


#: A vehicle moving faster than this many times `control.max_approach_speed` in a take-up
#: springs on its cables: the take-up goes on (ActuatorMonitor.prolong_take_up).
SPRINGING_SPEED = 2.0


class WinchMode(IntEnum):
    """As hct_rov_msgs/WinchCommand's MODE_* constants."""

    TENSION = 0
    LENGTH = 1
    HOLD = 2
    SLACK = 3


@fast_init
@dataclass(frozen=True)
class Commands:
    """What goes to the hardware: thrusts [N] (p,), and per winch a mode (m,), a length [m] (m,)
    and a tension [N] (m,)."""

    thrusts: FloatArray
    modes: FloatArray
    lengths: FloatArray
    tensions: FloatArray

    @property
    def released(self) -> FloatArray:
        """The cables commanded slack (m,) bool: the estimator leaves them out."""
        return np.asarray(self.modes) == int(WinchMode.SLACK)  # an int: see _identify_payload


@fast_init
@dataclass(frozen=True)
class Reference:
    """Where the vehicle should be: oMref, twist and accel (world axes) [m/s, rad/s, m/s^2,
    rad/s^2], and the plan's payload in water [kg] (None: the plan has none; the last `payload`
    input then holds)."""

    oMref: pin.SE3
    twist: FloatArray
    accel: FloatArray
    payload_kg: float | None = None
    #: the share [0, 1] of the plan's object the gripper holds (its ramps included); negative
    #: when the plan has no payload events. Between 0 and 1 the controller weighs the object.
    payload_fraction: float = -1.0
    #: d(payload_kg)/dt [kg/s] and d(payload_fraction)/dt [1/s]: a ramp's slope, else 0
    payload_kg_rate: float = 0.0
    payload_fraction_rate: float = 0.0

    def advanced(self, dt: float, payload_dt: float = 0.0) -> 'Reference':
        """The reference dt [s] later (or earlier), to second order in its twist and
        acceleration, and its payload payload_dt [s] later along its ramp: the plan's setpoint
        of another instant, between two of its samples."""
        v, w = self.twist[:3], self.twist[3:]
        a, alpha = self.accel[:3], self.accel[3:]
        oMref = placement(pin.exp3(w * dt + 0.5 * alpha * dt * dt) @ self.oMref.rotation,
                          self.oMref.translation + v * dt + 0.5 * a * dt * dt)
        kg, fraction = self.payload_kg, self.payload_fraction
        if kg is not None:
            kg = max(kg + self.payload_kg_rate * payload_dt, 0.0)
        if fraction >= 0.0:
            fraction = min(max(fraction + self.payload_fraction_rate * payload_dt, 0.0), 1.0)
        return Reference(oMref, self.twist + self.accel * dt, self.accel, kg, fraction,
                         self.payload_kg_rate, self.payload_fraction_rate)


@dataclass(frozen=True)
class Event:
    """What the controller did and why: kind "failure" (name: the actuator), "abandon" or
    "safe_hold"; t [s]; message, the words of /diagnostics; level "warn" or "error"."""

    kind: str
    t: float
    reason: str
    message: str
    name: str = ''
    level: str = 'error'


@fast_init
@dataclass(frozen=True)
class ControlOutput:
    """One step: the commands; the pose controlled on, the allocation, wrench [N, N m] and
    tracking error (None in a safe hold, with its reason in hold_reason); whether the mission
    is abandoned; the events; the payload believed at the gripper (in a safe hold: the last
    one, restamped; None before any step)."""

    t: float
    commands: Commands
    oMb: pin.SE3 | None
    allocation: Allocation | None
    wrench: FloatArray | None
    error: TrackingError | None
    hold_reason: str
    abandoned: bool
    events: tuple[Event, ...] = field(default=())
    payload: PayloadEstimate | None = None
    disturbance: FloatArray | None = None  #: the observer's d_hat [N, N m] (world axes)
    #: the gripper as the supervisor has it (hct_rov_control.supervisor.Gripper's values):
    #: "grasp_refused" and "released" command it open
    gripper: str = 'empty'
    #: why no command goes out this step ('' when they do): the hardware goes on executing
    #: the last ones (`commands`), until its watchdog or the next step
    withheld: str = ''

    @property
    def release(self) -> bool:
        """The suite commands the gripper open (it refused or let go of the object)."""
        return self.gripper in (Gripper.REFUSED.value, Gripper.RELEASED.value)

    @property
    def safe_hold(self) -> bool:
        return self.allocation is None and not self.withheld


@dataclass(frozen=True)
class ParameterSpec:
    """One of the controller's parameters, as a node declares it."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    dynamic_typing: bool = False
    bounds: tuple[float, float] | None = None  #: [low, high] of a number (the node's range)


def controller_parameters(model: HctRovModel) -> list[ParameterSpec]:
    """The controller's parameters with their defaults and meanings: what allocator_node
    declares (`mode`, masks, weights and gains change at run time; the monitor's do not)."""
    allocation = AllocationSettings.from_parameters(model, {})
    gains = Gains.from_parameters({})
    specs = [
        ParameterSpec('input_timeout', Controller.INPUT_TIMEOUT, 'Reference or estimate older '
                      'than this commands the safe hold [s].'),
        ParameterSpec('command_max_age', Controller.COMMAND_MAX_AGE, 'No command answers a '
                      'sample older than this: an estimate whose sample is older when the step '
                      'runs commands the safe hold instead [s].'),
        ParameterSpec('mode', 'hct', 'Actuation: "hct" (cables + thrusters) or "rov" '
                      '(thrusters only, cables slack).'),
        ParameterSpec('disabled_actuators', [''], 'Cable or thruster names to leave out of the '
                      'allocation (a failed thruster, a broken cable); [""] for none.')]
    specs += [ParameterSpec(name, default, text, dynamic_typing=True) for name, default, text in (
        ('allocation.cable_weight', 1.0, 'H weight of each cable (scalar or one per cable).'),
        ('allocation.thruster_weight', 100.0, 'H weight of each thruster (scalar or one per '
         'thruster).'),
        ('allocation.slack_weight', allocation.slack_weight, 'rho, price of wrench error.'),
        ('allocation.slack_weight_best_effort', allocation.slack_weight_best_effort,
         'rho of the QP that answers wrenches out of reach.'),
        ('allocation.smoothing_weight', allocation.smoothing_weight,
         'lambda, pull toward the previous solution (0: off).'),
        ('allocation.wrench_tolerance', allocation.wrench_tolerance,
         'Largest wrench error component counted as achieved [N, N m].'),
        ('control.kp', gains.kp.tolist(), 'Pose gains per world axis [1/s^2].'),
        ('control.kd', gains.kd.tolist(), 'Velocity gains per world axis [1/s].'),
        ('control.max_approach_speed', gains.max_approach_speed,
         'Speed the position error asks for, at most [m/s].'),
        ('control.max_approach_rate', gains.max_approach_rate,
         'Angular rate the rotation error asks for, at most [rad/s].'),
        ('control.max_cable_speed', gains.max_cable_speed,
         'The winches\' pay-out speed [m/s]: a reference twist that would move a cable '
         'faster, with the approach, is scaled down to it.'),
        ('control.disturbance_bandwidth', Controller.DISTURBANCE_BANDWIDTH,
         'Disturbance observer bandwidth [rad/s]; 0 turns it off.'),
        ('control.weigh_settle', Controller.WEIGH_SETTLE,
         'Weigh hold after a payload ramp ends [s] (drums locked, load cells weigh).'),
        ('control.weigh_payload', Controller.WEIGH_PAYLOAD, 'Lock the drums and weigh the '
         'payload at each attach/detach, and fly on the weighed mass (the plan\'s is the '
         'prior).'))]
    specs += [ParameterSpec(f'health.{name}', default, HealthSettings.description(name),
                            read_only=True)
              for name, default in vars(HealthSettings()).items()]
    specs += [ParameterSpec(name, default, text) for name, default, text in
              supervisor_parameters()]
    return specs


@dataclass(frozen=True)
class ControllerSettings:
    """The controller's parameters, parsed and checked: what `Controller` and its `configure`
    take (`ControllerSettings.from_parameters` is the one place that reads them from a
    parameter dict: the nodes' parameters, the YAML file, a replayed parameter event).
    `health` is read once, at construction (the node declares it read-only)."""

    mode: Mode
    disabled: tuple[str, ...]          #: actuator names left out by the operator
    input_timeout: float               #: [s]
    command_max_age: float             #: [s]
    allocation: AllocationSettings
    gains: Gains
    disturbance_bandwidth: float       #: [rad/s]; 0: off
    weigh_settle: float                #: [s]
    weigh_payload: bool
    supervision: SupervisorSettings
    health: HealthSettings

    @staticmethod
    def from_parameters(model: HctRovModel, params: Mapping[str, Any]) -> 'ControllerSettings':
        """`mode`, `disabled_actuators`, `input_timeout`, `allocation.*`, `control.*`,
        `health.*`, `safety.*` and `capacity.margin`; absent ones take their defaults.

        Raises:
            ModelError: naming the first bad parameter and its value.
        """
        mode = params.get('mode', 'hct')
        if mode not in ('hct', 'rov'):
            raise ModelError('mode', mode, 'expected "hct" or "rov"')
        disabled = tuple(n for n in params.get('disabled_actuators', []) if n)
        known = model.cables.names + model.thrusters.names
        unknown = [n for n in disabled if n not in known]
        if unknown:
            raise ModelError('disabled_actuators', unknown, 'unknown actuator; known: '
                             + ', '.join(known))
        weigh = params.get('control.weigh_payload', Controller.WEIGH_PAYLOAD)
        if not isinstance(weigh, bool):
            raise ModelError('control.weigh_payload', weigh, 'expected true or false')
        return ControllerSettings(
            mode=Mode(mode), disabled=disabled,
            input_timeout=positive_parameter(params, 'input_timeout', Controller.INPUT_TIMEOUT),
            command_max_age=positive_parameter(params, 'command_max_age',
                                               Controller.COMMAND_MAX_AGE),
            allocation=AllocationSettings.from_parameters(model, params),
            gains=Gains.from_parameters(params),
            disturbance_bandwidth=positive_parameter(
                params, 'control.disturbance_bandwidth', Controller.DISTURBANCE_BANDWIDTH,
                allow_zero=True),
            weigh_settle=positive_parameter(params, 'control.weigh_settle',
                                            Controller.WEIGH_SETTLE, allow_zero=True),
            weigh_payload=weigh,
            supervision=SupervisorSettings.from_parameters(params),
            health=HealthSettings.from_parameters(params))


class _Received(NamedTuple):  # (a frozen dataclass costs twice as much: five a step)
    value: Any
    received: float
    stamp: float = math.nan  #: the instant it describes [s] (the state's)


class Controller:
    """Staleness, control law, actuator monitor, allocation, abandon/hold and the commands.

    Args:
        model: the vehicle and pool.
        settings: its parameters (default: every one at its default).
    """

    INPUT_TIMEOUT = 0.5  #: default [s]
    COMMAND_MAX_AGE = 0.1  #: default [s]
    DISTURBANCE_BANDWIDTH = 2.0  #: default [rad/s] (docs/simulation.md)
    WEIGH_PAYLOAD = True  #: default: weigh holds at each attach/detach
    WEIGH_SETTLE = 0.5  #: default [s]

    def __init__(self, model: HctRovModel, settings: ControllerSettings | None = None) -> None:
        settings = settings or ControllerSettings.from_parameters(model, {})
        self.model = model
        self.monitor = ActuatorMonitor(model, settings.health)
        self.allocator = Allocator(model)
        self.law = ControlLaw(model)
        self.observer = DisturbanceObserver(model, self.DISTURBANCE_BANDWIDTH)
        self.weigh_payload = self.WEIGH_PAYLOAD
        self.payload = PayloadIdentifier(model, self.WEIGH_SETTLE)
        self.supervisor = Supervisor(model)
        self._imu_out = False  #: the estimator has the IMU out (the cables' floor rises)
        self._cable_floor = 0.0  #: the least cable tension commanded now [N]
        self._weighed_in_grasp = False  #: the object of this grasp has been weighed
        #: a cable failed in this weigh: its drums stay in tension mode until the weigh ends
        self._weigh_broken = False
        self._drums_locked = False  #: this weigh has locked the drums (until it ends)
        self.inputs = SensorWatch()  #: the load cells the monitor reads, as they go and return
        self.input_timeout = self.INPUT_TIMEOUT
        self.command_max_age = self.COMMAND_MAX_AGE
        self.user_disabled: tuple[str, ...] = ()
        self._payload_kg = 0.0  #: the `payload` input, when the reference carries none
        self._state: _Received | None = None
        self._reference: _Received | None = None
        self._cells: _Received | None = None
        self._esc: _Received | None = None
        self._hold_lengths = np.full(model.m, np.nan)  #: the last allocated [m]; NaN: none yet
        self._W = np.empty((6, model.m + model.p))  #: scratch: the wrench matrix at the reference
        self._modes: dict[tuple, FloatArray] = {}  #: the winch modes of each (mode, disabled, weigh)
        self._encoders: _Received | None = None
        self._short_since: float | None = None
        self._feasible_pose: pin.SE3 | None = None  #: the last pose with a feasible wrench
        self.stop_pose: pin.SE3 | None = None  #: the pose held once the mission is abandoned
        self._executed_as_allocated = False  #: the commands since the last estimate went out as allocated
        self._empty_disturbance: FloatArray | None = None  #: d_hat while no object was held
        self._observed: _Received | None = None  #: the state the observer last learned from
        self._payload_out: PayloadEstimate | None = None  #: the last step's payload
        self._last = self._hold(0.0, '', ()).commands  #: what the hardware executes
        self._last_t: float | None = None  #: when `_last` was sent [s]
        self.configure(settings)

    # -- configuration ------------------------------------------------------------------------

    def configure(self, settings: ControllerSettings) -> None:
        """Apply the run-time parameters (all but `health`, which is the monitor's from the
        start)."""
        self.input_timeout = settings.input_timeout
        self.command_max_age = settings.command_max_age
        self.observer.bandwidth = settings.disturbance_bandwidth
        self.payload.settle = settings.weigh_settle
        self.weigh_payload = settings.weigh_payload
        self.law.gains = settings.gains
        self.allocator.set_settings(settings.allocation)
        self.allocator.set_mode(settings.mode)
        self.user_disabled = settings.disabled
        self.supervisor.configure(settings.supervision)
        self._apply_disabled()

    @property
    def out_of_service(self) -> tuple[str, ...]:
        """The actuators left out of the allocation: the operator's masks and what the
        monitor has out of service (failed, or on trial)."""
        return tuple(sorted(set(self.user_disabled) | set(self.monitor.out_of_service)))

    def _apply_disabled(self) -> None:
        """The operator's masks plus what the monitor has out of service; the actuators on
        trial held near their probe force, the other cables at least at the supervisor's
        floor."""
        limits = dict(self.monitor.probe_limits())
        cables = self.model.cables
        if self._cable_floor > float(np.min(cables.tension_min)):
            for name, low, high in zip(cables.names, cables.tension_min, cables.tension_max):
                limits.setdefault(name, (max(float(low), self._cable_floor), float(high)))
        self.allocator.set_disabled(list(self.out_of_service), limits)

    def receive_sensors_out(self, channels: Sequence[str]) -> None:
        """The sensor channels the estimator has out of the estimate now (`imu`, `pressure`,
        `load_cell:<cable>`, ...): with the IMU out the cables are kept taut."""
        self._imu_out = 'imu' in channels

    def clear_failures(self) -> tuple[bool, str]:
        """The operator's reset: every actuator the monitor declared failed is taken back, and
        an abandoned mission resumes (the reference is followed again). Returns whether it
        did, and what.

        Refused, with nothing changed, when even with every actuator back the payload flown
        on now is beyond the capacity at the estimated pose: the mission would be abandoned
        again at once (the capacity model, with the disturbance box `capacity.margin`)."""
        refusal = self._clear_refusal()
        if refusal:
            return False, f'refused: {refusal}; nothing changed'
        names = self.monitor.clear()
        resumed = self.stop_pose is not None
        self.stop_pose, self._short_since = None, None
        self._apply_disabled()
        said = f'cleared: {", ".join(names)}' if names else 'no actuator was failed'
        return True, said + ('; the abandoned mission resumes' if resumed else '')

    def _clear_refusal(self) -> str:
        """Why clearing the failures would not give a flyable state ('' when it would)."""
        if self._state is None:
            return ''
        kg = float(self._payload_out.mass_in_water) if self._payload_out is not None \
            else self._payload_kg
        failed = set(self.monitor.failed)
        lost = [n for n in self.allocator.disabled if n not in failed]
        pose = se3_to_pose(self._state.value[0])
        capacity = self.supervisor.capacity.at(pose, lost, kg)
        if capacity.holds(kg):
            return ''
        top = 'nothing' if capacity.max_payload_kg is None else \
            f'at most {capacity.max_payload_kg:.0f} kg'
        without = f' without {", ".join(lost)}' if lost else ''
        return (f'{kg:.0f} kg in water is beyond the capacity at the estimated pose with every '
                f'failed actuator back{without} ({top})')

    # -- inputs -------------------------------------------------------------------------------

    def receive_state(self, oMb: pin.SE3, twist: FloatArray, received: float,
                      stamp: float | None = None) -> None:
        """The estimated pose and world-axes twist (6,) of the instant `stamp` [s] (default:
        `received`), arrived at `received` [s]."""
        self._state = _Received((oMb, np.asarray(twist, dtype=float)), received,
                                received if stamp is None else stamp)

    def receive_reference(self, reference: Reference, received: float,
                          stamp: float | None = None) -> None:
        """The plan's setpoint of the instant `stamp` [s] (default: `received`), arrived at
        `received` [s]. A step controls toward it advanced to its estimate's instant: on the
        wall clock the latest reference is up to a period older than the estimate."""
        self._reference = _Received(reference, received, received if stamp is None else stamp)

    def receive_load_cells(self, tensions: FloatArray, received: float,
                           stamp: float | None = None) -> None:
        """What the load cells read [N] (m,) at `stamp` [s] (default: `received`): the
        monitor's evidence on the cables."""
        self._cells = _Received(self.model.cables.tensions_read(
            np.asarray(tensions, dtype=float)), received)
        self.monitor.cells(received if stamp is None else stamp, self._cells.value)

    def receive_esc(self, thrusts: FloatArray, received: float,
                    stamp: float | None = None) -> None:
        """The force each ESC reports [N] (p,) at `stamp` [s] (default: `received`): the
        monitor's evidence on the thrusters."""
        self._esc = _Received(np.asarray(thrusts, dtype=float), received)
        self.monitor.esc(received if stamp is None else stamp, self._esc.value)

    def receive_encoders(self, lengths: FloatArray, received: float) -> None:
        """What the winch encoders read [m] (m,): the paid-out lengths they stand for are what
        a hold command carries."""
        self._encoders = _Received(self.model.cables.lengths_read(
            np.asarray(lengths, dtype=float)), received)

    def other_commander(self, now: float) -> None:
        """Another node commands the actuators at `now` [s]: what the hardware does answers
        its commands as much as ours, so nothing is judged (until `health.arming_time` after
        the last call) and the observer learns nothing from this step."""
        self.monitor.hold(now)
        self._executed_as_allocated = False

    def receive_payload(self, kg: float) -> None:
        """The mass in water at the gripper [kg], for references that carry no plan's payload.

        Raises:
            ModelError: not a finite mass >= 0, or beyond `max_lift_kg`.
        """
        if not (math.isfinite(kg) and 0.0 <= kg <= MAX_PAYLOAD_KG):
            raise ModelError('payload', kg, f'mass in water must be in [0, {MAX_PAYLOAD_KG:g}] '
                             '[kg]')
        lift = max_lift_kg(self.model)
        if kg > lift:
            raise ModelError('payload', kg, f'beyond the {lift:.0f} kg every actuator could '
                             'lift pulling straight up: no object this vehicle holds')
        self._payload_kg = float(kg)

    def _fresh(self, item: _Received | None, now: float) -> Any:
        return None if item is None or now - item.received > self.input_timeout else item.value

    def stale_input(self, now: float) -> str:
        """Why the controller cannot control at `now` [s]: '' when it can."""
        ref, state, timeout = self._reference, self._state, self.input_timeout
        if ref is not None and state is not None and now - ref.received <= timeout and \
                now - state.received <= timeout:
            return ''  # (the usual step, without the loop that words the other cases)
        for item, label in ((self._reference, 'reference'), (self._state, 'estimate')):
            if item is None:
                return f'no {label} received yet'
            age = now - item.received
            if age > self.input_timeout:
                return f'{label} is stale ({age:.2f} s old, timeout {self.input_timeout:g} s)'
        return ''

    def old_sample(self, now: float) -> str:
        """Why a command at `now` [s] would answer too old a sample ('' when it would not):
        the state's instant is more than `command_max_age` before now."""
        state = self._state
        # (`not <=`: a state without a stamp, NaN, answers no sample it could be too old for)
        if state is None or not now - state.stamp > self.command_max_age:
            return ''
        return (f'estimate answers a sample {1e3 * (now - state.stamp):.0f} ms old '
                f'(command_max_age {1e3 * self.command_max_age:.0f} ms)')

    # -- the step -----------------------------------------------------------------------------

    def step(self, now: float, applied: Commands | None = None) -> ControlOutput:
        """One control step at `now` [s].

        `applied`: the commands the hardware is executing, which the monitor judges the
        evidence against (default: this controller's last ones; a replay that changes the
        gains passes the recorded ones, which the recorded sensors answer)."""
        executed = self._last if applied is None else applied
        if self._last_t is not None:  # in force since the last step, stamped with it
            self.monitor.command(self._last_t, executed.tensions, executed.thrusts,
                                 executed.modes)
        self._last_t = now
        reason = self.stale_input(now)
        if reason:
            return self._safe_hold(now, reason)
        old = self.old_sample(now)
        if old:
            return self._withheld(now, old)
        events: list[Event] = []
        state, received = self._state, self._reference
        assert state is not None and received is not None  # (stale_input: both fresh)
        try:
            events += self._check_actuators(now)
            oMb, twist = state.value
            ref: Reference = received.value
            # On the wall clock the latest reference is older than the estimate, and older
            # still than the instant these commands start to act: the pose is taken at the
            # estimate's instant, the payload's ramp at now (0 in lockstep and offline).
            lead = state.stamp - received.stamp
            payload_lead = now - received.stamp
            if (lead != 0.0 or payload_lead != 0.0) and \
                    max(abs(lead), abs(payload_lead)) <= self.input_timeout:
                ref = ref.advanced(lead, payload_lead)
            oMref, ref_twist, ref_accel = (ref.oMref, ref.twist, ref.accel) \
                if self.stop_pose is None else (self.stop_pose, np.zeros(6), np.zeros(6))
            p, p_ref = oMb.translation, oMref.translation
            # (each on its own: a concatenation cost more than these)
            if not (all_finite(p) and all_finite(p_ref) and all_finite(twist) and
                    all_finite(ref_twist) and all_finite(ref_accel)):
                for label, v in (('estimate', p), ('reference', p_ref),
                                 ('estimate twist', twist), ('reference twist', ref_twist),
                                 ('reference accel', ref_accel)):
                    if not all_finite(v):
                        raise ValueError(f'{label} is not finite: {np.asarray(v).tolist()}')
            # The observer learns once per new estimate, and only from commands executed as
            # allocated.
            # (Off, it costs nothing: no model evaluation on the control path.)
            observing = self.observer.bandwidth > 0.0  # (a compiled property: read once)
            new_state = observing and self._state is not self._observed
            if new_state:
                # The state's own instant: the velocity change between two estimates answers
                # the commands sent between their instants, not between their arrivals.
                # Out of a hold the cables are taken up and the thrusters spin up: for the
                # monitor's arming time the vehicle does not answer its commands as modelled.
                # Nor while slack cables are taken up after a load was let go (measured: a
                # 250 kg object dropped at home taught the observer 60 N of "lift" from the
                # bounce, and the vehicle was driven down at 0.26 m/s once the cables held).
                self.observer.update(state.stamp, twist,
                                     learn=self._executed_as_allocated and
                                     self.monitor.armed(now) and
                                     not self.monitor.in_take_up(now))
                self._observed = self._state
                self._executed_as_allocated = True
            learned = self.observer.estimate
            if self.supervisor.gripper is Gripper.EMPTY and ref.payload_fraction <= 0.0:
                self._empty_disturbance = learned  # the vehicle alone (a copy)
            events += self._supervise(now, ref, oMb, events)
            prior = self._payload_kg if ref.payload_kg is None else ref.payload_kg
            if self.weigh_payload:
                payload = self._identify_payload(now, ref, oMb, executed, float(learned[2]))
                carried = self.payload.feedforward(prior, ref.payload_fraction)
            else:
                payload, carried = PayloadEstimate(now, prior, 0.0, 'plan', False), prior
            held = self.law.payload
            if held.mass_in_water != carried or held.inertial_mass != 0.0:  # (NaN: never held)
                self.law.set_payload(Payload(mass_in_water=carried))
            wrench, error = self.law.wrench(oMb, twist, oMref, ref_twist, ref_accel, learned)
            result = self.allocator.solve(oMb, wrench)
            events += self._check_abandon(now, result, oMb, error.position_norm)
        except (HctRovError, ValueError) as exc:
            # What the monitor found before the failure is still said.
            return self._safe_hold(now, f'allocation failed: {exc}', error=True, events=events)
        # Locked drums weigh only with load cells to read them, and only under a reference
        # that stands still: a drum locked under a moving vehicle would overload its cable.
        # Nor do they lock on a vehicle still moving (late commands on a loaded machine let a
        # 250 kg grasp sag at 0.19 m/s): the stiff, barely damped cables then stop it as a
        # spring, about v sqrt(k m) = 4 kN over the four, and the rebound threw every cable
        # slack at once, which the monitor took for the object lost. Once locked, the drums
        # stay so through the weigh: the vehicle's speed on locked cables is that ringing.
        self._weigh_broken &= payload.weighing
        weighing = payload.weighing and not self._weigh_broken and result.mode is Mode.HCT and \
            self._fresh(self._cells, now) is not None and \
            float(np.linalg.norm(ref.twist[:3])) <= WEIGH_MAX_SPEED and \
            float(np.linalg.norm(ref.twist[3:])) <= WEIGH_MAX_SPEED and \
            (self._drums_locked or (float(np.linalg.norm(twist[:3])) <= LOCK_MAX_SPEED and
                                    float(np.linalg.norm(twist[3:])) <= LOCK_MAX_SPEED))
        self._drums_locked = weighing
        # A cable whose load cell is out stays in tension mode through a weigh: its command
        # is then what it pulls, and stands in for the missing reading.
        unread = self._unread_cells(now) if weighing else ()
        key = (result.mode, result.disabled, weighing, unread)
        modes = self._modes.get(key)
        if modes is None:  # one read-only array per case: the commands share it
            modes = np.array([WinchMode.SLACK if result.mode is Mode.ROV or n in result.disabled
                              else WinchMode.HOLD if weighing and n not in unread
                              else WinchMode.TENSION
                              for n in self.model.cables.names], dtype=int)
            modes.setflags(write=False)
            self._modes[key] = modes
        lengths = fill_wrench_matrix_at(self.model, oMref.translation, oMref.rotation, self._W)
        self._last = Commands(result.thrusts, modes, lengths, result.tensions)
        self._hold_lengths = result.cable_lengths
        if new_state:
            self.observer.start(state.stamp, self.law.body, oMb, twist)
        if observing:
            self.observer.record(now, self.law.body, oMb, twist, result.wrench_achieved)
        # A saturated allocation is still executed as allocated, and learning from it is what
        # finds thrusters weaker than their commands at the top of a lift (measured: 13 of
        # 1000 Monte Carlo worlds, 240-294 kg on 0.71-0.81 thrusters, sank up to 1 m off
        # track with the observer frozen there, and flew nominally learning on).
        self._executed_as_allocated &= result.status is not Status.INFEASIBLE_BEST_EFFORT and \
            not weighing
        self._payload_out = payload
        self._weighed_in_grasp |= payload.source == 'load_cells'
        return ControlOutput(now, self._last, oMb, result, wrench, error, '',
                             self.stop_pose is not None, tuple(events), payload,
                             learned.copy(), self.supervisor.gripper.value)

    def _withheld(self, now: float, reason: str) -> ControlOutput:
        """No command answers so old a sample: none goes out, and the hardware goes on with
        the last ones until the input_timeout hold (or its own watchdog). The monitor goes on
        judging them, and the supervisor deciding on what it finds, at the last estimated pose:
        a cable that broke as the estimates stopped (an estimator that cannot fix the pose on
        three cables) is found in its detection time, and an object it leaves beyond capacity
        let go of at once (a hold would have put the evidence off until re-armed; withholding
        the supervisor too let go of 250 kg 0.5 s late, the vehicle thrown at 1.7 m/s)."""
        events = self._check_actuators(now)
        state, received = self._state, self._reference
        if state is not None and received is not None:
            events += self._supervise(now, received.value, state.value[0], events)
        return ControlOutput(now, self._last, None, None, None, None, reason,
                             self.stop_pose is not None, tuple(events), self._payload_out,
                             gripper=self.supervisor.gripper.value, withheld=reason)

    def _supervise(self, now: float, ref: Reference, oMb: pin.SE3,
                   found: Sequence[Event]) -> list[Event]:
        """The supervisor's step (hct_rov_control.supervisor): refuse or let go of an object
        beyond capacity, note one that fell off, and keep the cables' floor."""
        sup = self.supervisor
        out = []
        lost = next((e for e in found if e.kind == 'load_lost'), None)
        # Every cable slack at once is a drop only while an object is held (after a planned
        # detach, or on a floor, it is the vehicle freed of a load the plan knew of).
        dropped = sup.dropped(lost.t, lost.reason) if lost is not None else None
        if dropped is not None:
            out.append(Event('dropped', now, dropped.reason,
                             event_message('dropped', 'gripper', dropped.reason), 'gripper'))
        if sup.gripper is Gripper.EMPTY:
            self._weighed_in_grasp = False
        fraction = ref.payload_fraction
        planned = ref.payload_kg / fraction if ref.payload_kg is not None and fraction > 0.0 \
            else None  #: the plan's whole object [kg]
        weighed = self.payload.object_kg
        object_kg = weighed if self._weighed_in_grasp and weighed is not None else planned
        decision = sup.step(now, se3_to_pose(oMb), self.allocator.disabled, fraction,
                            object_kg)
        if decision is None and self.weigh_payload:
            # The plan's object, else the weighed one: the one the gripper should hold.
            estimate = self._payload_out.mass_in_water if self._payload_out is not None \
                else None
            decision = sup.weighed(now, fraction, planned if planned is not None else weighed,
                                   estimate)
        if decision is not None:
            # The object leaves the feedforward at the instant the gripper opens; the cables
            # bounce as its weight goes, which is not evidence of a fault (the monitor re-arms
            # and takes the cables up).
            self.monitor.load_released(now)
            self._let_go(now)
            out.append(Event(decision.kind, now, decision.reason,
                             event_message(decision.kind, 'gripper', decision.reason), 'gripper'))
        floor = sup.cable_floor(self.allocator.mode is Mode.HCT, self._imu_out)
        if floor != self._cable_floor:
            self._cable_floor = floor
            self._apply_disabled()
        return out

    def _carrying(self) -> bool:
        """Whether an object is held, or was until lately: the gripper holds one, the law
        feeds a payload forward, or a weigh found one (a planned detach, its ramp done)."""
        return self.supervisor.gripper is Gripper.HOLDING or \
            self.law.payload.mass_in_water > 0.0 or (self.payload.object_kg or 0.0) > 0.0

    def _let_go(self, now: float) -> None:
        """The object is gone (let go of, or fallen off) at now [s]: nothing is carried from
        now on, and the observer goes back to what it had learned of the vehicle alone.

        What it learned with the object held (the weigh's error, the object's moment) is not
        the empty vehicle's, and while the cables are taken up it learns nothing new
        (measured: the stale estimate, frozen for the take-up, lifted the vehicle 6 cm over
        its reference after a cable broke under 250 kg, until the cable opposite went slack
        and was taken for broken)."""
        self.observer.reset()
        if self._empty_disturbance is not None:
            self.observer.estimate = self._empty_disturbance
        self.payload.lost(now, float(self.observer.estimate[2]))
        self._executed_as_allocated = False

    def _identify_payload(self, now: float, ref: Reference, oMb: pin.SE3,
                          executed: Commands, observer_z: float) -> PayloadEstimate:
        """The payload estimate of this step: weighed by the load cells while the drums are
        locked for a payload event (hct mode), else the drift of the observer's vertical force
        observer_z [N] from the last weigh."""
        cells, esc = self._fresh(self._cells, now), self._fresh(self._esc, now)
        prior = self._payload_kg if ref.payload_kg is None and ref.payload_fraction < 0 \
            else ref.payload_kg
        # (On a list of ints: an array's == and .any() cost 25 times more for 4 modes.)
        modes = np.asarray(executed.modes).tolist()
        if cells is not None and not all_finite(cells):
            read = cells
            # An unread cell in tension mode pulls its command; the others are locked.
            tensioned = np.asarray(modes) == int(WinchMode.TENSION)
            cells = np.where(np.isfinite(cells), cells,
                             np.where(tensioned, executed.tensions, np.nan))
            locked = all(m != int(WinchMode.TENSION) for m, v in
                         zip(modes, read) if math.isfinite(v))
        else:
            locked = int(WinchMode.TENSION) not in modes
        locked = locked and self.allocator.mode is Mode.HCT and cells is not None
        return self.payload.update(now, prior, ref.payload_fraction, oMb, cells,
                                   executed.thrusts if esc is None else esc, observer_z,
                                   locked)

    def _unread_cells(self, now: float) -> tuple[str, ...]:
        """The cables whose load cell reads NaN or inf now (none when the cells are stale)."""
        cells = self._fresh(self._cells, now)
        if cells is None or all_finite(cells):
            return ()
        return tuple(n for n, v in zip(self.model.cables.names, cells) if not math.isfinite(v))

    def _check_actuators(self, now: float) -> list[Event]:
        """The monitor judges the samples received since the last step; the allocation
        follows what it has out of service and on trial."""
        state = self._state
        if state is not None and self.monitor.in_take_up(now) and \
                float(np.linalg.norm(state.value[1][:3])) > \
                SPRINGING_SPEED * self.law.gains.max_approach_speed:
            # Faster than it is ever commanded to: the vehicle still springs on the cables
            # after a load was let go of, and their slack is not yet evidence.
            self.monitor.prolong_take_up(now)
        found: list[MonitorEvent] = self.monitor.update(now)
        if found:
            self._apply_disabled()
            if self.payload.estimate.weighing and any(
                    e.kind == 'failure' and e.name in self.model.cables.names for e in found):
                # A cable lost under locked drums throws the others slack or overloads them,
                # and no drum can take that up: the weigh ends here (it would weigh the
                # break), the drums follow their tensions again, the cables are taken up.
                self._weigh_broken = True
                self.monitor.load_released(now)
        inputs = self._watch_inputs(now)
        if found and any(e.kind == 'load_lost' for e in found) and self._carrying():
            # What pulled the vehicle down is gone: fly on no payload at once (the observer
            # would take seconds to unlearn it, and the thrusters would lift the vehicle out).
            # Before any object, every cable slack at once is the vehicle outrunning its
            # drums (measured: a starved mock on a loaded machine, 0.9 s into a move): the
            # cables are taken up, but nothing is let go of, or the grasp to come would be
            # flown as 0 kg (it was, and the 250 kg object sank the vehicle 1.5 m).
            self._let_go(now)
        return inputs + [Event(e.kind, e.t, e.reason, monitor_message(e), e.name,
                               'error' if e.kind == 'failure' else 'warn') for e in found]

    def _watch_inputs(self, now: float) -> list[Event]:
        """A load cell that reads NaN or inf is evidence the monitor no longer has: said once
        when it goes (`input_lost`) and once when it returns (`input_restored`), whichever
        estimator runs."""
        cells = self._fresh(self._cells, now)
        if cells is None:
            return []
        judged = {} if all_finite(cells) else {
            f'load_cell:{n}': load_cell_reason(n, float(v))
            for n, v in zip(self.model.cables.names, cells) if not math.isfinite(v)}
        kinds = {'excluded': 'input_lost', 'restored': 'input_restored'}
        return [Event(kinds[e.kind], now, e.reason, event_message(kinds[e.kind], e.channel,
                                                                  e.reason), e.channel, 'warn')
                for e in self.inputs.update(now, judged)]

    def _check_abandon(self, now: float, result: Allocation, oMb: pin.SE3,
                       position_error: float) -> list[Event]:
        """Short of the wanted wrench for health.abort_time: hold a pose. Degraded (an actuator
        failed), the pose of that instant; beyond capacity with every actuator healthy (a
        payload heavier than they can carry), the last pose whose wrench they could give.

        Short means beyond health.abort_force_tolerance or abort_moment_tolerance, or by any
        amount while the tracking error [m] `position_error` exceeds
        health.abort_position_error. Nothing is short while the cables are taken up after a
        load was let go of (`health.take_up_time`): the vehicle, freed of the object, springs
        toward the anchors faster than anything can push it down, which is the release's
        transient, not a want of capacity: judged as one, a release would end in an
        abandoned hold 0.5 s after it, wherever the vehicle had sprung to."""
        # A small miss on track is no shortage: the PD loop takes it up (measured: heavy
        # worlds on 70 % thrusters abandoned on misses under 3 N of a 2.5 kN wrench, flying
        # within 1 cm). A small miss off track is one (a vehicle pushing on a floor).
        s = self.monitor.settings
        error = result.wrench_error
        short = result.status is Status.INFEASIBLE_BEST_EFFORT and \
            not self.monitor.in_take_up(now) and (
            position_error > s.abort_position_error or
            float(np.max(np.abs(error[:3]))) > s.abort_force_tolerance or
            float(np.max(np.abs(error[3:]))) > s.abort_moment_tolerance)
        if not short:
            self._feasible_pose = oMb
        self._short_since = (self._short_since if self._short_since is not None else now) \
            if short else None
        if self.stop_pose is None and self._short_since is not None and \
                now - self._short_since >= self.monitor.settings.abort_time - 1e-9:
            self.stop_pose = (oMb if self.monitor.failed or self._feasible_pose is None
                              else self._feasible_pose).copy()
            reason = abandon_reason(self.monitor.failed, result.wrench_error,
                                    self.monitor.settings.abort_time)
            return [Event('abandon', now, reason, abandon_message(reason))]
        return []

    def _hold(self, now: float, reason: str, events: Sequence[Event]) -> ControlOutput:
        """Thrusters at 0 N, every drum locked where it is. The lengths are what the encoders
        read (the last allocated ones when no reading is fresh, NaN before either): a driver
        that servoes a held drum to `length` then keeps it where it is."""
        m = self.model.m
        measured = self._fresh(self._encoders, now)
        lengths = self._hold_lengths if measured is None else \
            finite_or(measured, self._hold_lengths)
        commands = Commands(np.zeros(self.model.p), np.full(m, WinchMode.HOLD, dtype=int),
                            np.array(lengths, dtype=float), np.zeros(m))
        # The payload believed last still hangs at the gripper: said on, for the estimator.
        payload = None if self._payload_out is None else replace(self._payload_out, t=now,
                                                                 weighing=False)
        return ControlOutput(now, commands, None, None, None, None, reason,
                             self.stop_pose is not None, tuple(events), payload,
                             gripper=self.supervisor.gripper.value)

    def _safe_hold(self, now: float, reason: str, error: bool = False,
                   events: Sequence[Event] = ()) -> ControlOutput:
        """Thrusters at 0 N, winches holding; nothing is judged until the actuators re-arm."""
        self.monitor.hold(now)
        self.observer.reset()
        self._executed_as_allocated = False
        out = self._hold(now, reason, (*events, Event('safe_hold', now, reason,
                                                      f'safe hold: {reason}',
                                                      level='error' if error else 'warn')))
        self._last = out.commands
        return out

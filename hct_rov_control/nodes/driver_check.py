"""`hct-rov check-driver`: run the suite's side of the real-hardware contract against a live
driver (the bundled mock, or yours) and say, line by line, what it does and does not do.

It listens first (the driver's start-up state, without any command), then commands each winch
mode and the thrusters in turn at 100 Hz, then stops commanding and watches the watchdogs.
The figures it holds them to are in hct_rov_control.contract; docs/hardware.md.
Run it before the vehicle goes in the water: it moves the cables and spins the thrusters
(at most `tension_min` + 5 N and 4 N).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure, Imu, JointState

from hct_rov_control import contract
from hct_rov_control.contract import Check, Stream, verdict
from hct_rov_control.model import HctRovModel
from hct_rov_control.nodes.common import second_commanders, stamp_ns
from hct_rov_msgs.msg import ThrusterCommand, WinchCommand

TENSION, LENGTH, HOLD, SLACK = 0, 1, 2, 3
EXIT_PASSED, EXIT_FAILED, EXIT_NO_DRIVER = 0, 1, 3  # 3: no check ran (no driver, a suite)

#: topic -> (type, the type's name as the graph lists it).
TOPICS = {'winches/encoders': (JointState, 'sensor_msgs/msg/JointState'),
          'winches/load_cells': (JointState, 'sensor_msgs/msg/JointState'),
          'thrusters/state': (JointState, 'sensor_msgs/msg/JointState'),
          'imu': (Imu, 'sensor_msgs/msg/Imu'),
          'pressure': (FluidPressure, 'sensor_msgs/msg/FluidPressure')}
PROBE_FORCE = 4.0  #: [N]
TAKE_UP_TIME = 2.0  #: health.take_up_time's default [s]


class DriverCheck:
    """The commanding side of the contract, with the measurements it takes."""

    def __init__(self, model: HctRovModel, namespace: str, listen: float) -> None:
        self.model, self.listen = model, listen
        self.cables, self.thrusters = list(model.cables.names), list(model.thrusters.names)
        self.node = Node('hct_rov_check_driver', namespace=namespace)
        # One executor for the whole check: rclpy.spin_once builds a wait set per call, and
        # falls behind 300 samples a second (measured: samples handled 0.2 s late).
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.streams = {topic: Stream(topic) for topic in TOPICS}
        self.latest: dict[str, tuple[float, np.ndarray]] = {}  # topic -> (arrival, by model order)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        for topic, (kind, _) in TOPICS.items():
            self.node.create_subscription(kind, topic, self._receiver(topic), qos)
        self._qos = qos
        # The command publishers come once nobody else commands (`run`): a check that refuses
        # must not itself be a second commander, which the driver would hold against and the
        # suite's monitor misjudge (measured: four thrusters taken for failed).
        self.pub_winches: Publisher | None = None
        self.pub_thrusters: Publisher | None = None
        # Gentle: a floating vehicle pulled harder outruns the winches (4 x 25 N on the mock's
        # neutral vehicle: up at 1 m/s within a second, and the tension falls behind).
        self.test_tension = float(np.max(model.cables.tension_min)) + 5.0

    # -- listening ----------------------------------------------------------------------------

    def _now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _receiver(self, topic: str) -> Callable:
        def receive(msg) -> None:
            stream = self.streams[topic]
            arrival = self._now()
            stamp = stamp_ns(msg.header.stamp) * 1e-9
            if isinstance(msg, JointState):
                names = list(msg.name)
                stream.add(arrival, stamp, names, [len(v) for v in (msg.position, msg.effort)
                                                   if len(v)])
                field = 'position' if topic == 'winches/encoders' else 'effort'
                wanted = self.cables if topic.startswith('winches/') else self.thrusters
                values = list(getattr(msg, field))
                if sorted(names) == sorted(wanted) and len(values) == len(names):
                    self.latest[topic] = (arrival, np.array([values[names.index(n)]
                                                             for n in wanted]))
            else:
                stream.add(arrival, stamp)
        return receive

    def _spin_for(self, seconds: float, command: Callable[[], None] | None = None,
                  record: Callable[[], bool | None] | None = None) -> None:
        """Spin `seconds` of wall time (less when `record` says done); each 10 ms send the
        phase's commands and record."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if command is not None:
                command()
            tick_end = time.monotonic() + 0.01
            while time.monotonic() < tick_end:
                self.executor.spin_once(timeout_sec=max(0.0, tick_end - time.monotonic()))
            if record is not None and record():
                return

    def _value(self, topic: str) -> np.ndarray | None:
        item = self.latest.get(topic)
        return None if item is None else item[1]

    # -- commanding ---------------------------------------------------------------------------

    def _winches(self, mode: int, lengths: np.ndarray, tension: float | np.ndarray) -> None:
        msg = WinchCommand(names=self.cables, mode=[mode] * len(self.cables),
                           length=[float(v) for v in lengths],
                           tension=[float(v) for v in np.broadcast_to(tension,
                                                                       (len(self.cables),))])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.model.frame_id
        assert self.pub_winches is not None  # (created once nobody else commands)
        self.pub_winches.publish(msg)

    def _thrust(self, forces: np.ndarray, names: list[str] | None = None) -> None:
        msg = ThrusterCommand(names=self.thrusters if names is None else names,
                              force=[float(f) for f in forces])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = 'base_link'
        assert self.pub_thrusters is not None  # (created once nobody else commands)
        self.pub_thrusters.publish(msg)

    def _phase(self, seconds: float, mode: int, tension: float | np.ndarray = 0.0,
               forces: np.ndarray | None = None, lengths: np.ndarray | None = None,
               until: Callable[[tuple], bool] | None = None
               ) -> list[tuple[float, np.ndarray | None, np.ndarray | None, np.ndarray | None]]:
        """Command one winch mode (and thrusts) for `seconds`, or until a sample satisfies
        `until`; returns the samples seen: (time from the phase start [s], lengths, tensions,
        ESC forces)."""
        held = self._value('winches/encoders')
        lengths = held if lengths is None else lengths
        forces = np.zeros(len(self.thrusters)) if forces is None else forces
        start, seen = time.monotonic(), []

        def command() -> None:
            self._winches(mode, lengths if lengths is not None else
                          np.full(len(self.cables), np.nan), tension)
            self._thrust(forces)

        def record() -> bool:
            seen.append((time.monotonic() - start, self._value('winches/encoders'),
                         self._value('winches/load_cells'), self._value('thrusters/state')))
            return until is not None and until(seen[-1])
        self._spin_for(seconds, command, record)
        return seen

    # -- the checks ---------------------------------------------------------------------------

    def run(self, discovery_timeout: float = 10.0, force: bool = False) -> list[Check]:
        checks = self._discovery(discovery_timeout)
        if any(c.failed for c in checks):
            return checks
        checks += self._start_up()  # (listening only: time for the graph to be known)
        others = second_commanders(self.node, self.node.get_fully_qualified_name())
        if others and not force:
            # A suite flying: our commands would fight its, and its monitor would take the
            # driver's answers to ours for failures.
            return [Check('no other commander', 'FAIL', others,
                          'nobody else on the command topics (stop the suite, or --force)')]
        self.pub_winches = self.node.create_publisher(WinchCommand, 'winches/command', self._qos)
        self.pub_thrusters = self.node.create_publisher(ThrusterCommand, 'thrusters/command',
                                                        self._qos)
        checks += self._modes()
        checks += self._thruster_check()
        checks += self._setpoint_rules()
        checks += self._watchdogs()
        checks += self._types()
        for topic, stream in self.streams.items():
            if stream.arrivals:
                names = self.cables if topic.startswith('winches/') else (
                    self.thrusters if topic == 'thrusters/state' else None)
                checks += contract.stream_checks(stream, names)
            elif topic in contract.REQUIRED:
                checks.append(Check(f'{topic}: published', 'FAIL', 'no message', 'required'))
            else:
                cost = contract.OPTIONAL_COST.get(topic)
                checks.append(Check(f'{topic}: published', 'warn', 'no message',
                                    'optional' + (f': {cost}' if cost else '')))
        return checks

    def _discovery(self, timeout: float) -> list[Check]:
        """Wait for the required topics (whatever their names say: the names are checked
        on their own line)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end and not all(
                self.streams[topic].arrivals for topic in contract.DISCOVERY):
            self.executor.spin_once(timeout_sec=0.05)
        missing = [t for t in contract.DISCOVERY if not self.streams[t].arrivals]
        # What queued up before the first spin arrives late by construction: measure from here.
        for topic in TOPICS:
            self.streams[topic] = Stream(topic)
        return [Check('driver found', verdict(not missing),
                      'nothing on ' + ', '.join(missing) if missing else 'encoders and load cells',
                      f'{", ".join(contract.DISCOVERY)} within {timeout:g} s')]

    def _types(self) -> list[Check]:
        """The type each publisher of a contract topic offers (the check's own subscriptions
        aside)."""
        ns = self.node.get_namespace().rstrip('/')
        out = []
        for topic, (_, name) in TOPICS.items():
            types = sorted({info.topic_type for info in
                            self.node.get_publishers_info_by_topic(f'{ns}/{topic}')})
            if types:
                out.append(Check(f'{topic}: type', verdict(types == [name]), ', '.join(types),
                                 name))
        return out

    def _start_up(self) -> list[Check]:
        """No command sent yet: the drums held, the thrusters stopped."""
        seen = []
        self._spin_for(self.listen, record=lambda: seen.append(
            (self._value('winches/encoders'), self._value('thrusters/state'))))
        lengths = np.array([s[0] for s in seen if s[0] is not None])
        spread = float(np.max(np.ptp(lengths, axis=0))) if len(lengths) else float('nan')
        out = [Check('start-up: drums held', verdict(spread <= contract.HOLD_TOLERANCE),
                     f'moved {1e3 * spread:.1f} mm in {self.listen:g} s',
                     f'<= {1e3 * contract.HOLD_TOLERANCE:g} mm before any command')]
        esc = [s[1] for s in seen if s[1] is not None]
        if esc:
            worst = float(np.max(np.abs(esc)))
            out.append(Check('start-up: thrusters stopped', verdict(worst <= 0.5),
                             f'{worst:.2f} N', '<= 0.5 N before any command'))
        return out

    def _modes(self) -> list[Check]:
        out = []
        T = self.test_tension
        seen = self._phase(1.2, TENSION, T)
        late = [s[2] for s in seen if s[0] >= 0.8 and s[2] is not None]
        # The mean of each cable over the last 0.4 s: the loop's tracking, not its noise.
        err = float(np.max(np.abs(np.mean(late, axis=0) - T))) if late else float('inf')
        need = contract.TENSION_TOLERANCE + contract.TENSION_FRACTION * T
        out.append(Check('MODE_TENSION', verdict(err <= need),
                         f'load cells (0.4 s means) within {err:.1f} N of {T:g} N after 0.8 s',
                         f'within {need:g} N after 0.8 s'))
        seen = self._phase(1.0, HOLD)
        held = np.array([s[1] for s in seen if s[0] >= 0.2 and s[1] is not None])
        spread = float(np.max(np.ptp(held, axis=0))) if len(held) else float('inf')
        out.append(Check('MODE_HOLD', verdict(spread <= contract.HOLD_TOLERANCE),
                         f'drums moved {1e3 * spread:.1f} mm in 0.8 s',
                         f'<= {1e3 * contract.HOLD_TOLERANCE:g} mm (drum locked)'))
        seen = self._phase(1.2, SLACK)
        late = [s[2] for s in seen if s[0] >= 0.8 and s[2] is not None]
        worst = float(np.max(np.abs(np.mean(late, axis=0)))) if late else float('inf')
        out.append(Check('MODE_SLACK', verdict(worst <= contract.SLACK_TENSION),
                         f'load cells read {worst:.1f} N on average after 0.8 s',
                         f'<= {contract.SLACK_TENSION:g} N (drum free-spooling)'))
        seen = self._phase(TAKE_UP_TIME + 0.2, TENSION, T, until=lambda s: s[2] is not None
                           and bool(np.all(s[2] >= 0.5 * T)))
        # Each cable's first taut reading (the monitor's own test: half the command or more).
        firsts = [next((s[0] for s in seen if s[2] is not None and s[2][k] >= 0.5 * T), None)
                  for k in range(len(self.cables))]
        never = [n for n, f in zip(self.cables, firsts) if f is None]
        taut = None if never else max(f for f in firsts if f is not None)
        out.append(Check('slack -> taut', verdict(taut is not None and taut <= TAKE_UP_TIME),
                         f'never taut: {", ".join(never)}' if never else
                         f'the last cable taut after {taut:.2f} s',
                         f'<= {TAKE_UP_TIME:g} s (health.take_up_time)'))
        start = self._value('winches/encoders')
        if start is not None:
            target = start + 0.005
            seen = self._phase(1.0, LENGTH, lengths=target)
            final = seen[-1][1] if seen and seen[-1][1] is not None else start
            err = float(np.max(np.abs(final - target)))
            out.append(Check('MODE_LENGTH (optional)', verdict(err <= contract.HOLD_TOLERANCE,
                                                                optional=True),
                             f'{1e3 * err:.1f} mm from a 5 mm step after 1 s',
                             f'<= {1e3 * contract.HOLD_TOLERANCE:g} mm, or refused (never sent '
                             'by the suite)'))
        self._phase(0.5, HOLD)
        return out

    def _thruster_check(self) -> list[Check]:
        forces = PROBE_FORCE * np.array([(-1.0) ** k for k in range(len(self.thrusters))])
        seen = self._phase(1.0, HOLD, forces=forces)
        late = [s[3] for s in seen if s[0] >= 0.5 and s[3] is not None]
        if not late:
            return [Check('thrusters follow the command', 'warn', 'no thrusters/state',
                          'optional ESC telemetry')]
        err = float(np.max(np.abs(np.array(late) - forces)))
        need = contract.THRUST_TOLERANCE + contract.THRUST_FRACTION * PROBE_FORCE
        return [Check('thrusters follow the command', verdict(err <= need),
                      f'ESC within {err:.2f} N of +-{PROBE_FORCE:g} N after 0.5 s',
                      f'within {need:g} N')]

    def _setpoint_rules(self) -> list[Check]:
        """A non-finite setpoint holds that winch (a NaN tension) or stops that thruster (a NaN
        force); a command naming other actuators (a subset) is ignored whole."""
        out = []
        T = self.test_tension
        self._phase(0.6, TENSION, T)
        tensions = np.full(len(self.cables), T)
        tensions[0] = np.nan
        forces = PROBE_FORCE * np.array([(-1.0) ** k for k in range(len(self.thrusters))])
        forces[0] = np.nan
        seen = self._phase(0.8, TENSION, tensions, forces=forces)
        lengths = np.array([s[1][0] for s in seen if s[0] >= 0.2 and s[1] is not None])
        moved = float(np.ptp(lengths)) if len(lengths) else float('inf')
        finite = all(np.all(np.isfinite(v)) for s in seen for v in s[1:] if v is not None)
        out.append(Check('NaN tension: that winch holds', verdict(
            moved <= contract.HOLD_TOLERANCE and finite),
            f'{self.cables[0]} moved {1e3 * moved:.1f} mm in 0.6 s'
            + ('' if finite else '; a reading was not finite'),
            f'<= {1e3 * contract.HOLD_TOLERANCE:g} mm, every reading finite'))
        esc = [s[3] for s in seen if s[0] >= 0.5 and s[3] is not None]
        if esc:
            worst = float(np.max(np.abs(np.array(esc)[:, 0])))
            out.append(Check('NaN force: that thruster stops', verdict(worst <= 0.5),
                             f'{self.thrusters[0]} at {worst:.2f} N', '<= 0.5 N'))
        # The others named, not the first: ignored whole, the last valid command kept.
        self._phase(0.6, HOLD)
        start, seen2 = time.monotonic(), []
        held = self._value('winches/encoders')
        hold_at = np.full(len(self.cables), np.nan) if held is None else held

        def command() -> None:
            self._winches(HOLD, hold_at, 0.0)
            self._thrust(np.full(len(self.thrusters) - 1, PROBE_FORCE), self.thrusters[1:])

        def record() -> bool:
            seen2.append((time.monotonic() - start, self._value('thrusters/state')))
            return False
        self._spin_for(0.45, command, record)
        esc2 = [f for t, f in seen2 if t >= 0.2 and f is not None]
        if esc2:
            worst = float(np.max(np.abs(esc2)))
            out.append(Check('names: a subset is ignored', verdict(worst <= 0.5),
                             f'thrusters at {worst:.2f} N under a command naming '
                             f'{len(self.thrusters) - 1} of {len(self.thrusters)}',
                             '<= 0.5 N (the last valid command, 0 N, kept)'))
        self._phase(0.3, HOLD)
        return out

    def _watchdogs(self) -> list[Check]:
        """Command a pull and a thrust, then nothing: the driver must hold and stop."""
        forces = PROBE_FORCE * np.array([(-1.0) ** k for k in range(len(self.thrusters))])
        self._phase(1.0, TENSION, self.test_tension, forces=forces)
        start, seen = time.monotonic(), []
        self._spin_for(1.5, record=lambda: seen.append(
            (time.monotonic() - start, self._value('winches/encoders'),
             self._value('thrusters/state'))))
        limit = contract.WATCHDOG_TIMEOUT + contract.WATCHDOG_ALLOWANCE
        out = []
        esc = [(t, f) for t, _, f in seen if f is not None]
        if esc:
            moving = [t for t, f in esc if np.max(np.abs(f)) > 0.5]
            stopped = max(moving, default=0.0)
            out.append(Check('watchdog: thrusters stop', verdict(stopped <= limit and
                                                                  bool(esc) and esc[-1][0] > limit),
                             f'stopped {stopped:.2f} s after the last command',
                             f'<= {limit:g} s ({contract.WATCHDOG_TIMEOUT:g} s timeout)'))
        held = np.array([v for t, v, _ in seen if t >= limit and v is not None])
        spread = float(np.max(np.ptp(held, axis=0))) if len(held) > 1 else float('inf')
        out.append(Check('watchdog: drums hold', verdict(spread <= contract.HOLD_TOLERANCE),
                         f'moved {1e3 * spread:.1f} mm from {limit:g} s to 1.5 s after the last '
                         'command', f'<= {1e3 * contract.HOLD_TOLERANCE:g} mm'))
        return out


def check_driver(model: HctRovModel, namespace: str, listen: float, force: bool = False) -> int:
    """Run the checks, print the table; the exit code says whether the driver passed (3: no
    check ran, for no driver or another commander on its topics, unless `force`)."""
    rclpy.init()
    check = DriverCheck(model, namespace, listen)
    try:
        checks = check.run(force=force)
    finally:
        check.executor.shutdown()
        check.node.destroy_node()
        rclpy.try_shutdown()
    print(contract.table(checks))
    if len(checks) == 1 and checks[0].failed:
        return EXIT_NO_DRIVER
    return EXIT_FAILED if any(c.failed for c in checks) else EXIT_PASSED

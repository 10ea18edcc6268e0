"""trajectory_node: quintic plans to goal poses, published as a reference stream.

Goals:      goal_pose (geometry_msgs/PoseStamped, a 6-DOF goal), RViz's "2D Goal Pose" on
            /goal_pose (`goal_2d.topic`: x, y and yaw from the click, the current depth,
            roll and pitch, or `goal_2d.depth`), the MoveTo action
            (hct_rov_msgs/action/MoveTo), or a mission file (parameter `mission_file`).
Publishes:  reference (hct_rov_msgs/TrajectorySetpoint) at `rate`, path (nav_msgs/Path),
            payload (std_msgs/Float64) at mission events, /diagnostics.
Subscribes: payload (for the feasibility check), estimated_pose (for the final error).

Every new goal is planned from the current reference, with its velocity and acceleration, so
it pre-empts the running move without a jump; after arrival the last pose is held.
"""

from __future__ import annotations

# First, before the seconds of imports below: a Ctrl-C during them stops the node.
from hct_rov_control.nodes.stop import catch_stop_signals_early

catch_stop_signals_early(__name__, 'trajectory_node')

import math
from collections import deque

import numpy as np
import pinocchio as pin
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from hct_rov_control.capacity import check_actuators, margin_box
from hct_rov_control.dynamics import Payload
from hct_rov_control.exceptions import GoalRejected, HctRovError, ModelError
from hct_rov_control.kinematics import pose_to_se3, se3_to_pose
from hct_rov_control.model import positive_parameter
from hct_rov_control.nodes.common import (ERROR, INPUT_QOS, LATCHED_QOS, OK, WARN, all_parameters,
                                          array_to_twist,
                                          declare, declare_model, diagnostic, listened, output_qos,
                                          pose_msg_to_se3, run, se3_to_pose_msg, stamp_ns,
                                          validated_update)
from hct_rov_control.nodes.markers import plan_markers
from hct_rov_control.preflight import check_plan
from hct_rov_control.trajectory import (UNKNOWN, Limits, Plan, Segment, Setpoint, Settling,
                                        check_goal, goal_from_2d_click, goal_from_quaternion_pose,
                                        load_mission, segment_from)
from hct_rov_msgs.action import MoveTo
from hct_rov_msgs.msg import TrajectorySetpoint

#: `feasibility_mode` values that turn the pre-flight check off. "none" is the one to write:
#: an unquoted `off` in YAML (a params file, `-p`) is the boolean false, which this string
#: parameter refuses; "off" stays accepted as a string.
NO_CHECK = ('none', 'off')

#: The longest move a goal may ask for [s].
MAX_DURATION = 3600.0

LIMIT_PARAMETERS = (
    ('trajectory.max_linear_velocity', 'Speed limit of planned moves [m/s].'),
    ('trajectory.max_angular_velocity', 'Rotation rate limit [rad/s].'),
    ('trajectory.max_linear_acceleration', 'Acceleration limit [m/s^2].'),
    ('trajectory.max_angular_acceleration', 'Angular acceleration limit [rad/s^2].'),
    ('trajectory.min_duration', 'Shortest move [s].'),
    ('workspace.min', 'Lower corner of the goal box in the world frame [m].'),
    ('workspace.max', 'Upper corner of the goal box in the world frame [m].'),
    ('workspace.max_roll_pitch', 'Largest goal roll and pitch [rad].'),
)


#: The default reference rate [Hz] (`rate`).
RATE = 50.0


class TrajectoryNode(Node):

    NODE_NAME = 'trajectory_node'

    def __init__(self) -> None:
        super().__init__('trajectory_node')
        self.model = declare_model(self)
        defaults = Limits()
        default_values = {
            'trajectory.max_linear_velocity': defaults.max_linear_velocity,
            'trajectory.max_angular_velocity': defaults.max_angular_velocity,
            'trajectory.max_linear_acceleration': defaults.max_linear_acceleration,
            'trajectory.max_angular_acceleration': defaults.max_angular_acceleration,
            'trajectory.min_duration': defaults.min_duration,
            'workspace.min': defaults.workspace_min.tolist(),
            'workspace.max': defaults.workspace_max.tolist(),
            'workspace.max_roll_pitch': defaults.max_roll_pitch,
        }
        for name, text in LIMIT_PARAMETERS:
            declare(self, name, default_values[name], text, dynamic_typing=True)
        rate = declare(self, 'rate', RATE, 'Reference publication rate [Hz].', read_only=True)
        if not (isinstance(rate, float) and math.isfinite(rate) and 0.0 < rate <= 1000.0):
            raise ModelError('rate', rate, 'expected a rate in (0, 1000] Hz')
        declare(self, 'mission_file', '', 'Mission YAML to fly at start ("" for none).',
                read_only=True)
        declare(self, 'mission_payload_kg', -1.0, 'Override of the mission file\'s payload_kg '
                '[kg]; -1 keeps the file\'s.', read_only=True)
        declare(self, 'mission_payload_unknown', False, 'Fly the mission with no payload '
                'planned (its mass "unknown"): the allocator weighs it.', read_only=True)
        self.mission_delay = declare(
            self, 'mission_start_delay', 0.0, 'Hold home this long before flying the mission, '
            'so the estimator and the cable tensions settle first [s].', read_only=True)
        if not (isinstance(self.mission_delay, float) and math.isfinite(self.mission_delay)
                and self.mission_delay >= 0):
            raise ModelError('mission_start_delay', self.mission_delay, 'expected a time >= 0 [s]')
        self.exit_after_mission = declare(
            self, 'exit_after_mission', -1.0, 'Exit (code 0) this long after the mission ends, '
            'which ends a launch that flies one mission [s]; -1 for never.', read_only=True)
        if not (isinstance(self.exit_after_mission, float) and
                math.isfinite(self.exit_after_mission)):
            raise ModelError('exit_after_mission', self.exit_after_mission, 'expected a time [s]')
        self.mission_end: float | None = None
        declare(self, 'feasibility_mode', 'hct', 'Actuation the pre-flight check of every goal '
                'and mission assumes (the capacity model): "hct", "rov" (cables slack) or "none" '
                '(no check).')
        declare(self, 'disabled_actuators', [''], 'Cables or thrusters declared failed: the '
                'pre-flight check flies without them (set it beside allocator_node\'s).')
        declare(self, 'capacity.margin', [0.0] * 6, 'Disturbance box half widths [FX, FY, FZ, '
                'MX, MY, MZ] [N, N m] every corner of which the pre-flight check must hold.')
        declare(self, 'mission.require_fault_tolerance', False, 'Also refuse a goal or mission '
                'on which the loss of any single actuator would leave the payload beyond '
                'capacity.')
        declare(self, 'path_points', 50, 'Poses in the published path.')
        declare(self, 'mission.tolerance', 0.05, 'A goal is reached when the estimated pose is '
                'this close to it [m], and settled (the MoveTo result\'s success).')
        declare(self, 'mission.settle_speed', Settling.max_speed, 'A goal is reached once the '
                'estimated position moves slower than this [m/s] over mission.settle_time.')
        declare(self, 'mission.settle_time', Settling.hold, 'How long the estimate must stay '
                'within mission.tolerance, and slower than mission.settle_speed, before a goal '
                'is reached [s].')
        declare(self, 'arrival_timeout', 10.0, 'After the reference arrives, how long the '
                'estimate may take to come within mission.tolerance before MoveTo fails [s].')
        self._configure(all_parameters(self))()
        validated_update(self, self._configure)

        self.start_at = declare(
            self, 'start_at', 'estimate', 'Where the reference starts: "estimate", the first '
            'estimated pose (nothing is published before it, so a vehicle powered up away from '
            'home is held where it is); "home", mission.home at once (lockstep simulation, whose '
            'vehicle starts there).', read_only=True)
        if self.start_at not in ('estimate', 'home'):
            raise ModelError('start_at', self.start_at, 'expected "estimate" or "home"')
        self.payload = Payload()
        self.estimated = None
        self.plan: Plan | None = self._hold_plan(self.model.home) \
            if self.start_at == 'home' else None
        self._events_done = 0
        self._goal_serial = 0
        out = output_qos(self.get_parameter('use_sim_time').value)
        self.pub_reference = self.create_publisher(TrajectorySetpoint, 'reference', out)
        self.pub_path = self.create_publisher(Path, 'path', LATCHED_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', 10)
        self._last_event = ''  #: the mission's last event, and when, for the phase marker
        self.pub_payload = self.create_publisher(Float64, 'payload', LATCHED_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', out)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal_pose, INPUT_QOS)
        goal_2d = declare(self, 'goal_2d.topic', '/goal_pose', 'Where 2-D goals come from (RViz\'s '
                          '"2D Goal Pose" tool publishes on /goal_pose in the fixed frame, at '
                          'z = 0): x, y and yaw are taken from the click, the rest from the '
                          'current reference; "" ignores them.', read_only=True)
        self._goal_2d_depth = declare(self, 'goal_2d.depth', -1.0, 'The height a 2-D goal goes '
                                      'to [m, world frame]; negative: the current reference\'s.',
                                      read_only=True)
        if goal_2d:
            self.create_subscription(PoseStamped, goal_2d, self._on_goal_2d, INPUT_QOS)
        self.create_subscription(Float64, 'payload', self._on_payload, INPUT_QOS)
        #: the recent estimated positions [(stamp [s], position [m])], for the settling
        self._track: deque[tuple[float, np.ndarray]] = deque()
        self.create_subscription(PoseWithCovarianceStamped, 'estimated_pose',
                                 self._on_estimate, INPUT_QOS)
        self.action = ActionServer(self, MoveTo, 'move_to', self._execute,
                                   goal_callback=lambda _g: GoalResponse.ACCEPT,
                                   cancel_callback=lambda _g: CancelResponse.ACCEPT)
        self._ticks = 0
        self._diagnostics_every = max(1, int(rate))  # about 1 Hz
        #: (node time [s], future) of each coroutine waiting in `_sleep`, woken by the tick
        self._sleepers: list[tuple[float, Future]] = []
        self.create_timer(1.0 / rate, self._tick)
        self.plan_start = self._now()
        self.mission: Plan | None = None
        self.refusal = ''
        mission = self.get_parameter('mission_file').value
        if mission:
            override = self.get_parameter('mission_payload_kg').value
            if self.get_parameter('mission_payload_unknown').value:
                override = UNKNOWN
            # Loaded (and refused, when bad) now; flown from the first tick that has a clock.
            self.mission = load_mission(mission, self.model, self.limits,
                                        override if override == UNKNOWN or override >= 0
                                        else None)
            try:
                self.preflight(self.mission, 0.0)
            except GoalRejected as exc:
                self._refuse_mission(mission, exc)
            else:
                self.get_logger().info(f'mission {mission}: {self.mission.duration:.1f} s, '
                                       f'{len(self.mission.events)} events, starting '
                                       f'{self.mission_delay:g} s after the clock runs')

    def _refuse_mission(self, mission: str, exc: GoalRejected) -> None:
        """Fly nothing: hold where the vehicle is, say why (log and /diagnostics), and end a
        launch that was to fly this one mission."""
        self.mission = None
        self.refusal = f'mission {mission} refused: {exc.reason}'
        self.get_logger().error(self.refusal)
        self.pub_diagnostics.publish(diagnostic(self, ERROR, self.refusal))
        if self.exit_after_mission >= 0:
            self.mission_end = -math.inf

    def preflight(self, plan: Plan, carried_kg: float) -> None:
        """The capacity model's check of `plan` with the actuators not declared failed.

        Raises:
            GoalRejected: field "capacity", the reason naming the time, pose, fault case and
                missing wrench.
        """
        if self.feasibility_mode in NO_CHECK:
            return
        lost = self.disabled + (self.model.cables.names if self.feasibility_mode == 'rov' else ())
        report = check_plan(self.model, plan, tuple(dict.fromkeys(lost)), self.margin,
                            self.require_fault_tolerance, carried_kg=carried_kg)
        reason = report.reason(self.require_fault_tolerance)
        if reason:
            raise GoalRejected('capacity', report.shortfall.case.name if report.shortfall
                               else 'single loss', reason)

    def _start_mission(self, now: float) -> None:
        start = now + self.mission_delay
        assert self.mission is not None  # (called with one loaded)
        plan = self.mission.shifted(start)
        self._install(plan, start)
        self.mission = None
        self.mission_end = plan.duration
        self.get_logger().info(f'flying the mission from t = {start:.2f} s')

    # -- parameters ---------------------------------------------------------------------------

    def _configure(self, values):
        limits = Limits.from_parameters(values)
        mode = values['feasibility_mode']
        if mode not in ('hct', 'rov', *NO_CHECK):
            raise ModelError('feasibility_mode', mode, 'expected "hct", "rov" or "none"')
        points = values['path_points']
        if not isinstance(points, int) or not 2 <= points <= 10000:
            raise ModelError('path_points', points, 'expected an integer in [2, 10000]')
        settling = Settling(positive_parameter(values, 'mission.tolerance', Settling.tolerance),
                            positive_parameter(values, 'mission.settle_speed',
                                               Settling.max_speed),
                            positive_parameter(values, 'mission.settle_time', Settling.hold,
                                               allow_zero=True))
        arrival = positive_parameter(values, 'arrival_timeout', 10.0)
        disabled = check_actuators(self.model, [n for n in values['disabled_actuators'] if n],
                                   'disabled_actuators')
        margin = margin_box(values['capacity.margin']).tolist()
        tolerant = values['mission.require_fault_tolerance']
        if not isinstance(tolerant, bool):
            raise ModelError('mission.require_fault_tolerance', tolerant, 'expected true or false')

        def commit() -> None:
            self.limits = limits
            self.feasibility_mode = mode
            self.disabled, self.margin, self.require_fault_tolerance = disabled, margin, tolerant
            self.settling, self.arrival_timeout = settling, arrival
        return commit

    # -- time ---------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- goals --------------------------------------------------------------------------------

    def _on_payload(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0:
            self.payload = Payload(mass_in_water=msg.data)

    def _current(self) -> Setpoint:
        if self.plan is None:
            raise GoalRejected('goal', 'before the first estimated pose', 'the reference starts '
                               'where the vehicle is (start_at: estimate): no estimate yet')
        return self.plan.sample(self._now())

    def _hold_plan(self, pose) -> Plan:
        return Plan([Segment(np.asarray(pose, dtype=float), np.asarray(pose, dtype=float), 1.0,
                             self._now())], [])

    def plan_to(self, goal: np.ndarray, frame_id: str, duration: float = 0.0) -> Segment:
        """Validate `goal` and replace the running plan by a move to it.

        Raises:
            GoalRejected: the goal (or the path to it) is not acceptable; the plan is unchanged.
        """
        goal = check_goal(goal, frame_id, self.model, self.limits)
        if not (math.isfinite(duration) and 0 <= duration <= MAX_DURATION):
            raise GoalRejected('duration', duration, f'must be in [0, {MAX_DURATION:g}] s (0: '
                               'shortest)')
        current = self._current()
        seg = segment_from(current, goal, self.limits, duration or None,
                           index=current.segment + 1)
        self.preflight(Plan([seg], []), self.payload.mass_in_water)
        self._install(Plan([seg], []), seg.t0)
        self.mission = None  # a goal pre-empts a mission that has not started yet
        self.refusal = ''
        self.mission_end = None
        self._goal_serial += 1
        self.get_logger().info(
            f'new goal {np.round(goal, 3).tolist()} in {seg.T:.1f} s (pre-empts the running move)')
        return seg

    def _install(self, plan: Plan, start: float) -> None:
        self.plan = plan
        self.plan_start = start
        self._events_done = 0
        self._publish_path()

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        try:
            goal = goal_from_quaternion_pose([p.x, p.y, p.z], [q.x, q.y, q.z, q.w])
            self.plan_to(goal, msg.header.frame_id)
        except HctRovError as exc:
            self.get_logger().warning(str(exc))
            self.pub_diagnostics.publish(diagnostic(self, WARN, str(exc)))

    def _on_goal_2d(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        try:
            depth = self._goal_2d_depth if self._goal_2d_depth >= 0.0 else None
            goal = goal_from_2d_click([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                      se3_to_pose(self._current().oMb), depth)
            self.plan_to(goal, msg.header.frame_id)
        except HctRovError as exc:
            self.get_logger().warning(f'2-D goal: {exc}')
            self.pub_diagnostics.publish(diagnostic(self, WARN, f'2-D goal: {exc}'))

    async def _sleep(self, seconds: float) -> None:
        """Yield to the executor for `seconds` of node time (the node is single-threaded),
        to the next tick of the reference timer after it.

        No timer is created or destroyed while the node spins: the events executors' timers
        managers have lost running timers when others came and went (rclcpp's did:
        ros2/rclcpp#2375, #2586). Seen once with a timer per sleep, a driver killed on a
        loaded machine: the action's feedback went on while no reference reached the
        allocator for the remaining 15 s (the cause not confirmed; docs/timing.md, "Wall-clock
        time")."""
        done = Future()
        self._sleepers.append((self._now() + seconds, done))
        await done

    def _tick(self) -> None:
        if self._sleepers:
            now = self._now()
            due = [done for t, done in self._sleepers if t <= now]
            self._sleepers = [(t, done) for t, done in self._sleepers if t > now]
            for done in due:
                done.set_result(None)
        self._publish()

    async def _execute(self, handle) -> MoveTo.Result:
        target = handle.request.target
        p, q = target.pose.position, target.pose.orientation
        try:
            goal = goal_from_quaternion_pose([p.x, p.y, p.z], [q.x, q.y, q.z, q.w])
            seg = self.plan_to(goal, target.header.frame_id, handle.request.duration)
        except HctRovError as exc:
            self.get_logger().warning(str(exc))
            self.pub_diagnostics.publish(diagnostic(self, WARN, str(exc)))
            handle.abort()
            return MoveTo.Result(success=False, message=str(exc))
        serial = self._goal_serial
        oMgoal = pose_to_se3(goal)
        while rclpy.ok(context=self.context):
            if handle.is_cancel_requested:
                handle.canceled()
                return self._result(oMgoal, False, 'canceled')
            if serial != self._goal_serial:
                handle.abort()
                return self._result(oMgoal, False, 'pre-empted by a newer goal')
            sp = self._current()
            gap = distance_to_goal(sp.oMb, oMgoal)
            handle.publish_feedback(MoveTo.Feedback(
                progress=float(sp.progress), distance_to_go=gap[0], angle_to_go=gap[1],
                time_to_go=float(max(seg.t_end - self._now(), 0.0))))
            if sp.holding:
                break
            await self._sleep(0.1)
        # The reference is there; the vehicle is there when its estimate says it has settled.
        arrived_ref = self._now()
        while rclpy.ok(context=self.context):
            if self.settling.unsettled(self._track, oMgoal.translation) is None:
                handle.succeed()
                return self._result(oMgoal, True, 'arrived')
            if self._now() - arrived_ref >= self.arrival_timeout or \
                    serial != self._goal_serial or handle.is_cancel_requested:
                break
            await self._sleep(0.1)
        if handle.is_cancel_requested:
            handle.canceled()
            return self._result(oMgoal, False, 'canceled')
        handle.abort()
        if serial != self._goal_serial:
            return self._result(oMgoal, False, 'pre-empted by a newer goal')
        said = self.settling.unsettled(self._track, oMgoal.translation)
        return self._result(oMgoal, False, f'not arrived: the reference reached the goal but '
                            f'{said} {self.arrival_timeout:g} s later')

    def _on_estimate(self, msg: PoseWithCovarianceStamped) -> None:
        self.estimated = msg
        p = msg.pose.pose.position
        t = stamp_ns(msg.header.stamp) * 1e-9
        if self._track and t <= self._track[-1][0]:
            self._track.clear()  # the estimates' clock went back: a new timeline
        self._track.append((t, np.array([p.x, p.y, p.z])))
        # Kept: the settling window and one sample before it.
        while len(self._track) > 2 and self._track[1][0] < t - self.settling.hold:
            self._track.popleft()

    def _result(self, oMgoal, success: bool, message: str) -> MoveTo.Result:
        # The final error is the estimate's when there is one, else the reference's.
        if self.estimated is not None:
            oMb = pose_msg_to_se3(self.estimated.pose.pose)
            source = 'estimated pose'
        else:
            oMb = self._current().oMb
            source = 'reference'
        position_error, orientation_error = distance_to_goal(oMb, oMgoal)
        return MoveTo.Result(success=success, message=f'{message} (error from the {source})',
                             position_error=position_error, orientation_error=orientation_error)

    # -- output -------------------------------------------------------------------------------

    def _publish(self) -> None:
        now = self._now()
        if self.plan is None and not self._start_at_estimate(now):
            return
        if self.mission is not None and now > 0.0:  # with use_sim_time, 0 until /clock runs
            self._start_mission(now)
        if self.exit_after_mission >= 0 and self.mission_end is not None and \
                now >= self.mission_end + self.exit_after_mission:
            self.get_logger().info(f'mission flown (ended at t = {self.mission_end:.2f} s): '
                                   'exiting, as exit_after_mission asks')
            # Shutting the context down ends spin() in run(), which exits with 0.
            self.mission_end = None
            rclpy.try_shutdown(context=self.context)
            return
        plan = self.plan
        assert plan is not None  # (installed above, or returned)
        sp = plan.sample(now)
        due = [e for e in plan.events[self._events_done:] if e.t <= now]
        self._events_done += len(due)
        mass = plan.payload_at(now) if plan.events else None
        fraction = plan.payload_fraction_at(now) if plan.events else -1.0
        kg_rate, fraction_rate = plan.payload_rates_at(now) if plan.events \
            else (0.0, 0.0)
        for event in due:
            kg = 'unknown mass' if event.mass_in_water is None else \
                f'{event.mass_in_water:g} kg in water'
            self.get_logger().info(f'mission event {event.kind} ({kg}, over '
                                   f'{plan.payload_ramp:g} s)')
            self._last_event = f'{event.kind} at {event.t - self.plan_start:.1f} s'
        if mass is not None and mass != self.payload.mass_in_water:
            # The mission's payload profile, ramps included, is the one everyone follows.
            self.payload = Payload(mass_in_water=mass)
            self.pub_payload.publish(Float64(data=mass))
        msg = TrajectorySetpoint(progress=float(sp.progress), segment=int(sp.segment),
                                 holding=bool(sp.holding),
                                 time_from_start=float(now - self.plan_start),
                                 payload_kg=-1.0 if mass is None or not plan.payload_known
                                 else float(mass), payload_fraction=float(fraction),
                                 payload_kg_rate=float(kg_rate) if plan.payload_known
                                 else 0.0, payload_fraction_rate=float(fraction_rate))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.model.frame_id
        se3_to_pose_msg(sp.oMb, msg.pose)
        array_to_twist(sp.twist, msg.twist)
        array_to_twist(sp.accel, msg.accel)
        self.pub_reference.publish(msg)
        self._ticks += 1
        if self._ticks % self._diagnostics_every == 0 and listened(self.pub_markers):
            phase = (f'segment {sp.segment + 1} of {len(plan.segments)}: '
                     f'{"holding" if sp.holding else "moving"}'
                     + (f'; last event {self._last_event}' if self._last_event else ''))
            self.pub_markers.publish(plan_markers(self.model, plan.sample(plan.duration).oMb,
                                                  phase, msg.header.stamp))
        if self._ticks % self._diagnostics_every == 0 and listened(self.pub_diagnostics):
            self.pub_diagnostics.publish(diagnostic(
                self, ERROR if self.refusal else OK,
                self.refusal or ('holding' if sp.holding else 'moving'),
                {'segment': sp.segment, 'progress': f'{sp.progress:.3f}',
                 'payload_kg': self.payload.mass_in_water}))

    def _start_at_estimate(self, now: float) -> bool:
        """Hold the first estimated pose; until there is one, say what is awaited (1 Hz)."""
        if self.estimated is None:
            self._ticks += 1
            if self._ticks % self._diagnostics_every == 1:
                self.pub_diagnostics.publish(diagnostic(
                    self, WARN, 'waiting for the first estimated_pose: the reference starts '
                    'where the vehicle is'))
            return False
        pose = se3_to_pose(pose_msg_to_se3(self.estimated.pose.pose))
        self.plan, self.plan_start = self._hold_plan(pose), now
        self.get_logger().info(f'holding the first estimated pose {np.round(pose, 3).tolist()}')
        return True

    def _publish_path(self) -> None:
        path = Path()
        path.header.stamp = self.get_clock().now().to_msg()
        path.header.frame_id = self.model.frame_id
        n = self.get_parameter('path_points').value
        plan = self.plan
        if plan is None:
            return
        for t in np.linspace(plan.segments[0].t0, plan.duration, n):
            ps = PoseStamped()
            ps.header = path.header
            se3_to_pose_msg(plan.sample(float(t)).oMb, ps.pose)
            path.poses.append(ps)
        self.pub_path.publish(path)


def distance_to_goal(oMb: pin.SE3, oMgoal: pin.SE3) -> tuple[float, float]:
    """Distance [m] and rotation angle [rad] from a placement to the goal."""
    return (float(np.linalg.norm(oMb.translation - oMgoal.translation)),
            float(np.linalg.norm(pin.log3(oMgoal.rotation.T @ oMb.rotation))))


def main(args=None) -> None:
    run(TrajectoryNode, args)


if __name__ == '__main__':
    main()

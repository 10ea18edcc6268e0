"""trajectory_node as a real process: goals from another process, a reference that ends there."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped

from hct_rov_control.kinematics import pose_to_se3
from hct_rov_control.nodes.common import pose_msg_to_se3, se3_to_pose_msg
from hct_rov_msgs.msg import TrajectorySetpoint

from conftest import hct_rov


def position(msg: TrajectorySetpoint) -> np.ndarray:
    p = msg.pose.position
    return np.array([p.x, p.y, p.z])


def start_node(processes, peer, *extra):
    node = processes.node('hct_rov_control.nodes.trajectory_node', '-r', '__ns:=/hct_rov',
                          '-p', 'start_at:=home', *extra)
    refs: list[TrajectorySetpoint] = []
    peer.node.create_subscription(TrajectorySetpoint, '/hct_rov/reference', refs.append, 100)
    assert peer.spin_until(lambda: len(refs) > 3, timeout=30), node.stderr
    return node, refs



def mirror_reference_as_estimate(peer, offset=(0.0, 0.0, 0.0)):
    """A perfect vehicle: its estimated pose is the reference (plus `offset` [m])."""
    pub = peer.node.create_publisher(PoseWithCovarianceStamped, '/hct_rov/estimated_pose', 10)

    def follow(ref: TrajectorySetpoint) -> None:
        msg = PoseWithCovarianceStamped()
        msg.header = ref.header
        msg.pose.pose = ref.pose
        msg.pose.pose.position.x += offset[0]
        msg.pose.pose.position.y += offset[1]
        msg.pose.pose.position.z += offset[2]
        pub.publish(msg)
    peer.node.create_subscription(TrajectorySetpoint, '/hct_rov/reference', follow, 100)


def test_goal_from_another_process_gives_a_reference_that_ends_there(processes, peer, lirmm):
    node, refs = start_node(processes, peer)
    mirror_reference_as_estimate(peer)
    # The reference starts at home and holds.
    np.testing.assert_allclose(position(refs[-1]), lirmm.home[:3], atol=1e-9)
    goal = [1.5, 2.0, 0.6, 0.0, 0.0, 0.3]
    client = processes.python('-m', 'hct_rov_control.cli', 'goal', *map(str, goal), '--duration',
                              '3', '--wait', '--timeout', '60')
    assert peer.spin_until(lambda: client.poll() is not None, timeout=60)
    out, err = client.communicate()
    assert client.returncode == 0, err
    assert 'progress' in out and 'arrived' in out
    peer.spin_for(0.5)
    last = refs[-1]
    assert last.holding
    oMgoal = pose_to_se3(goal)
    oMref = pose_msg_to_se3(last.pose)
    assert np.linalg.norm(oMref.translation - oMgoal.translation) < 1e-9
    # No jumps: between any two samples the reference moves slower than 0.5 m/s (this 3 s move
    # peaks at 0.3 m/s), judged by their stamps (a loaded machine may space the samples out).
    stamp = lambda m: m.header.stamp.sec + m.header.stamp.nanosec * 1e-9  # noqa: E731
    speeds = [np.linalg.norm(position(b) - position(a)) / max(stamp(b) - stamp(a), 1e-6)
              for a, b in zip(refs, refs[1:])]
    assert max(speeds) < 0.5
    assert node.poll() is None


def test_the_move_to_result_fails_when_the_estimate_is_not_at_the_goal(processes, peer):
    """The reference arrives, the vehicle (its estimate) stays 0.3 m off: `goal --wait` says
    so and exits 1, whatever the reference did."""
    start_node(processes, peer, '-p', 'arrival_timeout:=1.0')
    mirror_reference_as_estimate(peer, offset=(0.3, 0.0, 0.0))
    client = processes.python('-m', 'hct_rov_control.cli', 'goal', '1.5', '2.0', '0.6', '0', '0',
                              '0.3', '--duration', '2', '--wait', '--timeout', '60')
    assert peer.spin_until(lambda: client.poll() is not None, timeout=60)
    out, err = client.communicate()
    assert client.returncode == 1, (out, err)
    assert 'not arrived: the reference reached the goal but the estimate is 0.300 m from it, ' \
        'over mission.tolerance 0.05 m 1 s later' in err, err


def test_pre_emption_over_ros_keeps_the_reference_continuous(processes, peer, lirmm):
    _, refs = start_node(processes, peer)
    pub = peer.node.create_publisher(PoseStamped, '/hct_rov/goal_pose', 10)
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)

    def send(goal):
        msg = PoseStamped()
        msg.header.frame_id = 'pool'
        se3_to_pose_msg(pose_to_se3(goal), msg.pose)
        pub.publish(msg)

    send([1.6, 2.211, 0.2, 0.0, 0.0, -0.322645])
    peer.spin_for(3.0)
    refs.clear()
    send([1.2, 2.6, 0.8, 0.0, 0.0, 0.5])  # mid-move
    peer.spin_for(3.0)
    vel = np.array([[r.twist.linear.x, r.twist.linear.y, r.twist.linear.z] for r in refs])
    assert len(vel) > 100
    stamps = np.array([r.header.stamp.sec + r.header.stamp.nanosec * 1e-9 for r in refs])
    accel = np.linalg.norm(np.diff(vel, axis=0), axis=1) / np.maximum(np.diff(stamps), 1e-3)
    # Continuous: the velocity never changes faster than the 0.05 m/s^2 limit allows (a jump
    # of the reference would show as a huge rate); stamps absorb a loaded machine's jitter.
    assert np.max(accel) < 0.1
    assert np.max(np.linalg.norm(vel, axis=1)) > 0.01  # it is moving


def test_bad_goals_are_rejected_with_the_reason(processes, peer, lirmm):
    node, refs = start_node(processes, peer)
    diagnostics: list[DiagnosticArray] = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 50)
    bad = processes.python('-m', 'hct_rov_control.cli', 'goal', '5', '2', '0.5', '0', '0', '0',
                           '--wait', '--timeout', '30')
    assert peer.spin_until(lambda: bad.poll() is not None, timeout=40)
    _, err = bad.communicate()
    assert bad.returncode == 1
    assert 'x: outside the workspace box' in err
    pub = peer.node.create_publisher(PoseStamped, '/hct_rov/goal_pose', 10)
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    msg = PoseStamped()
    msg.header.frame_id = 'map'
    msg.pose.position.z = 0.5
    msg.pose.orientation.w = 1.0
    pub.publish(msg)
    assert peer.spin_until(lambda: any('frame_id' in s.message for d in diagnostics
                                       for s in d.status), timeout=10)
    msg.header.frame_id = 'pool'
    msg.pose.position.x = math.nan
    pub.publish(msg)
    assert peer.spin_until(lambda: any('must be finite' in s.message for d in diagnostics
                                       for s in d.status), timeout=10)
    # Nothing moved: still holding home.
    peer.spin_for(0.3)
    np.testing.assert_allclose(position(refs[-1]), lirmm.home[:3], atol=1e-9)
    assert node.poll() is None


def test_mission_file_emits_the_payload_event(processes, peer, tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text('payload_kg: 15.0\nsteps:\n'
                       '  - {goto: [1.6, 2.211, 0.9, 0.0, 0.0, -0.322645], duration: 1.0}\n'
                       '  - {event: attach_payload}\n  - {goto: home, duration: 1.0}\n')
    from std_msgs.msg import Float64
    payloads: list[Float64] = []
    from rclpy.qos import DurabilityPolicy, QoSProfile
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)  # a late joiner
    peer.node.create_subscription(Float64, '/hct_rov/payload', payloads.append, latched)
    _, refs = start_node(processes, peer, '-p', f'mission_file:={mission}')
    assert peer.spin_until(lambda: any(p.data == 15.0 for p in payloads), timeout=10)
    assert peer.spin_until(lambda: refs[-1].holding and refs[-1].segment == 1, timeout=10)



PAPER = Path(__file__).resolve().parent.parent / 'config' / 'missions' / 'paper.yaml'


@pytest.mark.parametrize('kg, disabled, case', [(320.0, '', 'case nominal'),
                                                (250.0, 'cable2', 'case cable2')])
def test_a_mission_beyond_capacity_is_refused_and_nothing_moves(processes, peer, lirmm, kg,
                                                                disabled, case):
    diagnostics: list[DiagnosticArray] = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 50)
    node, refs = start_node(processes, peer, '-p', f'mission_file:={PAPER}', '-p',
                            f'mission_payload_kg:={kg}', '-p',
                            f'disabled_actuators:=[{disabled!r}]')
    said = lambda: [s.message for d in diagnostics for s in d.status  # noqa: E731
                    if 'refused' in s.message]
    assert peer.spin_until(lambda: bool(said()), timeout=10), node.stderr
    assert said()[0].startswith(f'mission {PAPER} refused: beyond capacity at t = ')
    assert case in said()[0] and 'missing wrench [' in said()[0]
    peer.spin_for(1.0)
    assert refs[-1].holding and refs[-1].segment == 0
    np.testing.assert_allclose([position(r) for r in refs], [lirmm.home[:3]] * len(refs), atol=1e-9)


def test_the_nominal_250_kg_mission_is_accepted(processes, peer):
    _, refs = start_node(processes, peer, '-p', f'mission_file:={PAPER}', '-p',
                         'mission_payload_kg:=250.0')
    assert peer.spin_until(lambda: not refs[-1].holding, timeout=10)


def test_a_goal_rov_only_with_250_kg_is_refused_on_the_action_result(processes, peer):
    from std_msgs.msg import Float64

    start_node(processes, peer, '-p', 'feasibility_mode:=rov')
    pub = peer.node.create_publisher(Float64, '/hct_rov/payload', 10)
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    pub.publish(Float64(data=250.0))
    peer.spin_for(0.3)
    client = processes.python('-m', 'hct_rov_control.cli', 'goal', '1.6', '2.211', '0.5', '0',
                              '0', '-0.322645', '--wait', '--timeout', '30')
    assert peer.spin_until(lambda: client.poll() is not None, timeout=40)
    _, err = client.communicate()
    assert client.returncode == 1
    assert 'capacity: beyond capacity at t = ' in err and 'cable1+cable2+cable3+cable4' in err


def test_plan_cli_json_schema_and_rejection():
    proc = hct_rov('plan', '--from', '1.6', '2.211', '1', '0', '0', '-0.322645', '--to', '1.6',
               '2.211', '0', '0', '0', '-0.322645', '--duration', '40', '--rate', '2', '--json')
    assert proc.returncode == 0, proc.stderr
    plan = json.loads(proc.stdout)
    assert plan['duration'] == 40.0
    assert len(plan['t']) == len(plan['pose']) == len(plan['twist']) == len(plan['accel']) == 81
    assert plan['pose'][-1][2] == 0.0 and plan['twist'][-1] == [0.0] * 6
    assert max(abs(v[2]) for v in plan['twist']) == 1.0 / 40 * 15 / 8
    bad = hct_rov('plan', '--from', '1.6', '2.211', '1', '0', '0', '0', '--to', '1.6', '2.211',
              '-3', '0', '0', '0', '--json')
    assert bad.returncode == 2
    assert bad.stderr.strip() == ('hct-rov plan: error: --to: z: outside the workspace box '
                                  '[0, 1.5] m (got -3.0)')


def test_a_burst_of_1000_goals_in_a_second_leaves_a_consistent_plan(processes, peer, lirmm):
    """Valid and invalid goals interleaved, 1000 in about a second: the node stays up, the bad
    ones it sees are refused with their reason, each valid one pre-empts the last, and the
    reference ends at the final valid goal. (Its goal queue keeps the newest 10: older goals
    are superseded unseen, as the next goal would supersede them anyway.)"""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node, refs = start_node(processes, peer)
    diagnostics: list[DiagnosticArray] = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 1000)
    pub = peer.node.create_publisher(PoseStamped, '/hct_rov/goal_pose',
                                     QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    rng = np.random.default_rng(3)
    last_valid = None
    for k in range(1000):
        msg = PoseStamped()
        msg.header.frame_id = 'pool'
        goal = lirmm.home.copy()
        goal[:3] += rng.uniform(-0.3, 0.3, 3)
        if k % 3 == 1:
            goal[0] = math.nan
        elif k % 3 == 2:
            msg.header.frame_id = 'map'
        else:
            last_valid = goal
        se3_to_pose_msg(pose_to_se3(goal), msg.pose)
        pub.publish(msg)
        if k % 50 == 0:
            peer.spin_for(0.05)
    # It works through the backlog, keeps publishing, and ends at the last valid goal.
    assert peer.spin_until(lambda: node.poll() is None and refs[-1].holding and np.allclose(
        position(refs[-1]), last_valid[:3], atol=1e-6), timeout=120), position(refs[-1])
    rejected = [s.message for d in diagnostics for s in d.status if 'goal' in s.message.lower()
                or 'frame_id' in s.message or 'finite' in s.message]
    assert len(rejected) >= 10 and all('rejected' in r for r in rejected)
    assert node.poll() is None


def test_the_reference_starts_where_the_estimate_says_the_vehicle_is(processes, peer, lirmm):
    """A vehicle powered up 0.44 m from home is held where it is: no reference before the first
    estimate, then the estimated pose, with no goal and no plan."""
    node = processes.node('hct_rov_control.nodes.trajectory_node', '-r', '__ns:=/hct_rov')
    refs: list[TrajectorySetpoint] = []
    peer.node.create_subscription(TrajectorySetpoint, '/hct_rov/reference', refs.append, 100)
    diagnostics: list[DiagnosticArray] = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
    waiting = lambda: any('waiting for the first estimated_pose' in s.message  # noqa: E731
                          for d in diagnostics for s in d.status)
    assert peer.spin_until(waiting, timeout=30), node.stderr
    assert refs == []
    away = lirmm.home + np.array([0.4, -0.1, -0.15, 0.0, 0.0, 0.1])
    pub = peer.node.create_publisher(PoseWithCovarianceStamped, '/hct_rov/estimated_pose', 10)
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'pool'
    se3_to_pose_msg(pose_to_se3(away), msg.pose.pose)
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    pub.publish(msg)
    assert peer.spin_until(lambda: refs and refs[-1].holding, timeout=20)
    assert all(np.linalg.norm(position(r) - away[:3]) < 1e-9 for r in refs)
    assert node.poll() is None


def test_rvizs_2d_goal_moves_x_y_and_yaw_at_the_current_depth(processes, peer, lirmm):
    """RViz's "2D Goal Pose" tool publishes a PoseStamped on /goal_pose in the fixed frame,
    at z = 0 (the pool's floor) and with a yaw only: the reference goes to the click's x, y
    and yaw and keeps the depth, roll and pitch it had; a 6-DOF goal on the node's own
    goal_pose still sets all six."""
    _, refs = start_node(processes, peer)
    pub = peer.node.create_publisher(PoseStamped, '/goal_pose', 10)
    assert peer.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    before = position(refs[-1])
    msg = PoseStamped()
    msg.header.frame_id = 'pool'
    msg.pose.position.x, msg.pose.position.y = 1.5, 2.3
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(0.1), math.cos(0.1)  # yaw 0.2
    pub.publish(msg)
    def arrived() -> bool:  # (the quintic's end: no velocity left)
        t = refs[-1].twist
        return np.linalg.norm(position(refs[-1])[:2] - [1.5, 2.3]) < 1e-3 and \
            np.linalg.norm([t.linear.x, t.linear.y, t.angular.z]) < 1e-9
    assert peer.spin_until(arrived, timeout=60), position(refs[-1])
    last = refs[-1]
    assert abs(position(last)[2] - before[2]) < 1e-9  # the depth it had, not the floor
    R = pose_msg_to_se3(last.pose).rotation
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.2, abs=1e-6)
    assert abs(R[2, 0]) < 1e-9 and abs(R[2, 1]) < 1e-9  # level, as it was

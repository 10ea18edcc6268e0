"""`hct-rov goal`: send one goal to a running graph, by topic or through the MoveTo action."""

from __future__ import annotations

import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient
from rclpy.node import Node

from hct_rov_control.arrays import Vector
from hct_rov_control.kinematics import pose_to_se3
from hct_rov_control.nodes.common import se3_to_pose_msg
from hct_rov_msgs.action import MoveTo

EXIT_ARRIVED, EXIT_FAILED, EXIT_NO_GRAPH = 0, 1, 3


def send_goal(pose: Vector, duration: float, wait: bool, timeout: float,
              namespace: str, frame_id: str) -> int:
    """Send `pose` [m, rad]; with `wait`, follow the action to its end. Returns the exit code."""
    rclpy.init()
    node = Node('hct_rov_goal', namespace=namespace)
    try:
        target = PoseStamped()
        target.header.frame_id = frame_id
        target.header.stamp = node.get_clock().now().to_msg()
        se3_to_pose_msg(pose_to_se3(pose), target.pose)
        deadline = time.monotonic() + timeout
        if not wait:
            pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
            while pub.get_subscription_count() == 0:
                if time.monotonic() > deadline:
                    print(f'hct-rov goal: no trajectory_node listens on {namespace}/goal_pose',
                          file=sys.stderr)
                    return EXIT_NO_GRAPH
                rclpy.spin_once(node, timeout_sec=0.1)
            pub.publish(target)
            rclpy.spin_once(node, timeout_sec=0.2)
            print(f'goal sent on {namespace}/goal_pose')
            return EXIT_ARRIVED
        client = ActionClient(node, MoveTo, 'move_to')
        if not client.wait_for_server(timeout_sec=max(0.1, min(timeout, 30.0))):
            print(f'hct-rov goal: no MoveTo server at {namespace}/move_to', file=sys.stderr)
            return EXIT_NO_GRAPH

        def feedback(msg) -> None:
            fb = msg.feedback
            print(f'progress {fb.progress * 100:5.1f} %   {fb.distance_to_go:.3f} m and '
                  f'{fb.angle_to_go:.3f} rad to go, {fb.time_to_go:.1f} s left', flush=True)

        sent = client.send_goal_async(MoveTo.Goal(target=target, duration=duration),
                                      feedback_callback=feedback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=max(0.1, deadline - time.monotonic()))
        handle = sent.result()
        if handle is None or not handle.accepted:
            print('hct-rov goal: goal not accepted', file=sys.stderr)
            return EXIT_FAILED
        done = handle.get_result_async()
        rclpy.spin_until_future_complete(node, done, timeout_sec=max(0.1, deadline - time.monotonic()))
        if not done.done():
            handle.cancel_goal_async()
            print(f'hct-rov goal: timed out after {timeout:g} s', file=sys.stderr)
            return EXIT_FAILED
        result = done.result().result
        line = (f'{result.message}: position error {result.position_error:.4f} m, '
                f'orientation error {result.orientation_error:.4f} rad')
        if result.success:
            print(line)
            return EXIT_ARRIVED
        print(f'hct-rov goal: {line}', file=sys.stderr)
        return EXIT_FAILED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

"""Test helper process for the MoveTo action.

    python move_to_echo.py server ACTION      accept goals, send 2 feedbacks, succeed
    python move_to_echo.py client ACTION X Y Z  send one goal, print feedback and result as JSON
"""

import json
import sys
import time

import rclpy
from rclpy.action import ActionClient, ActionServer
from rclpy.node import Node

from hct_rov_control.nodes.message_dict import message_to_dict
from hct_rov_msgs.action import MoveTo


def serve(node, name):
    def execute(handle):
        for progress in (0.5, 1.0):
            handle.publish_feedback(MoveTo.Feedback(progress=progress,
                                                    distance_to_go=1.0 - progress))
            time.sleep(0.05)
        handle.succeed()
        target = handle.request.target.pose.position
        return MoveTo.Result(success=True, message=f'arrived at {target.z:.2f}',
                             position_error=1e-3)
    ActionServer(node, MoveTo, name, execute)
    rclpy.spin(node)


def send(node, name, xyz):
    client = ActionClient(node, MoveTo, name)
    if not client.wait_for_server(timeout_sec=20):
        return 3
    goal = MoveTo.Goal(duration=1.0)
    goal.target.header.frame_id = 'pool'
    goal.target.pose.position.x, goal.target.pose.position.y, goal.target.pose.position.z = xyz
    future = client.send_goal_async(
        goal, feedback_callback=lambda fb: print(json.dumps(
            {'feedback': message_to_dict(fb.feedback)}), flush=True))
    rclpy.spin_until_future_complete(node, future, timeout_sec=20)
    result = future.result().get_result_async()
    rclpy.spin_until_future_complete(node, result, timeout_sec=20)
    print(json.dumps({'result': message_to_dict(result.result().result)}), flush=True)
    return 0


def main(argv):
    rclpy.init()
    node = Node('move_to_echo')
    try:
        if argv[1] == 'server':
            serve(node, argv[2])
            return 0
        return send(node, argv[2], [float(v) for v in argv[3:6]])
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv))

"""Test helper process: publish or listen on one topic, as `ros2 topic pub/echo` would.

    python ros_echo.py listen TOPIC PKG/msg/Type COUNT TIMEOUT_S
        prints each received message as one JSON line, exits 0 after COUNT messages, 3 on timeout.
    python ros_echo.py publish TOPIC PKG/msg/Type JSON RATE_HZ DURATION_S
        publishes the message given as JSON (field -> value) at RATE_HZ for DURATION_S.
"""

import importlib
import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from hct_rov_control.nodes.message_dict import message_to_dict, set_message_fields


def message_type(name: str):
    pkg, kind, cls = name.split("/")
    return getattr(importlib.import_module(f'{pkg}.{kind}'), cls)


def main(argv):
    mode, topic, type_name = argv[1:4]
    msg_type = message_type(type_name)
    rclpy.init()
    node = Node('ros_echo')
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    try:
        if mode == 'listen':
            count, timeout = int(argv[4]), float(argv[5])
            got = []
            node.create_subscription(msg_type, topic, got.append, qos)
            deadline = time.monotonic() + timeout
            while len(got) < count and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            for msg in got[:count]:
                print(json.dumps(message_to_dict(msg)), flush=True)
            return 0 if len(got) >= count else 3
        fields, rate, duration = json.loads(argv[4]), float(argv[5]), float(argv[6])
        msg = msg_type()
        set_message_fields(msg, fields)
        pub = node.create_publisher(msg_type, topic, qos)
        end = time.monotonic() + duration
        while time.monotonic() < end:
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=1.0 / rate)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv))

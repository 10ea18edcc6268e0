"""hct_rov core: model, kinematics, allocation, estimation and planning (no rclpy here).

ROS nodes live in `hct_rov_control.nodes` and are the only modules that import rclpy.
"""

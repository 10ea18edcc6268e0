"""HCT-ROV simulation: dynamics, actuators and sensors (no rclpy), and the mock hardware node."""

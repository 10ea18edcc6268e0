"""Thin rclpy nodes around the core. Each file holds one Node class and its `main()`."""

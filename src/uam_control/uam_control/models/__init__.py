"""Closed-form models the controllers use (no rclpy)."""

"""rclpy.impl: the logger rclpy implements over rcutils."""

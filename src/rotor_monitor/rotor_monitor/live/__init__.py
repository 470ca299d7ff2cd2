"""What the monitor node runs without rclpy: live classifier, growth watch, loop summary."""

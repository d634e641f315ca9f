"""Pure teleoperation core: nothing in this package imports rclpy."""

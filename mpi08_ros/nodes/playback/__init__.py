"""Live playback: typed configuration, a pure scheduler, and a thin rclpy node."""

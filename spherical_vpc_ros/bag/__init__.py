"""MCAP / rosbag2 reading and writing with rosbags (no rclpy)."""

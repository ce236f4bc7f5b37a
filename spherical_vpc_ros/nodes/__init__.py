"""Thin rclpy nodes: message → numpy (:mod:`.conversions`) → core step → message."""

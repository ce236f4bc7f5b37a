"""Closed-loop simulator: plant, object, sensors and the paper's scenarios (no ROS)."""

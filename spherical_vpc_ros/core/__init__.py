"""ROS-free numerical core: geometry, estimation, control and avoidance."""

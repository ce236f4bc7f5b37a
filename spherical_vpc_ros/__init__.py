"""spherical_vpc_ros: spherical visual predictive control for single-point collision avoidance.

Layers (imports point one way only):

* :mod:`spherical_vpc_ros.core`  – numerics, no ROS.
* :mod:`spherical_vpc_ros.sim`   – closed-loop simulator and scenarios, built on ``core``.
* :mod:`spherical_vpc_ros.bag`   – MCAP / rosbag2 I/O, no rclpy.
* :mod:`spherical_vpc_ros.nodes` – thin rclpy adapters around ``core``.
"""

__version__ = "0.1.0"

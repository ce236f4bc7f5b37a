"""Read ROS message *fields* into core types, for any message-like object.

These functions only access attributes (``msg.header.stamp.sec`` …), so they serve both rclpy
messages in the nodes and rosbags-deserialized messages when replaying a bag, without this
module importing any message package.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import enu_to_ned, euler_ned_from_enu_quaternion, flu_to_frd
from spherical_vpc_ros.core.sphere import bearing_to_features
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement


def stamp_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time-like → seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def feature_from_vector(msg: Any) -> FeatureMeasurement:
    """Vector3Stamped-like unit line of sight (FLU ``base_stabilized``) → (σ, γ)."""
    v = np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=np.float64)
    sigma, gamma = bearing_to_features(flu_to_frd(v))
    return FeatureMeasurement(stamp_seconds(msg.header.stamp), float(sigma), float(gamma))


def state_from_odometry_fields(msg: Any) -> AircraftState:
    """Odometry-like (pose ENU, twist in the FLU level frame) → AircraftState (NED/FRD)."""
    q = msg.pose.pose.orientation
    roll, pitch, yaw = euler_ned_from_enu_quaternion([q.x, q.y, q.z, q.w])
    p = msg.pose.pose.position
    position = enu_to_ned([p.x, p.y, p.z])
    v = msg.twist.twist.linear
    v_frd = flu_to_frd([v.x, v.y, v.z])
    values = [*position, v_frd[0], v_frd[1], v_frd[2], msg.twist.twist.angular.z]
    if not np.all(np.isfinite(values)):
        raise GeometryError("odometry contains NaN or inf")
    return AircraftState(
        time_s=stamp_seconds(msg.header.stamp),
        position_ned=position,
        yaw=yaw,
        roll=roll,
        pitch=pitch,
        v_forward=float(v_frd[0]),
        v_lateral=float(v_frd[1]),
        v_down=float(v_frd[2]),
        yaw_rate=-float(msg.twist.twist.angular.z),
    )

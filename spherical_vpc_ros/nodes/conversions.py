"""The one place where ROS messages meet the core's numpy types and frames.

Interfaces follow REP-103 (world ENU ``odom``, body FLU ``base_link``, the level frame
``base_stabilized``: FLU with roll and pitch removed). The core works in NED/FRD; every
conversion goes through :mod:`spherical_vpc_ros.core.frames`.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import (
    enu_quaternion_from_euler_ned,
    enu_to_ned,
    euler_ned_from_enu_quaternion,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
)
from spherical_vpc_ros.core.sphere import bearing_to_features, features_to_bearing
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement


def stamp_to_seconds(stamp: TimeMsg) -> float:
    """builtin_interfaces/Time → seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def seconds_to_stamp(seconds: float) -> TimeMsg:
    """Seconds → builtin_interfaces/Time (non-negative)."""
    nanoseconds = max(0, round(seconds * 1e9))
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def feature_from_msg(msg: Vector3Stamped) -> FeatureMeasurement:
    """A de-rotated line of sight (unit vector, FLU ``base_stabilized``) → (σ, γ) feature.

    Raises :class:`GeometryError` for non-finite or degenerate vectors.
    """
    v = np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=np.float64)
    sigma, gamma = bearing_to_features(flu_to_frd(v))
    return FeatureMeasurement(stamp_to_seconds(msg.header.stamp), float(sigma), float(gamma))


def feature_to_msg(feature: FeatureMeasurement, frame_id: str) -> Vector3Stamped:
    """(σ, γ) feature → unit line of sight in FLU ``frame_id``."""
    msg = Vector3Stamped()
    msg.header.stamp = seconds_to_stamp(feature.time_s)
    msg.header.frame_id = frame_id
    x, y, z = frd_to_flu(features_to_bearing([feature.sigma, feature.gamma]))
    msg.vector.x, msg.vector.y, msg.vector.z = float(x), float(y), float(z)
    return msg


def state_from_odometry(msg: Odometry) -> AircraftState:
    """nav_msgs/Odometry (pose in ENU, twist in the FLU level frame) → AircraftState (NED)."""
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
        time_s=stamp_to_seconds(msg.header.stamp),
        position_ned=position,
        yaw=yaw,
        roll=roll,
        pitch=pitch,
        v_forward=float(v_frd[0]),
        v_lateral=float(v_frd[1]),
        v_down=float(v_frd[2]),
        yaw_rate=-float(msg.twist.twist.angular.z),
    )


def state_to_odometry(
    state: AircraftState,
    *,
    frame_id: str,
    child_frame_id: str,
    covariance: np.ndarray | None = None,
) -> Odometry:
    """AircraftState → nav_msgs/Odometry (ENU pose; FLU level-frame twist).

    ``covariance`` is the estimator's 8×8 over [n, e, d, v_fwd, v_lat, v_down, ψ, ω_z]; its
    blocks are mapped into the 6×6 pose and twist covariances (ROS order x y z roll pitch
    yaw), with −1 where a value is not estimated (roll/pitch pass through).
    """
    msg = Odometry()
    msg.header.stamp = seconds_to_stamp(state.time_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    x, y, z = ned_to_enu(state.position_ned)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
        float(x),
        float(y),
        float(z),
    )
    qx, qy, qz, qw = enu_quaternion_from_euler_ned(state.roll, state.pitch, state.yaw)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = float(qx), float(qy), float(qz), float(qw)
    vx, vy, vz = frd_to_flu([state.v_forward, state.v_lateral, state.v_down])
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = float(vx), float(vy), float(vz)
    t.angular.z = -float(state.yaw_rate)
    if covariance is not None:
        P = np.asarray(covariance)
        pose = np.zeros((6, 6))
        twist = np.zeros((6, 6))
        # ENU x = NED e, y = n, z = −d; FLU twist y = −lateral, z = −down; signs cancel on
        # variances (diagonals) and are applied to the cross terms.
        enu_from = [1, 0, 2]
        sign = np.array([1.0, 1.0, -1.0])
        pose[:3, :3] = P[np.ix_(enu_from, enu_from)] * np.outer(sign, sign)
        pose[3, 3] = pose[4, 4] = -1.0
        pose[5, 5] = P[6, 6]
        flu_sign = np.array([1.0, -1.0, -1.0])
        twist[:3, :3] = P[3:6, 3:6] * np.outer(flu_sign, flu_sign)
        twist[3, 3] = twist[4, 4] = -1.0
        twist[5, 5] = P[7, 7]
        msg.pose.covariance = [float(v) for v in pose.ravel()]
        msg.twist.covariance = [float(v) for v in twist.ravel()]
    return msg


def yaw_rate_enu(yaw_rate_ned: float) -> float:
    """Heading rate about ENU z (up) from the NED/FRD rate about z (down)."""
    return -yaw_rate_ned


def finite(*values: float) -> bool:
    """True when every value is a finite number."""
    return all(math.isfinite(v) for v in values)

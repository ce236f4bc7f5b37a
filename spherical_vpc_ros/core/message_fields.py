"""Read ROS message *fields* into core types, for any message-like object.

These functions only access attributes (``msg.header.stamp.sec`` …), so they serve both rclpy
messages in the nodes and rosbags-deserialized messages when replaying a bag, without this
module importing any message package.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from spherical_vpc_ros.core.camera import CameraModel, DistortionModel
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import enu_to_ned, euler_ned_from_enu_quaternion, flu_to_frd
from spherical_vpc_ros.core.sphere import bearing_to_features
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement


def stamp_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time-like → seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def stamp_nanoseconds(stamp: Any) -> int:
    """builtin_interfaces/Time-like → integer nanoseconds (exact)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_to_nanoseconds(seconds: float) -> int:
    """Seconds → the non-negative integer nanoseconds of a stamp (as the nodes stamp)."""
    return max(0, round(seconds * 1e9))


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


# ---------------------------------------------------------------- images, cameras, poses
_IMAGE_LAYOUT = {
    "mono8": (np.uint8, 1),
    "mono16": (np.uint16, 1),
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "32FC1": (np.float32, 1),
}


def image_to_array(msg: Any) -> np.ndarray:
    """sensor_msgs/Image → numpy view (rows, cols[, channels]); honours ``step`` padding.

    Raises :class:`ValueError` for an unsupported encoding or inconsistent sizes.
    """
    if msg.encoding not in _IMAGE_LAYOUT:
        raise ValueError(f"unsupported encoding {msg.encoding!r}")
    dtype, channels = _IMAGE_LAYOUT[msg.encoding]
    itemsize = np.dtype(dtype).itemsize
    row_bytes = msg.width * channels * itemsize
    if (
        msg.height == 0
        or msg.width == 0
        or msg.step < row_bytes
        or len(msg.data) < msg.step * msg.height
    ):
        raise ValueError(
            f"image {msg.width}×{msg.height} step {msg.step} inconsistent with "
            f"{len(msg.data)} bytes"
        )
    buffer = np.frombuffer(msg.data, dtype=np.uint8)  # a view: array.array, bytes or ndarray
    rows = buffer[: msg.step * msg.height].reshape(msg.height, msg.step)[:, :row_bytes]
    array = rows.view(dtype)
    if msg.is_bigendian != (np.little_endian is False) and itemsize > 1:
        array = array.byteswap()
    return (
        array.reshape(msg.height, msg.width, channels)
        if channels > 1
        else array.reshape(msg.height, msg.width)
    )


def camera_from_info(info: Any, R_body_cam: np.ndarray) -> CameraModel:
    """sensor_msgs/CameraInfo + mount rotation → CameraModel (raises GeometryError)."""
    model = cast(DistortionModel, info.distortion_model or "plumb_bob")  # validated there
    return CameraModel(
        int(info.width),
        int(info.height),
        np.array(info.k, dtype=float),
        np.array(info.d, dtype=float),
        model,
        R_body_cam,
    )


def roll_pitch_from_imu(msg: Any) -> tuple[float, float]:
    """Roll and pitch (NED/FRD, rad) from a REP-103 sensor_msgs/Imu orientation."""
    q = msg.orientation
    roll, pitch, _ = euler_ned_from_enu_quaternion([q.x, q.y, q.z, q.w])
    return roll, pitch


def pose_to_mocap(msg: Any) -> tuple[float, np.ndarray, float, float, float]:
    """PoseStamped (ENU/FLU) → (t, position NED, yaw, roll, pitch); raises GeometryError."""
    return _mocap_sample(msg.header, msg.pose)


def odometry_to_mocap(msg: Any) -> tuple[float, np.ndarray, float, float, float]:
    """An Odometry's stamped pose as a mocap sample, as :func:`pose_to_mocap`."""
    return _mocap_sample(msg.header, msg.pose.pose)


def _mocap_sample(header: Any, pose: Any) -> tuple[float, np.ndarray, float, float, float]:
    p, q = pose.position, pose.orientation
    position = enu_to_ned([p.x, p.y, p.z])
    if not np.all(np.isfinite(position)):
        raise GeometryError("pose position contains NaN or inf")
    roll, pitch, yaw = euler_ned_from_enu_quaternion([q.x, q.y, q.z, q.w])
    return stamp_seconds(header.stamp), position, yaw, roll, pitch

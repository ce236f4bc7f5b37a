"""The one place where ROS messages meet the core's numpy types and frames.

Interfaces follow REP-103 (world ENU ``odom``, body FLU ``base_link``, the level frame
``base_stabilized``: FLU with roll and pitch removed). The core works in NED/FRD; every
conversion goes through :mod:`spherical_vpc_ros.core.frames`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState

from spherical_vpc_ros.bag.typestore import jazzy_typestore
from spherical_vpc_ros.core.camera import CameraModel
from spherical_vpc_ros.core.frames import (
    enu_quaternion_from_euler_ned,
    frd_to_flu,
    ned_to_enu,
)
from spherical_vpc_ros.core.message_fields import (  # ROS-free field readers, re-exported
    camera_from_info as camera_from_info,
)
from spherical_vpc_ros.core.message_fields import (
    feature_from_vector,
    seconds_to_nanoseconds,
    stamp_seconds,
    state_from_odometry_fields,
)
from spherical_vpc_ros.core.message_fields import (
    image_to_array as image_to_array,
)
from spherical_vpc_ros.core.message_fields import (
    pose_to_mocap as pose_to_mocap,
)
from spherical_vpc_ros.core.message_fields import (
    roll_pitch_from_imu as roll_pitch_from_imu,
)
from spherical_vpc_ros.core.message_fields import (
    stamp_nanoseconds as stamp_nanoseconds,
)
from spherical_vpc_ros.core.sphere import features_to_bearing
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement

stamp_to_seconds = stamp_seconds


def seconds_to_stamp(seconds: float) -> TimeMsg:
    """Seconds → builtin_interfaces/Time (non-negative)."""
    nanoseconds = seconds_to_nanoseconds(seconds)
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


feature_from_msg = feature_from_vector


def feature_to_msg(feature: FeatureMeasurement, frame_id: str) -> Vector3Stamped:
    """(σ, γ) feature → unit line of sight in FLU ``frame_id``."""
    msg = Vector3Stamped()
    msg.header.stamp = seconds_to_stamp(feature.time_s)
    msg.header.frame_id = frame_id
    x, y, z = frd_to_flu(features_to_bearing([feature.sigma, feature.gamma]))
    msg.vector.x, msg.vector.y, msg.vector.z = float(x), float(y), float(z)
    return msg


state_from_odometry = state_from_odometry_fields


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


def finite(*values: float) -> bool:
    """True when every value is a finite number."""
    return all(math.isfinite(v) for v in values)


# ---------------------------------------------------------------- images and cameras
def image_from_cdr(serialized: bytes) -> Any:
    """A serialized sensor_msgs/Image (CDR, what a ``raw=True`` subscription delivers) →
    an object with the Image fields whose ``data`` is a numpy view of the pixels.

    rclpy's own deserialization copies the pixels into an ``array.array``; rosbags' CDR
    reader does not, which saves about 1 ms per 1280×720 frame on this machine
    (``benchmarks/graph_latency.py``). Raises :class:`ValueError` for a malformed message.
    """
    try:
        return jazzy_typestore().deserialize_cdr(serialized, "sensor_msgs/msg/Image")
    except Exception as error:  # rosbags raises struct/index/unicode errors on bad bytes
        reason = f"{type(error).__name__}: {error}"
        raise ValueError(f"malformed sensor_msgs/Image ({reason})") from None


def array_to_image(array: np.ndarray, encoding: str, stamp: TimeMsg, frame_id: str) -> Image:
    """numpy image → sensor_msgs/Image (little-endian, tightly packed)."""
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(array.shape[0]), int(array.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = (
        int(array.strides[0])
        if array.flags.c_contiguous
        else int(array.shape[1] * array.itemsize * (array.shape[2] if array.ndim == 3 else 1))
    )
    msg.data = np.ascontiguousarray(array).tobytes()
    return msg


def camera_info_from_model(camera: CameraModel, stamp: TimeMsg, frame_id: str) -> CameraInfo:
    """CameraModel → sensor_msgs/CameraInfo (rectification identity, P = [K | 0])."""
    info = CameraInfo()
    info.header.stamp, info.header.frame_id = stamp, frame_id
    info.width, info.height = camera.width, camera.height
    info.distortion_model = camera.model
    info.d = [float(v) for v in camera.distortion]
    info.k = [float(v) for v in camera.K.ravel()]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    P = np.zeros((3, 4))
    P[:, :3] = camera.K
    info.p = [float(v) for v in P.ravel()]
    return info


def imu_from_attitude(roll: float, pitch: float, yaw: float, stamp: TimeMsg, frame_id: str) -> Imu:
    """sensor_msgs/Imu carrying only an orientation (covariances of the rest: −1)."""
    msg = Imu()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    qx, qy, qz, qw = enu_quaternion_from_euler_ned(roll, pitch, yaw)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (
        float(qx),
        float(qy),
        float(qz),
        float(qw),
    )
    msg.angular_velocity_covariance[0] = -1.0
    msg.linear_acceleration_covariance[0] = -1.0
    return msg


def mocap_to_pose(
    time_s: float, position_ned: np.ndarray, roll: float, pitch: float, yaw: float, frame_id: str
) -> PoseStamped:
    """A mocap-style PoseStamped in ENU from NED position and Euler angles."""
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = seconds_to_stamp(time_s), frame_id
    x, y, z = ned_to_enu(position_ned)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), float(z)
    qx, qy, qz, qw = enu_quaternion_from_euler_ned(roll, pitch, yaw)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = float(qx), float(qy), float(qz), float(qw)
    return msg


# ---------------------------------------------------------------- the autopilot command û
COMMAND_NAMES = ("thrust_n", "yaw_rate_radps", "pitch_rad", "roll_rad")


def command_to_joint_state(
    thrust_n: float, yaw_rate_frd: float, pitch: float, roll: float, stamp: TimeMsg
) -> JointState:
    """û = [u_T, u_ω, u_θ, u_φ] as a stamped, self-describing sensor_msgs/JointState.

    ``position`` holds the values in the order of ``name``: thrust (N, along body up),
    yaw rate (rad/s, FRD: positive turns right), pitch (rad, nose up positive) and roll
    (rad, right wing down positive) — the paper's aircraft convention, as an autopilot's
    attitude-thrust interface expects.
    """
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = "base_link"
    msg.name = list(COMMAND_NAMES)
    msg.position = [float(thrust_n), float(yaw_rate_frd), float(pitch), float(roll)]
    return msg


def command_from_joint_state(msg: JointState) -> tuple[float, float, float, float]:
    """Inverse of :func:`command_to_joint_state`; raises ValueError if malformed."""
    values = dict(zip(msg.name, msg.position, strict=False))
    try:
        out = tuple(float(values[name]) for name in COMMAND_NAMES)
    except KeyError as error:
        raise ValueError(f"command lacks {error}") from error
    if not finite(*out):
        raise ValueError("command contains NaN or inf")
    return out  # type: ignore[return-value]

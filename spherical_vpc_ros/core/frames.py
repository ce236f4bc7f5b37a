"""Frame conversions between ROS interfaces and the paper's aircraft convention.

ROS interfaces follow REP-103: world ENU (x east, y north, z up), body FLU (x forward,
y left, z up). The paper's math uses world NED and body FRD (x forward, y right, z down),
with yaw ψ positive clockwise seen from above. Every conversion lives here, once.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import cast

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from spherical_vpc_ros.core.angles import wrap_to_pi
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.types import FloatArray, Rotation3

#: Maps ENU coordinates to NED coordinates (and back: it is its own inverse).
ENU_TO_NED: Rotation3 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Maps FLU body coordinates to FRD body coordinates (its own inverse).
FLU_TO_FRD: Rotation3 = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(vector: ArrayLike) -> FloatArray:
    """Convert world vector(s) (…, 3) from ENU to NED."""
    return np.asarray(vector, dtype=np.float64) @ ENU_TO_NED.T


def ned_to_enu(vector: ArrayLike) -> FloatArray:
    """Convert world vector(s) (…, 3) from NED to ENU."""
    return np.asarray(vector, dtype=np.float64) @ ENU_TO_NED.T


def flu_to_frd(vector: ArrayLike) -> FloatArray:
    """Convert body vector(s) (…, 3) from FLU to FRD."""
    return np.asarray(vector, dtype=np.float64) @ FLU_TO_FRD.T


def frd_to_flu(vector: ArrayLike) -> FloatArray:
    """Convert body vector(s) (…, 3) from FRD to FLU."""
    return np.asarray(vector, dtype=np.float64) @ FLU_TO_FRD.T


def yaw_enu_to_ned(yaw_enu: ArrayLike) -> FloatArray:
    """Heading: ENU yaw (from east, counter-clockwise) to NED yaw (from north, clockwise)."""
    return wrap_to_pi(np.pi / 2.0 - np.asarray(yaw_enu, dtype=np.float64))


def yaw_ned_to_enu(yaw_ned: ArrayLike) -> FloatArray:
    """Heading: NED yaw to ENU yaw (the map is an involution)."""
    return wrap_to_pi(np.pi / 2.0 - np.asarray(yaw_ned, dtype=np.float64))


def _checked_quaternion(quaternion_xyzw: ArrayLike) -> tuple[float, float, float, float]:
    try:
        values = [float(v) for v in cast("Iterable[float]", quaternion_xyzw)]
    except (TypeError, ValueError):
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise GeometryError(
            f"quaternion must be 4 finite numbers (x, y, z, w), got {quaternion_xyzw!r}"
        )
    # Scale by the largest component first: the norm of (0, 0, 1e200, 1e200) overflows.
    largest = max(abs(v) for v in values)
    if largest < 1e-9:
        raise GeometryError("quaternion has zero length")
    x, y, z, w = (v / largest for v in values)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


def rotation_ned_frd_from_enu_flu(quaternion_xyzw: ArrayLike) -> Rotation3:
    """Body-to-world rotation in the paper's frames from a REP-103 orientation.

    Parameters
    ----------
    quaternion_xyzw
        Orientation of body FLU in world ENU, as in ``geometry_msgs/Quaternion``.

    Returns
    -------
    numpy.ndarray
        R such that ``v_ned = R @ v_frd``.
    """
    r_enu_flu = Rotation.from_quat(_checked_quaternion(quaternion_xyzw)).as_matrix()
    return ENU_TO_NED @ r_enu_flu @ FLU_TO_FRD


# The frame changes as quaternions (x, y, z, w): ENU ↔ NED is the half turn about the
# bisector of x and y, FLU ↔ FRD the half turn about x. Written out, the conversions below
# cost 6–10 µs instead of scipy's 60–120 µs (they run on every state and path message).
_HALF = math.sqrt(0.5)
_Q_ENU_NED = (_HALF, _HALF, 0.0, 0.0)
_Q_FRD_FLU = (1.0, 0.0, 0.0, 0.0)

Quaternion = tuple[float, float, float, float]


def _multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """Hamilton product a ⊗ b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def euler_ned_from_enu_quaternion(quaternion_xyzw: ArrayLike) -> tuple[float, float, float]:
    """Roll φ, pitch θ, yaw ψ (ZYX, NED/FRD, radians) from a REP-103 quaternion."""
    q = _checked_quaternion(quaternion_xyzw)
    # q_ned_frd = q_enu_ned⁻¹ ⊗ q_enu_flu ⊗ q_frd_flu⁻¹ (each half turn is its own inverse
    # up to sign, which does not change the rotation)
    x, y, z, w = _multiply(_multiply(_Q_ENU_NED, q), _Q_FRD_FLU)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def enu_quaternion_from_euler_ned(roll: float, pitch: float, yaw: float) -> FloatArray:
    """REP-103 quaternion (x, y, z, w) of body FLU in ENU from NED/FRD ZYX Euler angles.

    Of the two signs, the one whose largest component is positive (as scipy's
    ``from_matrix`` returns it)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q_ned_frd = (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
    q = np.array(_multiply(_multiply(_Q_ENU_NED, q_ned_frd), _Q_FRD_FLU))
    return -q if q[int(np.argmax(np.abs(q)))] < 0 else q

"""Frame conversions between ROS interfaces and the paper's aircraft convention.

ROS interfaces follow REP-103: world ENU (x east, y north, z up), body FLU (x forward,
y left, z up). The paper's math uses world NED and body FRD (x forward, y right, z down),
with yaw ψ positive clockwise seen from above. Every conversion lives here, once.
"""

from __future__ import annotations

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


def _checked_quaternion(quaternion_xyzw: ArrayLike) -> FloatArray:
    q = np.asarray(quaternion_xyzw, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise GeometryError(f"quaternion must be 4 finite numbers (x, y, z, w), got {q!r}")
    # Scale by the largest component first: the norm of (0, 0, 1e200, 1e200) overflows.
    largest = float(np.max(np.abs(q)))
    if largest < 1e-9:
        raise GeometryError("quaternion has zero length")
    q = q / largest
    return q / float(np.linalg.norm(q))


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


def euler_ned_from_enu_quaternion(quaternion_xyzw: ArrayLike) -> tuple[float, float, float]:
    """Roll φ, pitch θ, yaw ψ (ZYX, NED/FRD, radians) from a REP-103 quaternion."""
    r_ned_frd = rotation_ned_frd_from_enu_flu(quaternion_xyzw)
    yaw, pitch, roll = Rotation.from_matrix(r_ned_frd).as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def enu_quaternion_from_euler_ned(roll: float, pitch: float, yaw: float) -> FloatArray:
    """REP-103 quaternion (x, y, z, w) of body FLU in ENU from NED/FRD ZYX Euler angles."""
    r_ned_frd = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    r_enu_flu = ENU_TO_NED @ r_ned_frd @ FLU_TO_FRD
    return Rotation.from_matrix(r_enu_flu).as_quat()

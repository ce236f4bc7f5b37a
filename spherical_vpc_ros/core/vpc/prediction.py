"""World-frame pictures of what the VPC predicts: the flight path and the bearings.

The VPC state x = [ψ, v_z, ω_z, σ, γ] (eq. 18) holds no position, so the predicted path is
dead-reckoned from the predicted headings and vertical speeds at the commanded forward
speed (the lateral speed reference is 0 during the spiral, §II-C). Bearings are the
level-frame unit vectors of eq. (3) turned by the heading into world NED. All of this is
for display and logging (RViz markers, ``nav_msgs/Path``); the controller never uses it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.sphere import features_to_bearing
from spherical_vpc_ros.core.types import FloatArray


def yaw_rotation_ned(yaw: float) -> FloatArray:
    """Rotation of a level-frame (FRD, yaw only) vector into world NED."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def level_bearing_to_world(sigma: float, gamma: float, yaw: float) -> FloatArray:
    """Unit line of sight (σ, γ) of the level frame, expressed in world NED."""
    return yaw_rotation_ned(yaw) @ features_to_bearing([sigma, gamma])


def predicted_positions(
    position_ned: ArrayLike,
    states: ArrayLike,
    forward_speed_mps: float,
    sample_time_s: float,
    lateral_speed_mps: float = 0.0,
) -> FloatArray:
    """Positions (N + 1, 3) in NED along the predicted states (N + 1, 5), from ``position_ned``.

    Each interval uses the mean of its end headings and vertical speeds (trapezoidal
    rule), so a constant turn rate gives the circular arc to second order in ω_z Ts.
    """
    x = np.asarray(states, dtype=np.float64)
    start = np.asarray(position_ned, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 5 or len(x) == 0:
        raise GeometryError(f"predicted states must be (N + 1, 5), got shape {x.shape}")
    if start.shape != (3,) or not (np.all(np.isfinite(x)) and np.all(np.isfinite(start))):
        raise GeometryError("predicted states and start position must be finite")
    yaw = np.unwrap(x[:, 0])
    mid_yaw = 0.5 * (yaw[1:] + yaw[:-1])
    mid_vz = 0.5 * (x[1:, 1] + x[:-1, 1])
    c, s = np.cos(mid_yaw), np.sin(mid_yaw)
    steps = np.stack(
        [
            forward_speed_mps * c - lateral_speed_mps * s,
            forward_speed_mps * s + lateral_speed_mps * c,
            mid_vz,
        ],
        axis=1,
    )
    return start + np.vstack([np.zeros(3), np.cumsum(steps * sample_time_s, axis=0)])

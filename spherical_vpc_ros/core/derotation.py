"""De-rotation of body bearings by roll and pitch into the level (yaw-only) frame.

With R_world_body = Rz(ψ) Ry(θ) Rx(φ) (ZYX, NED/FRD), the level frame is the world frame
turned by the heading only, so R_level_body = Ry(θ) Rx(φ). Features measured in the level
frame are the conical angles of §III-B (eqs. 6–8) that the controller regulates.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.camera import CameraModel, Projection
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.sphere import bearing_to_features, features_to_bearing
from spherical_vpc_ros.core.types import Bearing, Feature, Rotation3


def level_from_body(roll: float, pitch: float) -> Rotation3:
    """R_level_body = Ry(θ) Rx(φ) for roll φ and pitch θ (rad)."""
    if not (math.isfinite(roll) and math.isfinite(pitch)):
        raise GeometryError("roll and pitch must be finite")
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # Ry(θ) = [[cθ, 0, sθ], [0, 1, 0], [−sθ, 0, cθ]] times Rx(φ) = [[1, 0, 0], [0, cφ, −sφ],
    # [0, sφ, cφ]], multiplied out (scalar math: this runs for every feature).
    return np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])


def rotate_level_from_body(
    roll: float, pitch: float, x: float, y: float, z: float, *, inverse: bool = False
) -> tuple[float, float, float]:
    """R_level_body · (x, y, z) in scalar math (or R_level_bodyᵀ · v with ``inverse``): the
    one-vector form of :func:`level_from_body`, for the simulator's per-frame sensor."""
    if not (math.isfinite(roll) and math.isfinite(pitch)):
        raise GeometryError("roll and pitch must be finite")
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    if inverse:  # rows of Rᵀ = columns of R
        return (
            cp * x - sp * z,
            sp * sr * x + cr * y + cp * sr * z,
            sp * cr * x - sr * y + cp * cr * z,
        )
    return (
        cp * x + sp * sr * y + sp * cr * z,
        cr * y - sr * z,
        -sp * x + cp * sr * y + cp * cr * z,
    )


def derotate(bearing_body: ArrayLike, roll: float, pitch: float) -> Feature:
    """Conical-angle features (σ, γ) in the level frame of body bearing(s) (…, 3)."""
    b = np.asarray(bearing_body, dtype=np.float64)
    return bearing_to_features(b @ level_from_body(roll, pitch).T)


def rerotate(features_level: ArrayLike, roll: float, pitch: float) -> Bearing:
    """Inverse of :func:`derotate`: unit body bearing(s) from level-frame features."""
    return features_to_bearing(features_level) @ level_from_body(roll, pitch)


def pixel_to_level_features(
    camera: CameraModel, pixels: ArrayLike, roll: float, pitch: float
) -> Feature:
    """Pixels (n, 2) → de-rotated features (n, 2) through intrinsics, mount and attitude."""
    return derotate(camera.pixel_to_bearing_body(pixels), roll, pitch)


def level_features_to_pixel(
    camera: CameraModel, features_level: ArrayLike, roll: float, pitch: float
) -> Projection:
    """De-rotated features (n, 2) → pixels, with validity (for rendering in the simulator)."""
    return camera.project_body(rerotate(features_level, roll, pitch))


class AttitudeHistory:
    """The last ``size`` (t, roll, pitch) samples, to de-rotate an image by the attitude
    nearest its stamp. Time going backwards (a bag restarted) starts the history over."""

    def __init__(self, size: int = 400) -> None:
        self._samples: deque[tuple[float, float, float]] = deque(maxlen=size)

    def add(self, time_s: float, roll: float, pitch: float) -> None:
        """Append one sample."""
        if self._samples and time_s <= self._samples[-1][0]:
            self._samples.clear()
        self._samples.append((time_s, roll, pitch))

    def nearest(self, time_s: float) -> tuple[float, float, float] | None:
        """The sample nearest ``time_s`` in time, or None when there is none."""
        if not self._samples:
            return None
        times = [s[0] for s in self._samples]
        i = bisect.bisect_left(times, time_s)
        candidates = [self._samples[j] for j in (i - 1, i) if 0 <= j < len(times)]
        return min(candidates, key=lambda s: abs(s[0] - time_s))

"""Sensor coverage on the sphere: which (σ, γ) a camera rig sees, as boxes for the OCP.

A rig is one or more calibrated cameras on the body. Its coverage is described, in the level
frame at level attitude, by *boxes* [σ_min, σ_max] × [γ_min, γ_max]: each the widest box
around one camera's optical axis whose every point that camera images while keeping at
least half the σ extent it has on the axis, shrunk by a margin (for roll, pitch and the
detector's border). Boxes of cameras whose views overlap
are merged into one (σ: the common band, γ: the union); a union that closes the circle
covers every azimuth. The avoider bounds σ and γ of its prediction (constraint 24a) to the
box that holds the feature and keeps s* inside it, so the spiral never leaves the rig's
view by design. γ intervals are contiguous arcs that may cross ±π (γ_max ≤ γ_min + 2π).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spherical_vpc_ros.core.angles import wrap_to_pi
from spherical_vpc_ros.core.camera import CameraModel
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.sphere import bearing_to_features, features_to_bearing

TWO_PI = 2.0 * math.pi
#: Default shrink of every box (rad): attitude up to ~5° plus a detector border.
DEFAULT_MARGIN = math.radians(8.0)


@dataclass(frozen=True)
class CoverageBox:
    """σ ∈ [sigma_min, sigma_max], γ on the arc from gamma_min to gamma_max (rad)."""

    sigma_min: float
    sigma_max: float
    gamma_min: float
    gamma_max: float

    def __post_init__(self) -> None:
        values = (self.sigma_min, self.sigma_max, self.gamma_min, self.gamma_max)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"coverage box {values}: every bound must be finite")
        # Parameter files print π rounded (3.141592654 > π): clamp within a micro-radian.
        if -1e-6 <= self.sigma_min < 0.0:
            object.__setattr__(self, "sigma_min", 0.0)
        if math.pi < self.sigma_max <= math.pi + 1e-6:
            object.__setattr__(self, "sigma_max", math.pi)
        if not 0.0 <= self.sigma_min < self.sigma_max <= math.pi:
            raise ConfigError(f"coverage box {values}: needs 0 ≤ σ_min < σ_max ≤ π")
        if not self.gamma_min < self.gamma_max <= self.gamma_min + TWO_PI + 1e-6:
            raise ConfigError(f"coverage box {values}: needs γ_min < γ_max ≤ γ_min + 2π")

    @property
    def full_circle(self) -> bool:
        """Does the box cover every azimuth?"""
        return self.gamma_max - self.gamma_min >= TWO_PI - 1e-6

    @property
    def whole_sphere(self) -> bool:
        """Does the box cover every direction (no view constraint at all)?"""
        return self.full_circle and self.sigma_min <= 1e-6 and self.sigma_max >= math.pi - 1e-6

    def on_arc(self, gamma: float) -> float:
        """γ expressed on the box's arc: γ_min + (γ − γ_min mod 2π)."""
        return self.gamma_min + (gamma - self.gamma_min) % TWO_PI

    def contains(self, sigma: float, gamma: float) -> bool:
        """Is (σ, γ) inside the box?"""
        inside_gamma = self.full_circle or self.on_arc(gamma) <= self.gamma_max
        return self.sigma_min <= sigma <= self.sigma_max and inside_gamma

    def distance(self, sigma: float, gamma: float) -> float:
        """Angular distance (rad, L∞ in σ and γ) from (σ, γ) to the box; 0 inside."""
        d_sigma = max(self.sigma_min - sigma, sigma - self.sigma_max, 0.0)
        if self.full_circle:
            return d_sigma
        g = self.on_arc(gamma)
        d_gamma = (
            0.0 if g <= self.gamma_max else min(g - self.gamma_max, self.gamma_min + TWO_PI - g)
        )
        return max(d_sigma, d_gamma)

    def depth(self, sigma: float, gamma: float) -> float:
        """How far (σ, γ) lies inside the box: the angle (rad) to its nearest edge, < 0
        outside (by the distance to it)."""
        outside = self.distance(sigma, gamma)
        if outside > 0.0:
            return -outside
        depth = min(sigma - self.sigma_min, self.sigma_max - sigma)
        if not self.full_circle:
            g = self.on_arc(gamma)
            depth = min(depth, g - self.gamma_min, self.gamma_max - g)
        return depth

    def azimuth_edge_side(self, sigma: float, gamma: float) -> int:
        """Which edge of the box is nearest (σ, γ): +1 its γ_max edge, −1 its γ_min edge,
        0 a σ edge (or none: the box covers every azimuth). Beyond the arc, the nearer end."""
        if self.full_circle:
            return 0
        g = self.on_arc(gamma)
        if g > self.gamma_max:
            return 1 if g - self.gamma_max <= self.gamma_min + TWO_PI - g else -1
        to_min, to_max = g - self.gamma_min, self.gamma_max - g
        to_sigma_edge = min(sigma - self.sigma_min, self.sigma_max - sigma)  # < 0 beyond one
        if to_sigma_edge < min(to_min, to_max):
            return 0
        return 1 if to_max <= to_min else -1

    def clip(self, sigma: float, gamma: float) -> tuple[float, float]:
        """The point of the box nearest (σ, γ), γ on the box's arc."""
        s = min(max(sigma, self.sigma_min), self.sigma_max)
        if self.full_circle:
            return s, float(wrap_to_pi(gamma))
        g = self.on_arc(gamma)
        if g > self.gamma_max:  # outside the arc: to the nearer end
            g = (
                self.gamma_max
                if g - self.gamma_max <= self.gamma_min + TWO_PI - g
                else self.gamma_min
            )
        return s, g

    def as_tuple(self) -> tuple[float, float, float, float]:
        """(σ_min, σ_max, γ_min, γ_max), the flat form of ``avoidance.coverage``."""
        return (self.sigma_min, self.sigma_max, self.gamma_min, self.gamma_max)


def boxes_from_flat(values: Sequence[float]) -> tuple[CoverageBox, ...]:
    """Boxes from the flat parameter form [σ_min, σ_max, γ_min, γ_max, …] (rad)."""
    if len(values) % 4:
        raise ConfigError(f"coverage needs 4 numbers per box, got {len(values)}")
    return tuple(CoverageBox(*map(float, values[i : i + 4])) for i in range(0, len(values), 4))


def limited_coverage(values: Sequence[float]) -> tuple[CoverageBox, ...]:
    """The boxes of ``avoidance.coverage``; none if one of them is the whole sphere."""
    boxes = boxes_from_flat(values)
    return () if any(box.whole_sphere for box in boxes) else boxes


def flat_from_boxes(boxes: Sequence[CoverageBox]) -> tuple[float, ...]:
    """The flat parameter form of ``boxes``."""
    return tuple(v for box in boxes for v in box.as_tuple())


def _sees(camera: CameraModel, sigma: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    bearings = features_to_bearing(np.column_stack([sigma.ravel(), gamma.ravel()]))
    return camera.project_body(bearings).valid.reshape(sigma.shape)


def _box_visible(camera: CameraModel, s0: float, g0: float, h: float, w: float) -> bool:
    """Does ``camera`` see every point of a 13×13 grid over [s0 ± h] × [g0 ± w]?"""
    if s0 - h <= 1e-3 or s0 + h >= math.pi - 1e-3:
        return False
    sigma, gamma = np.meshgrid(np.linspace(s0 - h, s0 + h, 13), np.linspace(g0 - w, g0 + w, 13))
    return bool(_sees(camera, sigma, gamma).all())


def camera_box(camera: CameraModel, margin: float = DEFAULT_MARGIN) -> CoverageBox | None:
    """The widest box around the optical axis that ``camera`` sees while keeping at least
    half the σ extent it has on the axis, shrunk by ``margin``; None if nothing is left (or
    the axis points within 10° of a pole). Width first: γ* lives on the γ extent."""
    s0, g0 = (float(v) for v in bearing_to_features(camera.R_body_cam @ [0.0, 0.0, 1.0]))
    if not math.radians(10.0) < s0 < math.radians(170.0):
        return None
    chosen: tuple[float, float] | None = None
    axis_height: float | None = None
    for w in np.radians(np.arange(1.0, 180.0, 1.0)):
        if not _box_visible(camera, s0, g0, math.radians(0.5), w):
            break  # wider boxes miss the horizon row too
        lo, hi = math.radians(0.5), min(s0, math.pi - s0)
        for _ in range(12):  # bisect the largest visible half-height at this half-width
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _box_visible(camera, s0, g0, mid, w) else (lo, mid)
        axis_height = lo if axis_height is None else axis_height
        if lo < 0.5 * axis_height:
            break
        chosen = (lo, float(w))
    if chosen is None or min(chosen) <= margin:
        return None
    h, w = chosen
    return CoverageBox(s0 - h + margin, s0 + h - margin, g0 - w + margin, g0 + w - margin)


def merge_boxes(boxes: Sequence[CoverageBox]) -> tuple[CoverageBox, ...]:
    """Merge boxes whose γ arcs overlap and whose σ bands overlap (σ: the common band)."""
    merged = list(boxes)
    changed = True
    while changed:
        changed = False
        for i in range(len(merged)):
            for j in range(i + 1, len(merged)):
                union = _merged(merged[i], merged[j])
                if union is not None:
                    merged[i] = union
                    del merged[j]
                    changed = True
                    break
            if changed:
                break
    return tuple(merged)


def _merged(a: CoverageBox, b: CoverageBox) -> CoverageBox | None:
    sigma_min, sigma_max = max(a.sigma_min, b.sigma_min), min(a.sigma_max, b.sigma_max)
    if sigma_max - sigma_min < math.radians(5.0):
        return None
    if a.full_circle or b.full_circle:
        return CoverageBox(sigma_min, sigma_max, -math.pi, math.pi)
    start = b.on_arc(a.gamma_min) - TWO_PI  # a's start, just before b's
    for a_min in (start, start + TWO_PI):
        a_max = a_min + (a.gamma_max - a.gamma_min)
        if a_min <= b.gamma_max and b.gamma_min <= a_max:  # the arcs overlap
            low, high = min(a_min, b.gamma_min), max(a_max, b.gamma_max)
            if high - low >= TWO_PI:
                return CoverageBox(sigma_min, sigma_max, -math.pi, math.pi)
            return CoverageBox(sigma_min, sigma_max, low, high)
    return None


def rig_coverage(
    cameras: Sequence[CameraModel], margin: float = DEFAULT_MARGIN
) -> tuple[CoverageBox, ...]:
    """The coverage boxes of a rig (merged where the cameras' views overlap)."""
    boxes = [box for box in (camera_box(c, margin) for c in cameras) if box is not None]
    return merge_boxes(boxes)


def box_for(boxes: Sequence[CoverageBox], sigma: float, gamma: float) -> CoverageBox | None:
    """The box holding (σ, γ), else the nearest one; None without boxes (full sphere)."""
    if not boxes:
        return None
    return min(boxes, key=lambda box: box.distance(sigma, gamma))

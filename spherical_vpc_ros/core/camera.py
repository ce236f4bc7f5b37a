"""Real cameras on the sphere: pixel ↔ body bearing through intrinsics, distortion and mount.

The camera optical frame follows ROS: z along the optical axis, x to the image right, y to
the image bottom. ``R_body_cam`` maps optical-frame vectors into the body FRD frame.
Distortion models are those of ``sensor_msgs/CameraInfo``: ``plumb_bob`` and
``rational_polynomial`` (OpenCV's standard model) and ``equidistant`` (OpenCV's fisheye
model, θ_d = θ(1 + k₁θ² + k₂θ⁴ + k₃θ⁶ + k₄θ⁸) with θ the angle from the optical axis). The
equidistant model is written out here rather than called from ``cv2.fisheye``, which
normalises by z and so stops at 90° from the axis; written out it covers fisheye lenses of
180° and more (θ up to where θ_d stops increasing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.types import Bearing, Feature, FloatArray, Pixel, Rotation3

DistortionModel = Literal["plumb_bob", "rational_polynomial", "equidistant"]
_COEFF_COUNTS: dict[str, tuple[int, ...]] = {
    "plumb_bob": (0, 4, 5),
    "rational_polynomial": (8,),
    "equidistant": (0, 4),
}
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)


def _undistort_points(pixels: FloatArray, K: FloatArray, distortion: FloatArray) -> FloatArray:
    """cv2.undistortPoints iterated to ``_UNDISTORT_CRITERIA`` (OpenCV ≥ 5 takes the
    criteria there; 4.x, as on Ubuntu 24.04, has them in undistortPointsIter)."""
    iterate = getattr(cv2, "undistortPointsIter", None)
    if iterate is not None:
        return np.asarray(iterate(pixels, K, distortion, None, None, _UNDISTORT_CRITERIA))
    return np.asarray(
        cv2.undistortPoints(pixels, K, distortion, R=None, P=None, criteria=_UNDISTORT_CRITERIA)
    )


#: Largest angle from the optical axis an equidistant lens is modelled to (rad).
MAX_FISHEYE_THETA = np.radians(135.0)


def _fisheye_distort(theta: FloatArray, k: FloatArray) -> FloatArray:
    """θ_d(θ) of the equidistant model."""
    t2 = theta * theta
    return theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))


def _fisheye_slope(theta: FloatArray, k: FloatArray) -> FloatArray:
    """dθ_d/dθ."""
    t2 = theta * theta
    return 1.0 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])))


def fisheye_theta_limit(k: FloatArray) -> float:
    """The largest θ (≤ :data:`MAX_FISHEYE_THETA`) up to which θ_d(θ) keeps increasing."""
    grid = np.linspace(0.0, MAX_FISHEYE_THETA, 2701)
    falling = np.nonzero(_fisheye_slope(grid, k) <= 0.0)[0]
    return float(grid[falling[0] - 1]) if falling.size else float(MAX_FISHEYE_THETA)


def _fisheye_undistort(theta_d: FloatArray, k: FloatArray, theta_max: float) -> FloatArray:
    """θ with θ_d(θ) = ``theta_d`` (Newton from θ = θ_d; NaN beyond ``theta_max``)."""
    theta = np.minimum(theta_d.copy(), theta_max)
    for _ in range(30):
        step = (_fisheye_distort(theta, k) - theta_d) / _fisheye_slope(theta, k)
        theta = np.clip(theta - step, 0.0, theta_max)
        if np.all(np.abs(step) < 1e-14):
            break
    residual = np.abs(_fisheye_distort(theta, k) - theta_d)
    return np.where(residual <= 1e-9 * np.maximum(1.0, theta_d), theta, np.nan)


def mount_rotation(azimuth: float, elevation: float = 0.0, roll: float = 0.0) -> Rotation3:
    """Rotation from the camera optical frame to body FRD for a camera mount.

    Parameters
    ----------
    azimuth
        Direction of the optical axis in the body x–y plane, from forward towards the right
        wing (rad). The paper's camera looks at 3π/4 (backwards-right).
    elevation
        Optical axis above the body x–y plane (rad, positive up).
    roll
        Rotation of the image about the optical axis (rad).
    """
    ca, sa, ce, se = np.cos(azimuth), np.sin(azimuth), np.cos(elevation), np.sin(elevation)
    z_cam = np.array([ce * ca, ce * sa, -se])
    y_cam = np.array([se * ca, se * sa, ce])
    x_cam = np.cross(y_cam, z_cam)
    base = np.column_stack([x_cam, y_cam, z_cam])
    cr, sr = np.cos(roll), np.sin(roll)
    about_optical_axis = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return base @ about_optical_axis


@dataclass(frozen=True)
class Projection:
    """Pixels of projected bearings with an explicit validity mask (no silent NaN)."""

    pixels: Pixel
    valid: np.ndarray


@dataclass(frozen=True)
class CameraModel:
    """A calibrated camera rigidly mounted on the aircraft.

    Attributes
    ----------
    width, height
        Image size (px).
    K
        3×3 intrinsic matrix (px), as ``CameraInfo.k``.
    distortion
        Distortion coefficients, as ``CameraInfo.d``.
    model
        Distortion model name, as ``CameraInfo.distortion_model``.
    R_body_cam
        Optical frame → body FRD rotation (see :func:`mount_rotation`).
    """

    width: int
    height: int
    K: FloatArray
    distortion: FloatArray = field(default_factory=lambda: np.zeros(5))
    model: DistortionModel = "plumb_bob"
    R_body_cam: Rotation3 = field(default_factory=lambda: mount_rotation(0.0))
    #: Equidistant lenses: the largest modelled angle from the axis (from the distortion).
    theta_limit: float = field(init=False, repr=False, compare=False, default=float(np.pi))

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        d = np.asarray(self.distortion, dtype=np.float64).ravel()
        if self.width <= 0 or self.height <= 0:
            raise GeometryError(f"image size must be positive, got {self.width}×{self.height}")
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise GeometryError(f"intrinsics must be finite with positive focal lengths: {K}")
        if self.model not in _COEFF_COUNTS:
            raise GeometryError(
                f"distortion model {self.model!r} unsupported; use one of {list(_COEFF_COUNTS)}"
            )
        if d.size not in _COEFF_COUNTS[self.model] or not np.all(np.isfinite(d)):
            raise GeometryError(
                f"{self.model} takes {_COEFF_COUNTS[self.model]} finite coefficients, got {d.size}"
            )
        R = np.asarray(self.R_body_cam, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
            raise GeometryError("R_body_cam must be a 3×3 rotation matrix")
        if self.model == "equidistant" and d.size == 0:
            d = np.zeros(4)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "distortion", d)
        object.__setattr__(self, "R_body_cam", R)
        if self.model == "equidistant":
            object.__setattr__(self, "theta_limit", fisheye_theta_limit(d))
        self._check_plausible()

    def _check_plausible(self) -> None:
        """Refuse calibrations that cannot describe a real camera (e.g. f = 1e300, D = 1e10).

        Focal lengths and the principal point must be of the image's scale, and the
        distortion must invert: pixels across the central image, back-projected and projected
        again, must land where they started.
        """
        K, size = self.K, max(self.width, self.height)
        if not (1.0 <= K[0, 0] <= 100.0 * size and 1.0 <= K[1, 1] <= 100.0 * size):
            raise GeometryError(
                f"focal lengths ({K[0, 0]:.4g}, {K[1, 1]:.4g}) px are implausible for a "
                f"{self.width}×{self.height} image: allowed 1 … {100 * size} px"
            )
        if not (
            -self.width <= K[0, 2] <= 2 * self.width and -self.height <= K[1, 2] <= 2 * self.height
        ):
            raise GeometryError(f"principal point ({K[0, 2]:.4g}, {K[1, 2]:.4g}) is off the image")
        u, v = np.meshgrid(
            np.linspace(0.25, 0.75, 3) * self.width, np.linspace(0.25, 0.75, 3) * self.height
        )
        pixels = np.column_stack([u.ravel(), v.ravel()])
        with np.errstate(all="ignore"):
            rays = self.pixel_to_bearing_camera(pixels)
            back = self.project_camera(rays) if np.all(np.isfinite(rays)) else None
        if back is None or not np.all(back.valid):
            raise GeometryError(f"distortion {self.distortion} does not invert over the image")
        # The distortion may bend the view, not shrink or stretch it tenfold: compare the
        # angle spanned by the central half of the image with the distortion-free one.
        span = float(np.arccos(np.clip(rays[0] @ rays[-1], -1.0, 1.0)))
        corners = np.column_stack([(pixels[[0, -1]] - K[:2, 2]) / np.diag(K)[:2], np.ones(2)])
        corners /= np.linalg.norm(corners, axis=1, keepdims=True)
        span_pinhole = float(np.arccos(np.clip(corners[0] @ corners[1], -1.0, 1.0)))
        if not 0.1 * span_pinhole <= span <= 10.0 * span_pinhole:
            raise GeometryError(
                f"distortion {self.distortion} changes the central field of view from "
                f"{np.degrees(span_pinhole):.3g}° to {np.degrees(span):.3g}°: implausible"
            )
        error = float(np.max(np.abs(back.pixels - pixels)))
        if not error <= 1.0:
            raise GeometryError(
                f"distortion {self.distortion} does not invert over the image "
                f"(round trip {error:.3g} px)"
            )

    @classmethod
    def pinhole(
        cls, width: int, height: int, horizontal_fov: float, *, R_body_cam: Rotation3 | None = None
    ) -> CameraModel:
        """A distortion-free camera with square pixels and the given horizontal FOV (rad)."""
        f = (width / 2.0) / np.tan(horizontal_fov / 2.0)
        K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
        mount = mount_rotation(0.0) if R_body_cam is None else R_body_cam
        return cls(width, height, K, np.zeros(5), "plumb_bob", mount)

    @classmethod
    def fisheye(
        cls,
        width: int,
        height: int,
        horizontal_fov: float,
        *,
        R_body_cam: Rotation3 | None = None,
        distortion: ArrayLike = (0.0, 0.0, 0.0, 0.0),
    ) -> CameraModel:
        """An equidistant lens whose image width spans ``horizontal_fov`` (rad; may exceed
        π), square pixels, principal point at the centre (r = f·θ, so f = (w/2)/(fov/2))."""
        f = (width / 2.0) / (horizontal_fov / 2.0)
        K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
        mount = mount_rotation(0.0) if R_body_cam is None else R_body_cam
        return cls(width, height, K, np.asarray(distortion, float), "equidistant", mount)

    @property
    def focal_px(self) -> float:
        """Mean focal length (px)."""
        return float(0.5 * (self.K[0, 0] + self.K[1, 1]))

    def _checked_pixels(self, pixels: ArrayLike) -> FloatArray:
        p = np.atleast_2d(np.asarray(pixels, dtype=np.float64))
        if p.shape[-1] != 2 or not np.all(np.isfinite(p)):
            raise GeometryError(f"pixels must be finite (u, v) pairs, got {pixels!r}")
        inside = (p[:, 0] >= 0) & (p[:, 0] <= self.width) & (p[:, 1] >= 0)
        inside &= p[:, 1] <= self.height
        if not np.all(inside):
            raise GeometryError(f"pixel outside the {self.width}×{self.height} image: {p}")
        return p

    def pixel_to_bearing_camera(self, pixels: ArrayLike) -> Bearing:
        """Unit bearings (n, 3) in the optical frame for pixels (n, 2), undistorting exactly."""
        p = self._checked_pixels(pixels).reshape(-1, 1, 2)
        if self.model == "equidistant":
            return self._fisheye_rays(p.reshape(-1, 2))
        normalized = _undistort_points(p, self.K, self.distortion)
        xy = normalized.reshape(-1, 2)
        rays = np.column_stack([xy, np.ones(len(xy))])
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def _fisheye_rays(self, pixels: FloatArray) -> Bearing:
        """Equidistant back-projection: distorted radius θ_d → θ, then the direction."""
        K = self.K
        y = (pixels[:, 1] - K[1, 2]) / K[1, 1]
        x = (pixels[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        theta_d = np.hypot(x, y)
        theta = _fisheye_undistort(theta_d, self.distortion, self.theta_limit)
        if not np.all(np.isfinite(theta)):
            raise GeometryError(f"pixel beyond the lens's modelled field of view: {pixels}")
        scale = np.where(theta_d > 1e-12, np.sin(theta) / np.maximum(theta_d, 1e-300), 1.0)
        return np.column_stack([x * scale, y * scale, np.cos(theta)])

    def _fisheye_project(self, b: FloatArray) -> Projection:
        """Equidistant projection of optical-frame directions (valid up to the lens limit)."""
        norm = np.linalg.norm(b, axis=1)
        r = np.hypot(b[:, 0], b[:, 1])
        theta = np.arctan2(r, b[:, 2])
        in_lens = (norm > 0) & (theta <= self.theta_limit)
        theta_d = _fisheye_distort(theta, self.distortion)
        scale = np.where(r > 1e-12 * norm, theta_d / np.maximum(r, 1e-300), 1.0 / norm)
        x, y = b[:, 0] * scale, b[:, 1] * scale
        K = self.K
        pixels = np.column_stack([K[0, 0] * x + K[0, 1] * y + K[0, 2], K[1, 1] * y + K[1, 2]])
        pixels[~in_lens] = np.nan
        valid = in_lens.copy()
        valid[in_lens] &= (pixels[in_lens, 0] >= 0) & (pixels[in_lens, 0] <= self.width)
        valid[in_lens] &= (pixels[in_lens, 1] >= 0) & (pixels[in_lens, 1] <= self.height)
        return Projection(pixels=pixels, valid=valid)

    def pixel_to_bearing_body(self, pixels: ArrayLike) -> Bearing:
        """Unit bearings (n, 3) in body FRD for pixels (n, 2)."""
        return self.pixel_to_bearing_camera(pixels) @ self.R_body_cam.T

    def project_camera(self, bearings_cam: ArrayLike) -> Projection:
        """Project optical-frame directions (n, 3) to pixels; invalid if behind or outside."""
        b = np.atleast_2d(np.asarray(bearings_cam, dtype=np.float64))
        if b.shape[-1] != 3 or not np.all(np.isfinite(b)):
            raise GeometryError("bearings must be finite 3-vectors")
        if self.model == "equidistant":
            return self._fisheye_project(b)
        in_front = b[:, 2] > 1e-9
        pixels = np.full((len(b), 2), np.nan)
        if np.any(in_front):
            pts = b[in_front] / b[in_front, 2:3]
            zero = np.zeros(3)
            projected, _ = cv2.projectPoints(pts, zero, zero, self.K, self.distortion)
            pixels[in_front] = projected.reshape(-1, 2)
        valid = in_front.copy()
        valid[in_front] &= (pixels[in_front, 0] >= 0) & (pixels[in_front, 0] <= self.width)
        valid[in_front] &= (pixels[in_front, 1] >= 0) & (pixels[in_front, 1] <= self.height)
        return Projection(pixels=pixels, valid=valid)

    def project_body(self, bearings_body: ArrayLike) -> Projection:
        """Project body FRD directions (n, 3) to pixels."""
        b = np.atleast_2d(np.asarray(bearings_body, dtype=np.float64))
        return self.project_camera(b @ self.R_body_cam)


def paper_pixel_to_features(
    pixels: ArrayLike, *, focal_px: float, width: int, height: int, mount_azimuth: float
) -> Feature:
    """The paper's small-angle mapping, eqs. (1)–(2), in this package's σ convention.

    The printed eq. (1) measures colatitude from the upward axis; with σ from body +z
    (down), as everywhere here, its sign flips: σ ≈ π/2 − atan((v − h/2)/f).
    γ ≈ atan((u − w/2)/f) + mount azimuth (eq. 2; the paper's mount is 3π/4).
    Valid only for a level, distortion-free camera near the image centre.
    """
    p = np.atleast_2d(np.asarray(pixels, dtype=np.float64))
    sigma = np.pi / 2.0 - np.arctan((p[:, 1] - height / 2.0) / focal_px)
    gamma = np.arctan((p[:, 0] - width / 2.0) / focal_px) + mount_azimuth
    return np.column_stack([sigma, gamma])

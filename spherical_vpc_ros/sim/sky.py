"""Synthetic sky imagery for the detector: gradient, noise, vignetting, clouds, terrain, targets.

A target is a small blurred blob whose size and contrast follow from its range through the
same camera model the geometry core uses: apparent diameter d = f·D/R pixels, contrast
attenuated as exp(−R/visibility); the blob is the object's disk convolved with a Gaussian
PSF, so sub-pixel objects get dimmer, not smaller. Images are rendered per frame from a seed
(nothing is stored); intensities are in 8-bit gray levels before quantisation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from spherical_vpc_ros.core.camera import CameraModel


@dataclass(frozen=True)
class SkySettings:
    """Background model (gray levels unless stated)."""

    width: int = 640
    height: int = 480
    sky_top: float = 185.0
    sky_bottom: float = 225.0
    noise_std: float = 2.0
    vignetting: float = 0.25  # fraction of brightness lost in the corners
    cloud_amplitude: float = 10.0
    cloud_scale_px: float = 25.0
    cloud_velocity_px: tuple[float, float] = (0.6, 0.1)  # per frame
    horizon_fraction: float | None = 0.85  # horizon row / height; None: all sky
    terrain_level: float = 80.0
    terrain_texture: float = 20.0
    psf_sigma_px: float = 0.7


@dataclass(frozen=True)
class Target:
    """A target in the image: centre (OpenCV pixel coordinates), diameter, contrast."""

    u: float
    v: float
    diameter_px: float
    contrast: float  # gray levels at full coverage; negative = darker than the sky

    def peak_contrast(self, psf_sigma_px: float) -> float:
        """Peak deviation after blurring (what the detector can see)."""
        sigma2 = psf_sigma_px**2 + self.diameter_px**2 / 16.0
        area = math.pi * self.diameter_px**2 / 4.0
        return self.contrast * min(1.0, area / (2.0 * math.pi * sigma2))


def target_from_range(
    camera: CameraModel,
    bearing_body: np.ndarray,
    range_m: float,
    *,
    size_m: float = 0.3,
    contrast: float = -60.0,
    visibility_m: float = 50.0,
) -> Target | None:
    """The target an object of size ``size_m`` at ``range_m`` along ``bearing_body`` makes."""
    projection = camera.project_body(bearing_body)
    if not projection.valid[0]:
        return None
    u, v = projection.pixels[0]
    diameter = camera.focal_px * size_m / max(range_m, 1e-6)
    return Target(float(u), float(v), diameter, contrast * math.exp(-range_m / visibility_m))


class SkyRenderer:
    """Renders frame k of a seeded sequence with any number of targets."""

    def __init__(self, settings: SkySettings | None = None, seed: int = 0) -> None:
        self.settings = s = settings or SkySettings()
        self.rng = np.random.default_rng(seed)
        rows = np.linspace(0.0, 1.0, s.height, dtype=np.float32)[:, None]
        sky = s.sky_top + (s.sky_bottom - s.sky_top) * rows
        yy, xx = np.mgrid[0 : s.height, 0 : s.width].astype(np.float32)
        r2 = ((xx - s.width / 2) / (s.width / 2)) ** 2 + (
            (yy - s.height / 2) / (s.height / 2)
        ) ** 2
        self._vignette = (1.0 - s.vignetting * r2 / 2.0).astype(np.float32)
        self._background = np.broadcast_to(sky, (s.height, s.width)).astype(np.float32)
        pad = 256
        noise = self.rng.normal(0, 1, (s.height + pad, s.width + pad)).astype(np.float32)
        field = cv2.GaussianBlur(noise, (0, 0), s.cloud_scale_px)
        field *= s.cloud_amplitude / (field.std() + 1e-9)
        self._clouds, self._pad = field, pad
        self._terrain_mask = np.zeros((s.height, s.width), bool)
        if s.horizon_fraction is not None:
            row = int(s.height * s.horizon_fraction)
            self._terrain_mask[row:] = True
            texture = cv2.GaussianBlur(
                self.rng.normal(0, 1, (s.height, s.width)).astype(np.float32), (0, 0), 2.0
            )
            texture *= s.terrain_texture / (texture.std() + 1e-9)
            self._terrain = s.terrain_level + texture
        self._yy, self._xx = yy, xx

    @property
    def sky_mask(self) -> np.ndarray:
        """uint8 mask, 255 where the sky is."""
        return np.where(self._terrain_mask, 0, 255).astype(np.uint8)

    def render_float(self, frame: int, targets: Sequence[Target] = ()) -> np.ndarray:
        """Frame ``frame`` as float32 gray levels (before noise quantisation)."""
        s = self.settings
        dx = int(frame * s.cloud_velocity_px[0]) % self._pad
        dy = int(frame * s.cloud_velocity_px[1]) % self._pad
        clouds = self._clouds[dy : dy + s.height, dx : dx + s.width]
        image = (self._background + clouds) * self._vignette
        if s.horizon_fraction is not None:
            image = np.where(self._terrain_mask, self._terrain * self._vignette, image)
        for target in targets:
            self._add_target(image, target)
        image = image + self.rng.normal(0, s.noise_std, image.shape).astype(np.float32)
        return image

    def render(
        self,
        frame: int,
        targets: Sequence[Target] = (),
        *,
        encoding: str = "mono8",
    ) -> np.ndarray:
        """Frame as a ``sensor_msgs/Image``-style array: mono8, mono16 or bgr8/rgb8."""
        image = self.render_float(frame, targets)
        if encoding == "mono16":
            return np.clip(image * 256.0, 0, 65535).astype(np.uint16)
        gray = np.clip(image + 0.5, 0, 255).astype(np.uint8)
        if encoding in ("bgr8", "rgb8"):
            return np.dstack([gray, gray, gray])
        return gray

    def _add_target(self, image: np.ndarray, target: Target) -> None:
        s = self.settings
        sigma = math.sqrt(s.psf_sigma_px**2 + target.diameter_px**2 / 16.0)
        radius = math.ceil(4 * sigma) + 1
        x0, x1 = max(0, int(target.u) - radius), min(s.width, int(target.u) + radius + 1)
        y0, y1 = max(0, int(target.v) - radius), min(s.height, int(target.v) + radius + 1)
        if x0 >= x1 or y0 >= y1:
            return
        xs = self._xx[y0:y1, x0:x1] - target.u
        ys = self._yy[y0:y1, x0:x1] - target.v
        blob = np.exp(-(xs**2 + ys**2) / (2 * sigma**2))
        image[y0:y1, x0:x1] += target.peak_contrast(s.psf_sigma_px) * blob

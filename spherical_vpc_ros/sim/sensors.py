"""Simulated sensors: mocap (position + yaw) and the point-feature sensor.

The feature sensor is either the paper's *virtual point* (the true line of sight on the full
sphere, de-rotated, plus angular noise) or a *camera*: the true line of sight projected
through a real perspective camera mounted on the body (intrinsics, mount, field of view),
with pixel noise, then mapped back to the sphere and de-rotated by the *estimated* attitude,
as the real pipeline does. Both model processing delay and missed detections.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.derotation import derotate, level_from_body, pixel_to_level_features
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.sim.plant import PlantState
from spherical_vpc_ros.sim.scenario import CameraSpec, MocapSpec, SensorSpec


@dataclass(frozen=True)
class MocapSample:
    """One mocap sample (world NED position, yaw, and the attitude it also reports)."""

    time_s: float
    position_ned: FloatArray
    yaw: float
    roll: float
    pitch: float


class MocapSensor:
    """Samples the true pose at a fixed rate with Gaussian noise."""

    def __init__(self, spec: MocapSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self._sigma = np.array([spec.position_noise_m] * 3 + [spec.yaw_noise_rad])

    def sample(self, time_s: float, truth: PlantState) -> MocapSample:
        """A noisy pose at ``time_s`` (noise n, e, d, ψ: four consecutive normal draws)."""
        noise = self.rng.standard_normal(4) * self._sigma
        yaw = truth.yaw + float(noise[3])
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return MocapSample(time_s, truth.position + noise[:3], yaw, truth.roll, truth.pitch)


def body_bearing(truth: PlantState, object_ned: FloatArray) -> FloatArray:
    """Line of sight to the object in body FRD (unit vector)."""
    cy, sy = math.cos(truth.yaw), math.sin(truth.yaw)
    north, east, down = (object_ned - truth.position).tolist()
    level = np.array([cy * north + sy * east, -sy * north + cy * east, down])
    body = level_from_body(truth.roll, truth.pitch).T @ level  # R_world_body = Rz Ry Rx
    return body / math.sqrt(float(body @ body))


def camera_from_spec(spec: CameraSpec) -> CameraModel:
    """The perspective camera of a scenario."""
    mount = mount_rotation(spec.mount_azimuth, spec.mount_elevation)
    return CameraModel.pinhole(spec.width, spec.height, spec.horizontal_fov, R_body_cam=mount)


class FeatureSensor:
    """Produces de-rotated features with delay, noise and misses."""

    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.camera = camera_from_spec(spec.camera) if spec.mode == "camera" else None
        self.misses = 0
        self.out_of_view = 0

    def capture(
        self,
        time_s: float,
        truth: PlantState,
        object_ned: FloatArray,
        roll_est: float,
        pitch_est: float,
    ) -> FeatureMeasurement | None:
        """Image the object at ``time_s`` (None if missed or not visible)."""
        if time_s < self.spec.detect_after_s:
            return None
        if self.rng.random() < self.spec.miss_probability:
            self.misses += 1
            return None
        bearing = body_bearing(truth, object_ned)
        try:
            if self.camera is None:
                sigma, gamma = derotate(bearing, roll_est, pitch_est)
                noise = self.rng.normal(0.0, self.spec.feature_noise, 2)
                sigma, gamma = sigma + noise[0], gamma + noise[1]
            else:
                projection = self.camera.project_body(bearing)
                if not projection.valid[0]:
                    self.out_of_view += 1
                    return None
                pixel = projection.pixels + self.rng.normal(
                    0.0, self.spec.camera.pixel_noise_px, (1, 2)
                )
                pixel = np.clip(pixel, 0, [self.camera.width, self.camera.height])
                sigma, gamma = pixel_to_level_features(self.camera, pixel, roll_est, pitch_est)[0]
        except GeometryError:
            return None
        return FeatureMeasurement(
            time_s, float(sigma), float(math.atan2(math.sin(gamma), math.cos(gamma)))
        )


class DelayLine:
    """Releases items ``delay_s`` after their stamp (image-processing latency)."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self._queue: deque[FeatureMeasurement] = deque()

    def push(self, item: FeatureMeasurement | None) -> None:
        """Queue a measurement (None is ignored)."""
        if item is not None:
            self._queue.append(item)

    def pop_ready(self, now_s: float) -> FeatureMeasurement | None:
        """The newest measurement whose delay has elapsed, or None."""
        ready = None
        while self._queue and self._queue[0].time_s + self.delay_s <= now_s + 1e-9:
            ready = self._queue.popleft()
        return ready

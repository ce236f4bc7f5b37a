"""Simulated sensors: mocap (position + yaw) and the point-feature sensor.

The feature sensor is either the paper's *virtual point* (the true line of sight on the full
sphere, de-rotated, plus angular noise) or a *camera*: the true line of sight projected
through a real perspective camera mounted on the body (intrinsics, mount, field of view),
with pixel noise, then mapped back to the sphere and de-rotated by the *estimated* attitude,
as the real pipeline does. Both model processing delay and missed detections; the camera
also its detector's track confirmation (a target is reported from the frame that confirms
its track on), so a one-frame glimpse is never a detection.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from spherical_vpc_ros.core.camera import CameraModel, DistortionModel, mount_rotation
from spherical_vpc_ros.core.coverage import flat_from_boxes, limited_coverage, rig_coverage
from spherical_vpc_ros.core.derotation import pixel_to_level_features, rotate_level_from_body
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.sphere import vector_to_features
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.sim.plant import PlantState
from spherical_vpc_ros.sim.scenario import CameraSpec, MocapSpec, Scenario, SensorSpec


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
    return np.array(_body_bearing(truth, object_ned))


def _body_bearing(truth: PlantState, object_ned: FloatArray) -> tuple[float, float, float]:
    cy, sy = math.cos(truth.yaw), math.sin(truth.yaw)
    north, east, down = (object_ned - truth.position).tolist()
    # R_world_body = Rz Ry Rx: to the level frame by −ψ, then to the body by R_level_bodyᵀ.
    x, y, z = rotate_level_from_body(
        truth.roll,
        truth.pitch,
        cy * north + sy * east,
        -sy * north + cy * east,
        down,
        inverse=True,
    )
    norm = math.sqrt(x * x + y * y + z * z)
    return x / norm, y / norm, z / norm


def camera_from_spec(spec: CameraSpec) -> CameraModel:
    """One camera of a scenario's rig (pinhole or equidistant fisheye)."""
    mount = mount_rotation(spec.mount_azimuth, spec.mount_elevation)
    if spec.lens == "equidistant":
        return CameraModel.fisheye(
            spec.width,
            spec.height,
            spec.horizontal_fov,
            R_body_cam=mount,
            distortion=spec.distortion or (0.0, 0.0, 0.0, 0.0),
        )
    camera = CameraModel.pinhole(spec.width, spec.height, spec.horizontal_fov, R_body_cam=mount)
    if spec.distortion:
        model: DistortionModel = (
            "rational_polynomial" if len(spec.distortion) == 8 else "plumb_bob"
        )
        distortion = np.asarray(spec.distortion, dtype=np.float64)
        return CameraModel(camera.width, camera.height, camera.K, distortion, model, mount)
    return camera


@functools.lru_cache(maxsize=64)
def rig_coverage_of(rig: tuple[CameraSpec, ...]) -> tuple[float, ...]:
    """``vpc.avoidance.coverage`` (flat boxes) of a scenario's rig (cached: ~0.1 s a camera)."""
    return flat_from_boxes(rig_coverage([camera_from_spec(spec) for spec in rig]))


def avoider_settings(scenario: Scenario) -> VpcSettings:
    """The scenario's VPC settings, with the camera rig's coverage filled in (24a) when the
    sensor is a camera rig, ``sensor.coverage_from_rig`` is on and none is given."""
    settings, sensor = scenario.vpc, scenario.sensor
    given = limited_coverage(settings.avoidance.coverage)
    if sensor.mode != "camera" or not sensor.coverage_from_rig or given:
        return settings
    return settings.with_overrides(avoidance={"coverage": rig_coverage_of(sensor.rig)})


class FeatureSensor:
    """Produces de-rotated features with delay, noise and misses."""

    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.rig = [
            (camera_spec, camera_from_spec(camera_spec))
            for camera_spec in (spec.rig if spec.mode == "camera" else ())
        ]
        self.misses = 0
        self.out_of_view = 0
        self.track = TrackConfirmation(
            spec.target_snr if self.rig else None, spec.track_coast_frames
        )

    def capture(
        self,
        time_s: float,
        truth: PlantState,
        object_ned: FloatArray,
        roll_est: float,
        pitch_est: float,
    ) -> FeatureMeasurement | None:
        """Image the object at ``time_s``: None if missed, not visible or its track not
        yet confirmed."""
        return self.track.update(self._detect(time_s, truth, object_ned, roll_est, pitch_est))

    def _detect(
        self,
        time_s: float,
        truth: PlantState,
        object_ned: FloatArray,
        roll_est: float,
        pitch_est: float,
    ) -> FeatureMeasurement | None:
        """This frame's detection of the object (None if missed or not visible)."""
        if time_s < self.spec.detect_after_s:
            return None
        if self.rng.random() < self.spec.miss_probability:
            self.misses += 1
            return None
        bearing = _body_bearing(truth, object_ned)
        name = ""
        try:
            if not self.rig:
                sigma, gamma = vector_to_features(
                    *rotate_level_from_body(roll_est, pitch_est, *bearing)
                )
                noise = self.rng.normal(0.0, self.spec.feature_noise, 2)
                sigma, gamma = sigma + noise[0], gamma + noise[1]
            else:
                seen = self._image(np.array(bearing))
                if seen is None:
                    self.out_of_view += 1
                    return None
                spec, camera, projection = seen
                pixel = projection + self.rng.normal(0.0, spec.pixel_noise_px, (1, 2))
                pixel = np.clip(pixel, 0, [camera.width, camera.height])
                sigma, gamma = pixel_to_level_features(camera, pixel, roll_est, pitch_est)[0]
                name = spec.name
        except GeometryError:
            return None
        return FeatureMeasurement(
            time_s, float(sigma), float(math.atan2(math.sin(gamma), math.cos(gamma))), name
        )

    def _image(self, bearing: FloatArray) -> tuple[CameraSpec, CameraModel, FloatArray] | None:
        """The first camera of the rig that images ``bearing``, and its pixel."""
        for spec, camera in self.rig:
            projection = camera.project_body(bearing)
            if projection.valid[0]:
                return spec, camera, projection.pixels
        return None


class TrackConfirmation:
    """The detector's confirmation as the simulator's camera sees it (docs/detection.md):
    the HMM score at the target, T ← max(0, e + α·T), with e = min(SNR, clip) − β in a frame
    where the target is detected and −β in one where it is not (missed, or out of view:
    noise, SNR ≈ 0) — α, β, the clip and the threshold the detector's own. Detections are
    reported from the frame whose T reaches the threshold on, until more than
    ``coast_frames`` frames in a row have none (the track coasts, then drops: T starts
    again from 0). A single frame never confirms (the threshold exceeds clip − β); at the
    defaults a target of SNR 6 is confirmed by two frames in a row or by two around one
    frame without it. ``target_snr`` None: every detection is reported."""

    def __init__(self, target_snr: float | None, coast_frames: int) -> None:
        from spherical_vpc_ros.core.detection.detector import DetectorSettings

        detector = DetectorSettings()
        self.enabled = target_snr is not None
        beta = detector.evidence_bias
        self.hit_evidence = min(target_snr or 0.0, detector.snr_clip) - beta
        self.miss_evidence = -beta
        self.forgetting = detector.forgetting
        self.threshold = detector.detection_threshold
        self.coast_frames = coast_frames
        self.confirmed = not self.enabled
        self.score = 0.0
        self._without = 0  # frames without a detection since the last
        self.held_back = 0  # detections not reported: their track not yet confirmed

    def update(self, detection: FeatureMeasurement | None) -> FeatureMeasurement | None:
        """This frame's detection (or None) → what the detector reports."""
        if not self.enabled:
            return detection
        evidence = self.miss_evidence if detection is None else self.hit_evidence
        self.score = max(0.0, evidence + self.forgetting * self.score)
        if detection is None:
            self._without += 1
            if self.confirmed and self._without > self.coast_frames:
                self.confirmed, self.score = False, 0.0
            return None
        self._without = 0
        if not self.confirmed:
            if self.score < self.threshold:
                self.held_back += 1
                return None
            self.confirmed = True
        return detection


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

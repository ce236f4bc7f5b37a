"""``feature_detector``: sensor_msgs/Image → the object's pixel feature (CMO + HMM TBD).

Subscribes ``image`` (sensor_msgs/Image, sensor QoS; mono8, mono16, bgr8, rgb8, 32FC1).
Publishes ``detection`` (geometry_msgs/PointStamped, reliable): x = u, y = v (px, OpenCV
convention, centre of the top-left pixel = 0, 0), z = HMM score; header = the image's stamp
and optical frame. Only confirmed tracks are published (coasting ones too, flagged in
diagnostics). ``detection/debug_image`` (mono8 score map) if ``publish_debug_image``.
``/diagnostics``: frames, rejections by reason, processing time, track id/age.
"""

from __future__ import annotations

import sys
from typing import Any

import cv2
import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import Image

from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector
from spherical_vpc_ros.core.health import HealthMonitor
from spherical_vpc_ros.core.stage_times import StageTimes
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    SENSOR_PUB_QOS,
    SENSOR_QOS,
    NodeWithoutPublisherEvents,
    assess_health,
    clock_seconds,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    log_startup,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.conversions import (
    array_to_image,
    image_from_cdr,
    image_to_array,
    stamp_to_seconds,
)
from spherical_vpc_ros.nodes.params import (
    Doc,
    ParamSpec,
    dataclass_specs,
    declare_parameters,
    declare_settings,
    install_validator,
)

DOCS: dict[str, Doc] = {
    "structuring_length": ("px", "CMO line length (odd); targets narrower respond", 3, 31),
    "polarity": ("", "'both', 'dark' (dark on bright) or 'bright'", None, None),
    "presmooth": ("", "3×3 binomial pre-filter matched to the PSF", None, None),
    "noise_window": ("px", "local-contrast window (pooled px)", 4, 512),
    "noise_floor": ("gray levels", "smallest local std", 0.01, 100.0),
    "statistics_every_frames": ("frames", "refresh local statistics this often", 1, 1000),
    "snr_clip": ("", "single-frame SNR cap", 0.1, 100.0),
    "forgetting": ("", "α of the HMM recursion", 0.0, 0.999),
    "evidence_bias": ("", "β: SNR that counts as no evidence", 0.0, 100.0),
    "detection_threshold": (
        "",
        "HMM score to confirm (> snr_clip − β rejects 1-frame clutter)",
        0.01,
        1000.0,
    ),
    "max_candidates": ("", "ranked candidates per frame", 1, 20),
    "min_separation_px": ("px", "between ranked candidates", 1, 1000),
    "gate_px": ("px", "track association gate", 0.5, 1000.0),
    "max_missed_frames": ("frames", "a track coasts this many frames, then drops", 0, 1000),
    "mono16_shift": ("bits", "mono16 → 8 bit right shift", 0, 8),
    "search_every_frames": (
        "frames",
        "while a track is held, search the rest of the frame once in this many frames; "
        "every frame the window around the track (1 = whole frame every frame)",
        1,
        1000,
    ),
    "search_strips": (
        "",
        "spread that search over the frames, one horizontal strip each (no frame costs a "
        "whole search); false: the whole frame every search_every_frames-th frame",
        None,
        None,
    ),
    "track_window_px": (
        "px",
        "half size of the tracking window (≥ gate_px + 2 · structuring_length)",
        8,
        4096,
    ),
    "compiled": ("", "fused numba SNR + HMM kernel (false: the OpenCV reference)", None, None),
}
NODE_SPECS = [
    ParamSpec(
        "opencv_threads",
        1,
        "OpenCV worker threads (1 is fastest at camera resolutions on a small computer "
        "shared with other nodes; 0 = OpenCV's default)",
        "",
        0,
        64,
    ),
    ParamSpec("publish_debug_image", False, "publish the HMM score map as mono8"),
    ParamSpec("mask_file", "", "sky mask image (nonzero = sky); empty: whole image"),
    ParamSpec(
        "expected_image_hz", 10.0, "image rate below half of this is degraded", "Hz", 0.0, 1e4
    ),
    ParamSpec(
        "health_window_s", 5.0, "rejections this recent make the node degraded", "s", 0.1, 600.0
    ),
]


def detector_specs() -> list[ParamSpec]:
    """Parameter schema of the detector settings."""
    return dataclass_specs(DetectorSettings(), DOCS, prefix="detector.", skip=("velocities",))


class FeatureDetectorNode(NodeWithoutPublisherEvents):
    """Thin adapter around :class:`PointDetector`."""

    def __init__(self) -> None:
        super().__init__("feature_detector")
        self._options: dict[str, Any] = declare_parameters(self, NODE_SPECS)
        settings = declare_settings(
            self, detector_specs(), DetectorSettings, "detector.", self._apply
        )
        self.detector = PointDetector(settings)
        self.counters: dict[str, int] = {}
        self._set_threads(self._options)
        self._mask = self._load_mask(str(self._options["mask_file"]))
        install_validator(self, NODE_SPECS, self._check_options, self._apply_options)
        self._detection = self.create_publisher(PointStamped, "detection", COMMAND_QOS)
        self._debug = self.create_publisher(Image, "detection/debug_image", SENSOR_PUB_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        # Raw: the pixels are decoded without a copy (see conversions.image_from_cdr).
        on_image = guarded(self, self._on_image, self.counters)
        self.create_subscription(Image, "image", on_image, SENSOR_QOS, raw=True)
        self.stage_times = StageTimes()
        self.health = HealthMonitor()
        self.health.add_input("image", float(self._options["expected_image_hz"]))
        self.health.add_event("rejected frames", window_s=float(self._options["health_window_s"]))
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self._last_ms = float("nan")
        self._published = 0
        self._last_track = (0, 0)
        self.unknown_parameters = unknown_parameters(self)
        log_startup(
            self,
            f"OpenCV threads {self._options['opencv_threads']}, sky mask "
            f"{self._options['mask_file'] or 'none'}",
        )

    def _load_mask(self, path: str) -> np.ndarray | None:
        if not path:
            return None
        mask = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise ValueError(f"mask_file {path!r} cannot be read")
        return mask

    def _apply(self, settings: DetectorSettings) -> None:
        self.detector = PointDetector(settings)

    def _check_options(self, options: dict[str, Any]) -> str | None:
        try:
            self._load_mask(str(options["mask_file"]))
        except ValueError as error:
            return str(error)
        return None

    def _apply_options(self, options: dict[str, Any]) -> None:
        self._mask = self._load_mask(str(options["mask_file"]))
        self._set_threads(options)

    def _set_threads(self, options: dict[str, Any]) -> None:
        self._options.update(options)
        threads = int(self._options["opencv_threads"])
        cv2.setNumThreads(threads if threads > 0 else -1)  # -1: OpenCV's default pool

    def _on_image(self, serialized: bytes) -> None:
        """receive → decode → detect → publish, each stage timed (diagnostics: ``*_ms_p50``,
        ``*_ms_p95``; ``arrival_lag`` is the node clock at receipt minus the image stamp),
        then the detector's deferred work (``deferred``), after the detection is out."""
        now = clock_seconds(self)
        if now is not None:
            self.health.received("image", now)
        try:
            with self.stage_times.stage("decode"):
                msg = image_from_cdr(serialized)
                stamp = TimeMsg(
                    sec=int(msg.header.stamp.sec), nanosec=int(msg.header.stamp.nanosec)
                )
                t = stamp_to_seconds(stamp)
                array = image_to_array(msg)
        except ValueError as error:
            self.detector.counters.rejected += 1
            self.get_logger().warning(f"image rejected: {error}", throttle_duration_sec=1.0)
            return
        if now is not None:
            self.stage_times.record("arrival_lag", now - t)
        mask = (
            self._mask if self._mask is not None and self._mask.shape == array.shape[:2] else None
        )
        with self.stage_times.stage("detect"):
            result = self.detector.process(array, msg.encoding, t, mask=mask)
        self._last_ms = result.processing_time_s * 1e3
        if result.rejected:
            self.get_logger().warning(
                f"image rejected: {result.rejected}", throttle_duration_sec=1.0
            )
            return
        with self.stage_times.stage("publish"):
            self._publish_result(result, stamp, msg, array)
        if self.detector.refresh_pending:  # off the image-to-command path
            with self.stage_times.stage("deferred"):
                self.detector.finish_frame()

    def _publish_result(self, result: Any, stamp: TimeMsg, msg: Any, array: np.ndarray) -> None:
        if result.detections:
            d = result.detections[0]
            out = PointStamped()
            out.header.stamp, out.header.frame_id = stamp, str(msg.header.frame_id)
            out.point.x, out.point.y, out.point.z = d.u, d.v, d.score
            self._detection.publish(out)
            self._published += 1
            self._last_track = (d.track_id, d.track_age)
        if self._options["publish_debug_image"] and self.detector.last_score_map is not None:
            score = self.detector.last_score_map
            scaled = np.clip(score * (255.0 / max(1e-6, float(score.max()))), 0, 255)
            self._debug.publish(
                array_to_image(scaled.astype(np.uint8), "mono8", stamp, str(msg.header.frame_id))
            )

    def _publish_diagnostics(self) -> None:
        c = self.detector.counters
        values = {
            "frames": c.frames,
            "rejected": c.rejected,
            "published": self._published,
            "size_changes": c.size_changes,
            "tracks_started": c.tracks_started,
            "tracks_dropped": c.tracks_dropped,
            "window_frames": c.window_frames,
            "last_processing_ms": f"{self._last_ms:.2f}",
            "track_id": self._last_track[0],
            "track_age": self._last_track[1],
            **{f"rejected: {k}": v for k, v in c.reasons.items()},
            **self.counters,
            **self.stage_times.summary(),
        }
        faults = {"rejected frames": c.rejected + self.counters["callback_errors"]}
        level, cause, health = assess_health(self, self.health, faults)
        values |= health
        values["unknown_parameters"] = ",".join(self.unknown_parameters) or "none"
        self._diagnostics.publish(
            diagnostic_array(self, "detector", level, cause or "running", values)
        )


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros feature_detector``)."""
    sys.exit(spin_node(FeatureDetectorNode, args))


if __name__ == "__main__":
    main()

"""``sphere_projector``: pixel feature + CameraInfo + attitude → de-rotated spherical feature.

Subscribes ``detection`` (geometry_msgs/PointStamped, x = u, y = v px), ``camera_info``
(sensor_msgs/CameraInfo) and ``imu`` (sensor_msgs/Imu; only the orientation is used).
Publishes ``feature`` (geometry_msgs/Vector3Stamped): the unit line of sight in
``base_stabilized`` (FLU with roll and pitch removed), stamped with the detection's stamp.
The pixel is back-projected exactly through the intrinsics and distortion, rotated by the
camera mount (parameters) into the body, and de-rotated by the roll and pitch nearest in
time to the image (within ``attitude_tolerance_s``).

A rig of several cameras (one detector each): ``cameras`` names them; camera ``c`` is read
from ``c/detection`` and ``c/camera_info``, mounted as given by its three numbers in
``rig_mounts``, and its features go to ``feature`` (all cameras: what the avoider reads) and
``c/feature`` (tagged by topic). ``cameras: ['']`` is the one camera of the node's own
topics, mounted by ``mount.*``.
"""

from __future__ import annotations

import functools
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from sensor_msgs.msg import CameraInfo, Imu

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.derotation import AttitudeHistory, pixel_to_level_features
from spherical_vpc_ros.core.errors import ConfigError, GeometryError
from spherical_vpc_ros.core.health import HealthMonitor
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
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
    camera_from_info,
    feature_to_msg,
    roll_pitch_from_imu,
    stamp_to_seconds,
)
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters, install_validator

PI = math.pi
SPECS = [
    ParamSpec(
        "mount.azimuth",
        0.0,
        "optical axis azimuth in the body x–y plane, from forward towards the right wing "
        "(0: looking ahead; the paper's camera: 3π/4)",
        "rad",
        -PI,
        PI,
    ),
    ParamSpec(
        "mount.elevation", 0.0, "optical axis above the body x–y plane", "rad", -PI / 2, PI / 2
    ),
    ParamSpec("mount.roll", 0.0, "image rotation about the optical axis", "rad", -PI, PI),
    ParamSpec(
        "attitude_tolerance_s", 0.05, "largest |t_image − t_attitude| accepted", "s", 0.0, 5.0
    ),
    ParamSpec("frame_id", "base_stabilized", "frame of the published feature"),
    ParamSpec(
        "cameras",
        [""],
        "names of the rig's cameras (topics c/detection, c/camera_info, c/feature); "
        "[''] = one camera on detection, camera_info, mounted by mount.*",
        read_only=True,
    ),
    ParamSpec(
        "rig_mounts",
        (0.0, 0.0, 0.0),
        "azimuth, elevation, roll of each named camera's mount, 3 numbers a camera (as mount.*)",
        "rad",
    ),
    ParamSpec("expected_imu_hz", 20.0, "IMU rate below half of this is degraded", "Hz", 0.0, 1e4),
    ParamSpec(
        "health_window_s", 5.0, "rejections this recent make the node degraded", "s", 0.1, 600.0
    ),
]


def calibration_key(msg: CameraInfo) -> tuple[Any, ...]:
    """The fields of a CameraInfo that :func:`camera_from_info` reads."""
    return (msg.width, msg.height, msg.distortion_model, tuple(msg.k), tuple(msg.d))


class CameraInput:
    """One camera of the rig: its mount, its last good calibration and its feature topic."""

    def __init__(self, name: str, mount: Any) -> None:
        self.name = name
        self.mount = mount
        self.info: CameraInfo | None = None
        self.info_key: tuple[Any, ...] | None = None  # what ``camera`` was built from
        self.camera: CameraModel | None = None
        self.publisher: Any = None  # c/feature for a named camera

    def topic(self, base: str) -> str:
        """The camera's own topic ``base`` (``c/base``, or ``base`` for the unnamed one)."""
        return f"{self.name}/{base}" if self.name else base


class SphereProjectorNode(NodeWithoutPublisherEvents):
    """Thin adapter around the camera model and de-rotation of the core."""

    def __init__(self) -> None:
        super().__init__("sphere_projector")
        self._values: dict[str, Any] = declare_parameters(self, SPECS)
        reason = _validate(self._values)
        if reason is not None:
            raise ConfigError(f"sphere_projector: {reason}")
        install_validator(self, SPECS, _validate, self._apply)
        self._inputs = [CameraInput(name, None) for name in self._values["cameras"]]
        self._set_mounts(self._values)
        self._attitude = AttitudeHistory()
        self.counters = {
            "detections": 0,
            "published": 0,
            "no_camera_info": 0,
            "no_attitude": 0,
            "stale_attitude": 0,
            "invalid": 0,
            "imu_rejected": 0,
            "camera_info_rejected": 0,
        }
        self._feature = self.create_publisher(Vector3Stamped, "feature", COMMAND_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        for camera in self._inputs:
            if camera.name:
                camera.publisher = self.create_publisher(
                    Vector3Stamped, camera.topic("feature"), COMMAND_QOS
                )
            self.create_subscription(
                PointStamped,
                camera.topic("detection"),
                guarded(self, functools.partial(self._on_detection, camera), self.counters),
                COMMAND_QOS,
            )
            self.create_subscription(
                CameraInfo,
                camera.topic("camera_info"),
                guarded(self, functools.partial(self._on_info, camera), self.counters),
                SENSOR_QOS,
            )
        self.create_subscription(
            Imu, "imu", guarded(self, self._on_imu, self.counters), SENSOR_QOS
        )
        self.health = HealthMonitor()
        self.health.add_input("imu", float(self._values["expected_imu_hz"]))
        self.health.add_input("detection", 0.0)  # no object, no detection: never judged
        self.health.add_event("rejected inputs", window_s=float(self._values["health_window_s"]))
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self.unknown_parameters = unknown_parameters(self)
        names = ", ".join(c.name or "(unnamed)" for c in self._inputs)
        log_startup(self, f"{len(self._inputs)} camera(s): {names}")

    def _set_mounts(self, values: dict[str, Any]) -> None:
        for camera, mount in zip(self._inputs, _mounts(values), strict=True):
            camera.mount = mount
            camera.camera = None  # rebuilt with the new mount on the next detection

    def _apply(self, values: dict[str, Any]) -> None:
        self._values = values
        self._set_mounts(values)

    def _on_info(self, source: CameraInput, msg: CameraInfo) -> None:
        key = calibration_key(msg)
        if key == source.info_key:  # the calibration in use, again (a driver sends it
            source.info = msg  # with every frame): building it costs ≈ 0.4 ms a frame
            return
        try:  # build now: an implausible calibration never replaces a good one
            camera = camera_from_info(msg, source.mount)
        except GeometryError as error:
            self.counters["camera_info_rejected"] += 1
            self.get_logger().warning(f"camera_info rejected: {error}", throttle_duration_sec=5.0)
            return
        source.info, source.info_key, source.camera = msg, key, camera

    def _on_imu(self, msg: Imu) -> None:
        now = clock_seconds(self)
        if now is not None:
            self.health.received("imu", now)
        try:
            roll, pitch = roll_pitch_from_imu(msg)
        except GeometryError:
            self.counters["imu_rejected"] += 1
            return
        self._attitude.add(stamp_to_seconds(msg.header.stamp), roll, pitch)

    def _on_detection(self, source: CameraInput, msg: PointStamped) -> None:
        self.counters["detections"] += 1
        now = clock_seconds(self)
        if now is not None:
            self.health.received("detection", now)
        if source.info is None:
            self.counters["no_camera_info"] += 1
            return
        t = stamp_to_seconds(msg.header.stamp)
        attitude = self._attitude.nearest(t)
        if attitude is None:
            self.counters["no_attitude"] += 1
            return
        if abs(attitude[0] - t) > self._values["attitude_tolerance_s"]:
            self.counters["stale_attitude"] += 1
            return
        try:
            if source.camera is None:
                source.camera = camera_from_info(source.info, source.mount)
            sigma, gamma = pixel_to_level_features(
                source.camera, [[msg.point.x, msg.point.y]], attitude[1], attitude[2]
            )[0]
        except GeometryError as error:
            self.counters["invalid"] += 1
            self.get_logger().warning(f"detection rejected: {error}", throttle_duration_sec=1.0)
            return
        out = feature_to_msg(
            FeatureMeasurement(t, float(sigma), float(gamma), source.name),
            str(self._values["frame_id"]),
        )
        out.header.stamp = msg.header.stamp  # keep the image's exact stamp
        self._feature.publish(out)
        if source.publisher is not None:
            source.publisher.publish(out)
        self.counters["published"] += 1

    def _publish_diagnostics(self) -> None:
        bad = sum(v for k, v in self.counters.items() if k not in ("detections", "published"))
        level, cause, health = assess_health(self, self.health, {"rejected inputs": bad})
        values = {**self.counters, **health}
        values["unknown_parameters"] = ",".join(self.unknown_parameters) or "none"
        self._diagnostics.publish(
            diagnostic_array(self, "projector", level, cause or "running", values)
        )


def _mounts(values: dict[str, Any]) -> list[Any]:
    """The mount rotation of each camera of the rig, in ``cameras`` order."""
    names = list(values["cameras"])
    if names == [""]:
        return [
            mount_rotation(
                values["mount.azimuth"], values["mount.elevation"], values["mount.roll"]
            )
        ]
    flat = list(values["rig_mounts"])
    return [mount_rotation(*flat[3 * i : 3 * i + 3]) for i in range(len(names))]


def _validate(values: dict[str, Any]) -> str | None:
    """Refuse a rig whose names or mounts do not fit (why, for the person setting them)."""
    names = list(values["cameras"])
    if names == [""]:
        return None
    if not names or any(not n or "/" in n.strip("/") or n != n.strip() for n in names):
        return f"cameras = {names}: non-empty names (single topic namespaces), or ['']"
    if len(set(names)) != len(names):
        return f"cameras = {names}: names must differ"
    flat = list(values["rig_mounts"])
    if len(flat) != 3 * len(names) or not all(math.isfinite(v) for v in flat):
        return f"rig_mounts needs 3 finite numbers per camera ({3 * len(names)}), got {flat}"
    return None


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros sphere_projector``)."""
    sys.exit(spin_node(SphereProjectorNode, args))


if __name__ == "__main__":
    main()

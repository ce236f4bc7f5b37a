"""``sphere_projector``: pixel feature + CameraInfo + attitude → de-rotated spherical feature.

Subscribes ``detection`` (geometry_msgs/PointStamped, x = u, y = v px), ``camera_info``
(sensor_msgs/CameraInfo) and ``imu`` (sensor_msgs/Imu; only the orientation is used).
Publishes ``feature`` (geometry_msgs/Vector3Stamped): the unit line of sight in
``base_stabilized`` (FLU with roll and pitch removed), stamped with the detection's stamp.
The pixel is back-projected exactly through the intrinsics and distortion, rotated by the
camera mount (parameters) into the body, and de-rotated by the roll and pitch nearest in
time to the image (within ``attitude_tolerance_s``).
"""

from __future__ import annotations

import bisect
import math
import sys
from collections import deque
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Imu

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.derotation import pixel_to_level_features
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    SENSOR_QOS,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    spin_node,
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
        3 * PI / 4,
        "optical axis azimuth in the body x–y plane, from forward towards the right wing",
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
]


class SphereProjectorNode(Node):
    """Thin adapter around the camera model and de-rotation of the core."""

    def __init__(self) -> None:
        super().__init__("sphere_projector")
        self._values: dict[str, Any] = declare_parameters(self, SPECS)
        install_validator(self, SPECS, lambda _v: None, self._apply)
        self._mount = self._mount_from(self._values)
        self._info: CameraInfo | None = None
        self._camera: CameraModel | None = None
        self._attitude: deque[tuple[float, float, float]] = deque(maxlen=400)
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
        self.create_subscription(
            PointStamped,
            "detection",
            guarded(self, self._on_detection, self.counters),
            COMMAND_QOS,
        )
        self.create_subscription(
            CameraInfo, "camera_info", guarded(self, self._on_info, self.counters), SENSOR_QOS
        )
        self.create_subscription(
            Imu, "imu", guarded(self, self._on_imu, self.counters), SENSOR_QOS
        )
        diagnostics_timer(self, self._publish_diagnostics, self.counters)

    @staticmethod
    def _mount_from(values: dict[str, Any]):
        return mount_rotation(
            values["mount.azimuth"], values["mount.elevation"], values["mount.roll"]
        )

    def _apply(self, values: dict[str, Any]) -> None:
        self._values = values
        self._mount = self._mount_from(values)
        self._camera = None  # rebuilt with the new mount on the next detection

    def _on_info(self, msg: CameraInfo) -> None:
        try:  # build now: an implausible calibration never replaces a good one
            camera = camera_from_info(msg, self._mount)
        except GeometryError as error:
            self.counters["camera_info_rejected"] += 1
            self.get_logger().warning(f"camera_info rejected: {error}", throttle_duration_sec=5.0)
            return
        self._info, self._camera = msg, camera

    def _on_imu(self, msg: Imu) -> None:
        try:
            roll, pitch = roll_pitch_from_imu(msg)
        except GeometryError:
            self.counters["imu_rejected"] += 1
            return
        t = stamp_to_seconds(msg.header.stamp)
        if self._attitude and t <= self._attitude[-1][0]:
            self._attitude.clear()  # time went backwards (bag restart): start over
        self._attitude.append((t, roll, pitch))

    def _nearest_attitude(self, t: float) -> tuple[float, float, float] | None:
        if not self._attitude:
            return None
        times = [a[0] for a in self._attitude]
        i = bisect.bisect_left(times, t)
        candidates = [self._attitude[j] for j in (i - 1, i) if 0 <= j < len(times)]
        return min(candidates, key=lambda a: abs(a[0] - t))

    def _on_detection(self, msg: PointStamped) -> None:
        self.counters["detections"] += 1
        if self._info is None:
            self.counters["no_camera_info"] += 1
            return
        t = stamp_to_seconds(msg.header.stamp)
        attitude = self._nearest_attitude(t)
        if attitude is None:
            self.counters["no_attitude"] += 1
            return
        if abs(attitude[0] - t) > self._values["attitude_tolerance_s"]:
            self.counters["stale_attitude"] += 1
            return
        try:
            if self._camera is None:
                self._camera = camera_from_info(self._info, self._mount)
            sigma, gamma = pixel_to_level_features(
                self._camera, [[msg.point.x, msg.point.y]], attitude[1], attitude[2]
            )[0]
        except GeometryError as error:
            self.counters["invalid"] += 1
            self.get_logger().warning(f"detection rejected: {error}", throttle_duration_sec=1.0)
            return
        out = feature_to_msg(
            FeatureMeasurement(t, float(sigma), float(gamma)), str(self._values["frame_id"])
        )
        out.header.stamp = msg.header.stamp  # keep the image's exact stamp
        self._feature.publish(out)
        self.counters["published"] += 1

    def _publish_diagnostics(self) -> None:
        bad = sum(v for k, v in self.counters.items() if k not in ("detections", "published"))
        level = DiagnosticStatus.OK if bad == 0 else DiagnosticStatus.WARN
        self._diagnostics.publish(
            diagnostic_array(self, "projector", level, "running", dict(self.counters))
        )


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros sphere_projector``)."""
    sys.exit(spin_node(SphereProjectorNode, args))


if __name__ == "__main__":
    main()

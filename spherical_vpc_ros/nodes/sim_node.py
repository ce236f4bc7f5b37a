"""``svpc_sim_node``: the simulated aircraft, object and sensors of a scenario, on ROS topics.

It owns time: it publishes ``/clock`` (run it with ``use_sim_time: false``, every other
node with ``true``) and steps the world at the mocap rate, paced at ``real_time_factor`` ×
wall time. The aircraft and object are held still (and no mocap is published) until the
graph is up — some node subscribes to ``mocap/pose`` and some node publishes
``autopilot/command`` — and ``startup_delay_s`` more has passed (processes finish
importing and loading), so that the estimator starts on a moving aircraft, as in the
ROS-free simulator; scenario time starts then.

Subscribes ``autopilot/command`` (sensor_msgs/JointState û) and ``vpc/mode``
(std_msgs/String, to end the run after RESUME). Publishes ``mocap/pose``
(geometry_msgs/PoseStamped, ENU, mocap rate), ``imu`` (sensor_msgs/Imu orientation, mocap
rate), ``camera/image`` (sensor_msgs/Image mono8 from the synthetic sky renderer) and
``camera/camera_info`` at the camera rate, ``sim/virtual_feature``
(geometry_msgs/Vector3Stamped, the paper's virtual point, de-rotated, with noise and delay),
``sim/object`` (geometry_msgs/PointStamped, ENU truth), ``sim/range`` (std_msgs/Float64:
the true range to the object, m, for plots), ``sim/markers``
(visualization_msgs/MarkerArray: the object and its safety sphere, known only here),
``sim/truth`` (nav_msgs/Odometry) and ``sim/done`` (std_msgs/Bool, latched) when the
scenario is over.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState
from std_msgs.msg import Bool, Float64, String
from visualization_msgs.msg import MarkerArray

from spherical_vpc_ros.core.frames import ned_to_enu
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.nodes import markers
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    LATCHED_QOS,
    SENSOR_PUB_QOS,
    NodeWithoutPublisherEvents,
    log_startup,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.conversions import (
    array_to_image,
    camera_info_from_model,
    command_from_joint_state,
    feature_to_msg,
    imu_from_attitude,
    mocap_to_pose,
    seconds_to_stamp,
    state_to_odometry,
)
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters
from spherical_vpc_ros.sim.plant import PlantCommand
from spherical_vpc_ros.sim.report import default_scenario_dir
from spherical_vpc_ros.sim.scenario import load_scenario
from spherical_vpc_ros.sim.sensors import body_bearing, camera_from_spec
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, target_from_range

SPECS = [
    ParamSpec("scenario", "fig5", "scenario name (in config/scenarios) or path to a YAML"),
    ParamSpec("real_time_factor", 1.0, "simulated seconds per wall second", "", 0.05, 20.0),
    ParamSpec("publish_images", True, "render and publish camera images"),
    ParamSpec("command_timeout_s", 0.3, "older commands are replaced by hover", "s", 0.01, 10.0),
    ParamSpec("frame_id", "odom", "world frame (ENU)"),
    ParamSpec(
        "startup_delay_s",
        2.0,
        "once the graph is up, wait this long (sim time, world "
        "frozen) so every process has finished starting",
        "s",
        0.0,
        60.0,
    ),
    ParamSpec(
        "min_mocap_subscribers",
        1,
        "start flying once this many nodes subscribe to "
        "mocap/pose (the estimator, plus the recorder when recording)",
        "",
        0,
        100,
    ),
]
CAMERA_FRAME = "camera_optical_frame"


def resolve_scenario(name: str) -> Path:
    """A scenario name or path → its file."""
    path = Path(name)
    return path if path.suffix in (".yaml", ".yml") else default_scenario_dir() / f"{name}.yaml"


class SimNode(NodeWithoutPublisherEvents):
    """Thin adapter around :class:`spherical_vpc_ros.sim.world.World`."""

    def __init__(self) -> None:
        super().__init__("sim")
        from spherical_vpc_ros.sim.world import World

        self._values = declare_parameters(self, SPECS)
        self.scenario = load_scenario(resolve_scenario(str(self._values["scenario"])))
        self.world = World(self.scenario)
        spec = self.scenario.sensor.rig[0]  # (one rendered camera: the rig's first)
        self.camera = camera_from_spec(spec)
        # No terrain band: the renderer's background is fixed in the image, so a horizon
        # would not move with the aircraft's attitude (static clutter the detector would
        # rightly confirm). Sky gradient, clouds, vignetting and noise remain.
        self.sky = SkyRenderer(
            SkySettings(width=spec.width, height=spec.height, horizon_fraction=None),
            seed=self.scenario.seed,
        )
        self._command: tuple[float, PlantCommand] | None = None
        self._ready_at: float | None = None  # clock when the graph was first seen up
        self._started_at: float | None = None  # clock when the world started moving
        self._resume_at: float | None = None
        self._clock_s = 0.0
        self._ticks = 0
        self._frame = 0
        self._done = False
        self._camera_every = max(
            1, round(self.scenario.mocap.rate_hz / self.scenario.sensor.rate_hz)
        )
        self._pubs = {
            "clock": self.create_publisher(Clock, "/clock", COMMAND_QOS),
            "pose": self.create_publisher(PoseStamped, "mocap/pose", SENSOR_PUB_QOS),
            "imu": self.create_publisher(Imu, "imu", SENSOR_PUB_QOS),
            "image": self.create_publisher(Image, "camera/image", SENSOR_PUB_QOS),
            "info": self.create_publisher(CameraInfo, "camera/camera_info", SENSOR_PUB_QOS),
            "feature": self.create_publisher(Vector3Stamped, "sim/virtual_feature", COMMAND_QOS),
            "object": self.create_publisher(PointStamped, "sim/object", COMMAND_QOS),
            "range": self.create_publisher(Float64, "sim/range", COMMAND_QOS),
            "markers": self.create_publisher(MarkerArray, "sim/markers", COMMAND_QOS),
            "truth": self.create_publisher(Odometry, "sim/truth", COMMAND_QOS),
            "done": self.create_publisher(Bool, "sim/done", LATCHED_QOS),
        }
        self.create_subscription(JointState, "autopilot/command", self._on_command, COMMAND_QOS)
        self.create_subscription(String, "vpc/mode", self._on_mode, LATCHED_QOS)
        period = self.world.tick_s / float(self._values["real_time_factor"])
        self.create_timer(period, self._on_tick)
        unknown_parameters(self)
        log_startup(self, f"scenario {self.scenario.name}: {self.scenario.description}")

    def _on_command(self, msg: JointState) -> None:
        try:
            thrust, yaw_rate, pitch, roll = command_from_joint_state(msg)
        except ValueError as error:
            self.get_logger().warning(f"command rejected: {error}", throttle_duration_sec=1.0)
            return
        self._command = (self._clock_s, PlantCommand(thrust, yaw_rate, pitch, roll))

    def _on_mode(self, msg: String) -> None:
        if msg.data == "resume" and self._resume_at is None:
            self._resume_at = self._clock_s

    def _graph_ready(self) -> bool:
        return (
            self.count_subscribers("mocap/pose") >= self._values["min_mocap_subscribers"]
            and self.count_publishers("autopilot/command") > 0
        )

    def _on_tick(self) -> None:
        tick = self.world.tick_s
        if self._started_at is None and self._graph_ready():
            if self._ready_at is None:
                self._ready_at = self._clock_s
                self.get_logger().info(f"graph up at t = {self._clock_s:.2f} s")
            if self._clock_s - self._ready_at >= self._values["startup_delay_s"]:
                self._started_at = self._clock_s
                self.get_logger().info(f"flying from t = {self._clock_s:.2f} s")
        flying = self._started_at is not None and not self._done
        if flying:
            command = self.world.hover
            if (
                self._command is not None
                and self._clock_s - self._command[0] <= self._values["command_timeout_s"]
            ):
                command = self._command[1]
            self.world.advance(command, tick)
        self._clock_s += tick
        self._ticks += 1
        stamp = seconds_to_stamp(self._clock_s)
        self._pubs["clock"].publish(Clock(clock=stamp))
        if self._started_at is not None:
            self._publish_sensors(stamp)
        self._check_done()

    def _publish_sensors(self, stamp: TimeMsg) -> None:
        truth, frame = self.world.truth, str(self._values["frame_id"])
        sample = self.world.sample_mocap()
        pose = mocap_to_pose(
            self._clock_s, sample.position_ned, sample.roll, sample.pitch, sample.yaw, frame
        )
        self._pubs["pose"].publish(pose)
        self._pubs["imu"].publish(
            imu_from_attitude(truth.roll, truth.pitch, truth.yaw, stamp, "base_link")
        )
        level = truth.level_velocity()
        self._pubs["truth"].publish(
            state_to_odometry(
                AircraftState(
                    self._clock_s,
                    truth.position.copy(),
                    truth.yaw,
                    truth.roll,
                    truth.pitch,
                    float(level[0]),
                    float(level[1]),
                    float(level[2]),
                    truth.yaw_rate,
                ),
                frame_id=frame,
                child_frame_id="base_stabilized",
            )
        )
        if self._ticks % self._camera_every:
            return
        obj = PointStamped()
        obj.header.stamp, obj.header.frame_id = stamp, frame
        obj.point.x, obj.point.y, obj.point.z = (
            float(v) for v in ned_to_enu(self.world.object_position())
        )
        self._pubs["object"].publish(obj)
        distance = np.linalg.norm(self.world.object_position() - truth.position)
        self._pubs["range"].publish(Float64(data=float(distance)))
        self._pubs["markers"].publish(self._object_markers(stamp, frame))
        if self._started_at is not None:
            self.world.capture_feature(sample.roll, sample.pitch)
            feature = self.world.ready_feature()
            if feature is not None:
                msg = feature_to_msg(feature, "base_stabilized")
                msg.header.stamp = seconds_to_stamp(
                    self._clock_s - (self.world.time_s - feature.time_s)
                )
                self._pubs["feature"].publish(msg)
        if self._values["publish_images"]:
            self._publish_image(stamp)

    def _object_markers(self, stamp: TimeMsg, frame: str) -> MarkerArray:
        center, o = self.world.object_position(), self.scenario.object
        lifetime = 2.0 / self.scenario.sensor.rate_hz
        return MarkerArray(
            markers=[
                markers.sphere(
                    "safety_sphere",
                    center,
                    2.0 * o.safety_radius_m,
                    stamp,
                    frame,
                    markers.SAFETY_RGBA,
                    lifetime,
                ),
                markers.sphere(
                    "object",
                    center,
                    max(o.size_m, 0.05),  # drawn at least 5 cm wide so that it shows
                    stamp,
                    frame,
                    markers.OBJECT_RGBA,
                    lifetime,
                ),
            ]
        )

    def _publish_image(self, stamp: TimeMsg) -> None:
        truth = self.world.truth
        o = self.scenario.object
        target = target_from_range(
            self.camera,
            body_bearing(truth, self.world.object_position()),
            self.world.range_m(),
            size_m=o.size_m,
            contrast=o.contrast,
            visibility_m=o.visibility_m,
        )
        image = self.sky.render(self._frame, [target] if target is not None else [])
        self._frame += 1
        self._pubs["image"].publish(array_to_image(image, "mono8", stamp, CAMERA_FRAME))
        self._pubs["info"].publish(camera_info_from_model(self.camera, stamp, CAMERA_FRAME))

    def _check_done(self) -> None:
        if self._done or self._started_at is None:
            return
        t = self.world.time_s
        after = self.scenario.stop_after_resume_s
        if t >= self.scenario.duration_s or (
            self._resume_at is not None
            and after is not None
            and self._clock_s - self._resume_at >= after
        ):
            self._done = True
            self._pubs["done"].publish(Bool(data=True))
            self.get_logger().info(
                f"scenario over at t = {t:.2f} s (range now {self.world.range_m():.2f} m)"
            )


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros svpc_sim_node``)."""
    sys.exit(spin_node(SimNode, args))


if __name__ == "__main__":
    main()

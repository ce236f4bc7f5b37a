"""Whole-pipeline replay of a bag's raw inputs, without DDS.

``python -m spherical_vpc_ros.bag.replay pipeline BAG --out OUT [--remap NAME:=TOPIC …]
[--params FILE …]``

Runs the five nodes' cores — detector → projector → estimator → avoider → lateral
controller — over the bag's camera images, CameraInfo, IMU and pose (``PoseStamped``, or
``Odometry`` with ``odometry:=TOPIC``), in log-time order, deterministically and as fast as
the cores go. Input names are the nodes' (``image``, ``camera_info``, ``imu``,
``mocap/pose``, ``odometry``); a bag recorded on an aircraft maps them with remaps, e.g.
``image:=/cam0/image_raw mocap/pose:=/mavros/local_position/pose imu:=/mavros/imu/data``.
No simulator topic and no ``/clock`` is needed: time is the bag's log time.

Each stage's output goes to the MCAP bag OUT on the graph's topic names (``/camera/detection``,
``/camera/feature``, ``/state``, ``/vpc/setpoint``, ``/vpc/thrust``, ``/vpc/mode``,
``/autopilot/command``). Where the input bag recorded those outputs too, each stage is diffed
against them, matched by header stamp: detections in px, features in degrees of arc, states
(position m, yaw deg), commands (yaw rate rad/s).

Parameters: the package's node parameter files, then ``--params`` files (any node sections);
the avoider's settings are the ones the bag recorded on ``vpc/provenance_inputs`` if it did.
Differences from the live graph, by design: every stage answers at once (no DDS latency);
the avoider steps every Ts of log time from the first message; the lateral controller uses
the thrust of the same step (live, the one before may still be in flight).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spherical_vpc_ros.bag.reader import messages, topic_counts
from spherical_vpc_ros.bag.typestore import jazzy_typestore
from spherical_vpc_ros.bag.writer import BagWriter
from spherical_vpc_ros.core.autopilot import BodyVelocity, body_flu
from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.derotation import AttitudeHistory, pixel_to_level_features
from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector
from spherical_vpc_ros.core.errors import ConfigError, GeometryError
from spherical_vpc_ros.core.estimation import EstimatorSettings, MocapEstimator
from spherical_vpc_ros.core.frames import enu_quaternion_from_euler_ned, frd_to_flu, ned_to_enu
from spherical_vpc_ros.core.lqri import LateralController, LqriSettings, autopilot_command
from spherical_vpc_ros.core.message_fields import (
    camera_from_info,
    feature_from_vector,
    image_to_array,
    odometry_to_mocap,
    pose_to_mocap,
    roll_pitch_from_imu,
    stamp_nanoseconds,
    stamp_seconds,
)
from spherical_vpc_ros.core.parameter_values import dataclass_from_values, flatten
from spherical_vpc_ros.core.sphere import features_to_bearing
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.vehicle import hover_thrust_n
from spherical_vpc_ros.core.vpc.avoider import VpcAvoider
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.sim.report import default_scenario_dir

#: The nodes' input names → (default topic, message type).
INPUTS: dict[str, tuple[str | None, str]] = {
    "image": ("/camera/image", "sensor_msgs/msg/Image"),
    "camera_info": ("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
    "imu": ("/imu", "sensor_msgs/msg/Imu"),
    "mocap/pose": ("/mocap/pose", "geometry_msgs/msg/PoseStamped"),
    "odometry": (None, "nav_msgs/msg/Odometry"),
}
#: Stage outputs: topic and type, as in the graph.
OUTPUTS = {
    "detection": ("/camera/detection", "geometry_msgs/msg/PointStamped"),
    "feature": ("/camera/feature", "geometry_msgs/msg/Vector3Stamped"),
    "state": ("/state", "nav_msgs/msg/Odometry"),
    "setpoint": ("/vpc/setpoint", "geometry_msgs/msg/TwistStamped"),
    "thrust": ("/vpc/thrust", "geometry_msgs/msg/WrenchStamped"),
    "mode": ("/vpc/mode", "std_msgs/msg/String"),
    "command": ("/autopilot/command", "sensor_msgs/msg/JointState"),
}
NODE_FILES = (
    "feature_detector",
    "sphere_projector",
    "state_estimator",
    "vpc_avoider",
    "lateral_controller",
)
VPC_SECTIONS = ("model", "cost", "bounds", "solver", "avoidance")
SETPOINT_MATCH_NS = 20_000_000  # half a control period


# ---------------------------------------------------------------- parameters
def node_parameters(files: list[Path], *, defaults: bool = True) -> dict[str, dict[str, Any]]:
    """node → flat parameter values: the package's files (``defaults``), then ``files``."""
    config = default_scenario_dir().parent
    values: dict[str, dict[str, Any]] = {node: {} for node in NODE_FILES}
    package = [config / f"{node}.yaml" for node in NODE_FILES] if defaults else []
    for path in package + list(files):
        data = yaml.safe_load(Path(path).read_text()) or {}
        for node, section in data.items():
            if node in values and isinstance(section, dict):
                values[node].update(flatten(section.get("ros__parameters") or {}))
    return values


def _nested_vpc(values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    nested: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        section, _, name = key.partition(".")
        if section in VPC_SECTIONS and name:
            nested.setdefault(section, {})[name] = value
    return nested


def _vpc_settings(
    package: dict[str, Any], given: dict[str, Any], recorded: dict[str, Any] | None
) -> VpcSettings:
    """The bag's recorded avoider settings (else the package's), with ``given`` on top."""
    nested = {k: dict(v) for k, v in (recorded or _nested_vpc(package)).items()}
    for section, values in _nested_vpc(given).items():
        nested.setdefault(section, {}).update(values)
    return VpcSettings.from_dict(nested)


def _recorded_vpc_settings(bag: Path) -> dict[str, Any] | None:
    topics = [t for t in topic_counts(bag) if t.endswith("vpc/provenance_inputs")]
    if len(topics) != 1:
        return None
    record = None
    for _, _, msg in messages(bag, topics):
        record = yaml.safe_load(msg.data)
        break  # the settings the run started with
    return None if record is None else record.get("settings")


# ---------------------------------------------------------------- output messages
class _Out:
    """Builds and writes output messages with the Jazzy type store."""

    def __init__(self, path: Path) -> None:
        self.writer = BagWriter(path)
        self.types = jazzy_typestore()
        for topic, msgtype in OUTPUTS.values():
            self.writer.add_topic(topic, msgtype)

    def _msg(self, msgtype: str, **fields: Any) -> Any:
        return self.types.types[msgtype](**fields)

    def header(self, t_ns: int, frame_id: str) -> Any:
        stamp = self._msg("builtin_interfaces/msg/Time", sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        return self._msg("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def vector3(self, x: float, y: float, z: float) -> Any:
        return self._msg("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))

    def write(self, key: str, log_ns: int, msg: Any) -> None:
        topic, msgtype = OUTPUTS[key]
        self.writer.write(topic, log_ns, bytes(self.types.serialize_cdr(msg, msgtype)))

    def detection(self, log_ns: int, stamp_ns: int, frame: str, u: float, v: float, s: float):
        point = self._msg("geometry_msgs/msg/Point", x=float(u), y=float(v), z=float(s))
        msg = self._msg(
            "geometry_msgs/msg/PointStamped", header=self.header(stamp_ns, frame), point=point
        )
        self.write("detection", log_ns, msg)

    def feature(self, log_ns: int, stamp_ns: int, feature: FeatureMeasurement) -> None:
        x, y, z = frd_to_flu(features_to_bearing([feature.sigma, feature.gamma]))
        msg = self._msg(
            "geometry_msgs/msg/Vector3Stamped",
            header=self.header(stamp_ns, "base_stabilized"),
            vector=self.vector3(x, y, z),
        )
        self.write("feature", log_ns, msg)

    def state(self, log_ns: int, state: AircraftState) -> None:
        x, y, z = ned_to_enu(state.position_ned)
        qx, qy, qz, qw = enu_quaternion_from_euler_ned(state.roll, state.pitch, state.yaw)
        pose = self._msg(
            "geometry_msgs/msg/Pose",
            position=self._msg("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z)),
            orientation=self._msg(
                "geometry_msgs/msg/Quaternion", x=float(qx), y=float(qy), z=float(qz), w=float(qw)
            ),
        )
        vx, vy, vz = frd_to_flu([state.v_forward, state.v_lateral, state.v_down])
        twist = self._msg(
            "geometry_msgs/msg/Twist",
            linear=self.vector3(vx, vy, vz),
            angular=self.vector3(0.0, 0.0, -state.yaw_rate),
        )
        msg = self._msg(
            "nav_msgs/msg/Odometry",
            header=self.header(round(state.time_s * 1e9), "odom"),
            child_frame_id="base_stabilized",
            pose=self._msg(
                "geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=np.zeros(36)
            ),
            twist=self._msg(
                "geometry_msgs/msg/TwistWithCovariance", twist=twist, covariance=np.zeros(36)
            ),
        )
        self.write("state", log_ns, msg)

    def commands(
        self, log_ns: int, t_ns: int, setpoint: tuple[float, ...], thrust: float, mode: str | None
    ) -> None:
        x, y, z, yaw_rate_up = body_flu(BodyVelocity(*setpoint))  # (f, r, d, ω FRD) → FLU
        twist = self._msg(
            "geometry_msgs/msg/Twist",
            linear=self.vector3(x, y, z),
            angular=self.vector3(0.0, 0.0, yaw_rate_up),
        )
        self.write(
            "setpoint",
            log_ns,
            self._msg(
                "geometry_msgs/msg/TwistStamped",
                header=self.header(t_ns, "base_stabilized"),
                twist=twist,
            ),
        )
        wrench = self._msg(
            "geometry_msgs/msg/Wrench",
            force=self.vector3(0.0, 0.0, thrust),
            torque=self.vector3(0.0, 0.0, 0.0),
        )
        self.write(
            "thrust",
            log_ns,
            self._msg(
                "geometry_msgs/msg/WrenchStamped",
                header=self.header(t_ns, "base_link"),
                wrench=wrench,
            ),
        )
        if mode is not None:
            self.write("mode", log_ns, self._msg("std_msgs/msg/String", data=mode))

    def autopilot(self, log_ns: int, t_ns: int, values: tuple[float, float, float, float]):
        msg = self._msg(
            "sensor_msgs/msg/JointState",
            header=self.header(t_ns, "base_link"),
            name=["thrust_n", "yaw_rate_radps", "pitch_rad", "roll_rad"],
            position=np.array(values, dtype=np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        self.write("command", log_ns, msg)

    def close(self) -> None:
        self.writer.close()


# ---------------------------------------------------------------- the pipeline
@dataclass
class PipelineResult:
    """Counts per stage and, where the bag recorded a stage's output, the diff to it."""

    counts: dict[str, int] = field(default_factory=dict)
    diffs: dict[str, dict[str, float]] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)


def _resolve_inputs(bag: Path, remaps: dict[str, str]) -> dict[str, str]:
    unknown = set(remaps) - set(INPUTS)
    if unknown:
        raise ConfigError(f"unknown input names {sorted(unknown)}; the nodes' are {list(INPUTS)}")
    present = topic_counts(bag)
    wanted = [name for name in INPUTS if name != "odometry"]
    if "odometry" in remaps:  # an Odometry source instead of the mocap pose
        wanted = [*wanted[:-1], "odometry"]
    resolved = {}
    for name in wanted:
        default, msgtype = INPUTS[name]
        topic = remaps.get(name, default)
        if topic not in present:
            candidates = [t for t, (kind, _) in present.items() if kind == msgtype]
            raise ConfigError(
                f"the bag has no {topic} for {name}; map it with --remap {name}:=TOPIC "
                f"(topics of type {msgtype} here: {candidates or 'none'})"
            )
        if present[topic][0] != msgtype:
            raise ConfigError(f"{name}:={topic} is a {present[topic][0]}, not a {msgtype}")
        resolved[name] = topic
    return resolved


def replay_pipeline(
    bag: Path, out: Path, *, remaps: dict[str, str] | None = None, params: list[Path] | None = None
) -> PipelineResult:
    """Run the pipeline over ``bag``'s raw inputs and write its outputs to ``out``."""
    inputs = _resolve_inputs(Path(bag), remaps or {})
    package = node_parameters([])
    given_values = node_parameters(list(params or []), defaults=False)  # read once
    values = {node: {**package[node], **given_values[node]} for node in NODE_FILES}
    detector_values, projector_values = values["feature_detector"], values["sphere_projector"]
    estimator_values, avoider_values = values["state_estimator"], values["vpc_avoider"]
    lateral_values = values["lateral_controller"]
    detector = PointDetector(
        dataclass_from_values(DetectorSettings, detector_values, prefix="detector.")
    )
    mount = mount_rotation(
        float(projector_values.get("mount.azimuth", 0.0)),
        float(projector_values.get("mount.elevation", 0.0)),
        float(projector_values.get("mount.roll", 0.0)),
    )
    tolerance = float(projector_values.get("attitude_tolerance_s", 0.05))
    estimator = MocapEstimator(
        dataclass_from_values(EstimatorSettings, estimator_values, prefix="ekf.")
    )
    use_commands = bool(estimator_values.get("use_command_inputs", True))
    settings = _vpc_settings(
        package["vpc_avoider"], given_values["vpc_avoider"], _recorded_vpc_settings(Path(bag))
    )
    avoider = VpcAvoider(settings)
    mass = float(lateral_values.get("mass_kg", settings.model.mass_kg))
    gravity = float(lateral_values.get("gravity_mps2", settings.model.gravity_mps2))
    lateral = LateralController(
        dataclass_from_values(LqriSettings, lateral_values, prefix="lqri."),
        mass_kg=mass,
        gravity_mps2=gravity,
    )
    hover = hover_thrust_n(mass, gravity)
    ts_ns = round(settings.solver.sample_time_s * 1e9)
    state_timeout = float(avoider_values.get("state_timeout_s", 0.2))

    output = _Out(Path(out))
    result = PipelineResult(
        counts={k: 0 for k in OUTPUTS}, rejected={k: 0 for k in ("image", "info", "pose")}
    )
    produced: dict[str, dict[int, Any]] = {k: {} for k in ("detection", "feature", "state")}
    produced["setpoint"] = {}
    camera: CameraModel | None = None
    attitude = AttitudeHistory()
    state: AircraftState | None = None
    feature: FeatureMeasurement | None = None
    command: tuple[float, float, float, float] | None = None
    last_mode: str | None = None
    next_tick: int | None = None
    by_topic = {topic: name for name, topic in inputs.items()}

    def tick(t_ns: int) -> None:
        nonlocal command, last_mode
        now = t_ns * 1e-9
        if state is None or abs(now - state.time_s) > state_timeout:
            setpoint = (0.0, 0.0, 0.0, 0.0)
            thrust, mode = settings.model.hover_thrust_n, "hold_no_state"
        else:
            step = avoider.step(replace(state, time_s=now), feature)
            setpoint = (
                step.forward_speed_ref,
                step.lateral_speed_ref,
                step.v_down_ref,
                step.yaw_rate_cmd,
            )
            thrust, mode = step.thrust_n, step.mode.value
        output.commands(t_ns, t_ns, setpoint, thrust, mode if mode != last_mode else None)
        result.counts["setpoint"] += 1
        result.counts["thrust"] += 1
        result.counts["mode"] += int(mode != last_mode)
        produced["setpoint"][t_ns] = setpoint
        last_mode = mode
        made = autopilot_command(
            lateral,
            now,
            (setpoint[0], setpoint[1], setpoint[3]),
            state,
            (now, thrust),
            hover_thrust_n=hover,
            max_thrust_n=float(lateral_values.get("max_thrust_ratio", 2.0)) * hover,
            max_yaw_rate=float(lateral_values.get("max_yaw_rate_radps", 2.0)),
            input_timeout_s=float(lateral_values.get("input_timeout_s", 0.2)),
        )
        command = (made.thrust_n, made.yaw_rate_frd, made.pitch, made.roll)
        output.autopilot(t_ns, t_ns, command)
        result.counts["command"] += 1

    for topic, log_ns, msg in messages(Path(bag), list(inputs.values())):
        if next_tick is None:
            next_tick = log_ns
        while next_tick <= log_ns:
            tick(next_tick)
            next_tick += ts_ns
        name = by_topic[topic]
        if name == "camera_info":
            try:
                camera = camera_from_info(msg, mount)
            except GeometryError:
                result.rejected["info"] += 1
        elif name == "imu":
            try:
                roll, pitch = roll_pitch_from_imu(msg)
            except GeometryError:
                continue
            attitude.add(stamp_seconds(msg.header.stamp), roll, pitch)
        elif name == "image":
            feature = (
                _image(
                    msg, detector, camera, attitude, tolerance, output, log_ns, result, produced
                )
                or feature
            )
        else:  # mocap/pose or odometry
            to_mocap = odometry_to_mocap if name == "odometry" else pose_to_mocap
            try:
                sample = to_mocap(msg)
            except GeometryError:
                result.rejected["pose"] += 1
                continue
            inputs_used = command if use_commands else None
            if estimator.add_sample(sample, inputs_used, received_s=log_ns * 1e-9):
                state = estimator.state()
                output.state(log_ns, state)
                result.counts["state"] += 1
                produced["state"][round(state.time_s * 1e9)] = state
            else:
                result.rejected["pose"] += 1
    output.close()
    result.diffs = _diffs(Path(bag), produced)
    return result


def _image(
    msg: Any,
    detector: PointDetector,
    camera: CameraModel | None,
    attitude: AttitudeHistory,
    tolerance: float,
    output: _Out,
    log_ns: int,
    result: PipelineResult,
    produced: dict[str, dict[int, Any]],
) -> FeatureMeasurement | None:
    """Detector and projector on one image: the feature it gives, or None."""
    stamp_ns = stamp_nanoseconds(msg.header.stamp)
    t = stamp_ns * 1e-9
    try:
        array = image_to_array(msg)
    except ValueError:
        result.rejected["image"] += 1
        return None
    frame = detector.process(array, msg.encoding, t)
    if frame.rejected or not frame.detections:
        return None
    d = frame.detections[0]
    output.detection(log_ns, stamp_ns, str(msg.header.frame_id), d.u, d.v, d.score)
    result.counts["detection"] += 1
    produced["detection"][stamp_ns] = (d.u, d.v)
    nearest = attitude.nearest(t)
    if camera is None or nearest is None or abs(nearest[0] - t) > tolerance:
        return None
    try:
        sigma, gamma = pixel_to_level_features(camera, [[d.u, d.v]], nearest[1], nearest[2])[0]
    except GeometryError:
        return None
    feature = FeatureMeasurement(t, float(sigma), float(gamma))
    output.feature(log_ns, stamp_ns, feature)
    result.counts["feature"] += 1
    produced["feature"][stamp_ns] = feature
    return feature


def _diffs(bag: Path, produced: dict[str, dict[int, Any]]) -> dict[str, dict[str, float]]:
    """Each stage against what the bag recorded on the graph's topic, matched by stamp."""
    present = topic_counts(bag)
    out: dict[str, dict[str, float]] = {}
    for key, unit in (
        ("detection", "px"),
        ("feature", "deg"),
        ("state", "m"),
        ("setpoint", "rad/s"),
    ):
        topic = OUTPUTS[key][0]
        if topic not in present:
            continue
        errors, extra = [], []
        mine_times = np.array(sorted(produced[key]), dtype=np.int64)
        for _, _, msg in messages(bag, [topic]):
            stamp = stamp_nanoseconds(msg.header.stamp)
            mine = produced[key].get(stamp)
            if mine is None and key == "setpoint" and len(mine_times):
                # control steps fall on another grid: the step nearest in time, ≤ Ts/2 away
                nearest = int(mine_times[np.argmin(np.abs(mine_times - stamp))])
                if abs(nearest - stamp) <= SETPOINT_MATCH_NS:
                    mine = produced[key][nearest]
            if mine is None:
                continue
            if key == "detection":
                errors.append(math.hypot(msg.point.x - mine[0], msg.point.y - mine[1]))
            elif key == "feature":
                a = features_to_bearing([mine.sigma, mine.gamma])
                recorded = feature_from_vector(msg)
                b = features_to_bearing([recorded.sigma, recorded.gamma])
                errors.append(math.degrees(math.acos(float(np.clip(a @ b, -1.0, 1.0)))))
            elif key == "state":
                p = msg.pose.pose.position
                x, y, z = ned_to_enu(mine.position_ned)
                errors.append(math.dist((p.x, p.y, p.z), (x, y, z)))
                q = msg.pose.pose.orientation
                yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))
                extra.append(
                    abs(math.degrees(math.remainder(yaw - (math.pi / 2 - mine.yaw), 2 * math.pi)))
                )
            else:
                errors.append(abs(-msg.twist.angular.z - mine[3]))
        if errors:
            e = np.array(errors)
            summary = {
                "matched": float(len(e)),
                "recorded": float(present[topic][1]),
                f"median_{unit}": float(np.median(e)),
                f"p95_{unit}": float(np.percentile(e, 95)),
                f"max_{unit}": float(e.max()),
            }
            if extra:
                summary["median_yaw_deg"] = float(np.median(extra))
            out[key] = summary
    return out


def main_pipeline(args: argparse.Namespace) -> int:
    """``replay pipeline`` of :mod:`.replay`."""
    try:
        remaps = {}
        for entry in args.remap:
            name, sep, topic = entry.partition(":=")
            if not sep or not name or not topic:
                raise ConfigError(f"remap {entry!r}: expected NAME:=TOPIC")
            remaps[name] = topic
        result = replay_pipeline(args.bag, args.out, remaps=remaps, params=args.params or [])
    except (ConfigError, FileExistsError, FileNotFoundError) as error:
        print(f"error: {error}")
        return 2
    for key, count in result.counts.items():
        print(f"{OUTPUTS[key][0]}: {count}")
    for key, count in result.rejected.items():
        if count:
            print(f"rejected {key}: {count}")
    for key, diff in result.diffs.items():
        print(f"diff {key}: " + " ".join(f"{k}={v:.4g}" for k, v in diff.items()))
    print(f"written to {args.out}")
    return 0

"""Each node in its own process over real DDS: what it publishes, refused parameters, and
bad or stale inputs (the node keeps running and counts them)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import (
    PointStamped,
    PoseStamped,
    TwistStamped,
    Vector3Stamped,
    WrenchStamped,
)
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from ros_helpers import (
    Inbox,
    set_parameters,
    spin_until,
    start_node,
    stop_node,
    wait_for_subscribers,
)
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from spherical_vpc_ros.core.angles import angle_diff
from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.derotation import pixel_to_level_features
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.nodes.common import COMMAND_QOS, LATCHED_QOS, SENSOR_PUB_QOS
from spherical_vpc_ros.nodes.conversions import (
    array_to_image,
    camera_info_from_model,
    feature_from_msg,
    feature_to_msg,
    imu_from_attitude,
    mocap_to_pose,
    seconds_to_stamp,
    state_from_odometry,
    state_to_odometry,
)
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, Target


def _set_parameter(node, target: str, name: str, value: ParameterValue):
    return set_parameters(node, target, [Parameter(name=name, value=value)])[0]


@pytest.fixture
def node_process(tmp_path):
    processes = []

    def start(module, *args, program_args=()):
        log = tmp_path / f"{module.split('.')[-1]}.log"
        process = start_node(module, *args, log=log, program_args=program_args)
        processes.append((process, log))
        return process

    yield start
    for process, log in processes:
        assert stop_node(process) == 0, log.read_text()[-4000:]
    # Nodes must shut down cleanly on SIGINT (exit code 0, checked above).


def test_vpc_avoider_node(ros_node, node_process):
    process = node_process(
        "spherical_vpc_ros.nodes.vpc_avoider", "-p", "avoidance.engage_window_s:=0.0"
    )
    setpoints = Inbox(ros_node, TwistStamped, "vpc/setpoint")
    thrusts = Inbox(ros_node, WrenchStamped, "vpc/thrust")
    modes = Inbox(ros_node, String, "vpc/mode", LATCHED_QOS)
    marker_arrays = Inbox(ros_node, MarkerArray, "vpc/markers")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    state_pub = ros_node.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
    feature_pub = ros_node.create_publisher(Vector3Stamped, "feature", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [state_pub, feature_pub])
    # No state yet: the safe hold.
    assert spin_until(
        ros_node, lambda: any(m.data == "hold_no_state" for m in modes.messages), 30
    ), "no safe hold without state"
    assert spin_until(ros_node, lambda: len(thrusts.messages) > 0, 10)
    assert thrusts.messages[-1].wrench.force.z == pytest.approx(0.71 * 9.81)

    def now() -> float:
        return ros_node.get_clock().now().nanoseconds * 1e-9

    def feed(feature=True, bad=False):
        t = now()
        state_pub.publish(
            state_to_odometry(
                AircraftState(t, np.array([0.0, 0.0, -1.0]), v_forward=0.2),
                frame_id="odom",
                child_frame_id="base_stabilized",
            )
        )
        if feature:
            msg = feature_to_msg(
                FeatureMeasurement(t, math.radians(75), math.radians(8)), "base_stabilized"
            )
            if bad:
                msg.vector.x = float("nan")
            feature_pub.publish(msg)

    assert spin_until(
        ros_node, lambda: any(m.data == "avoid" for m in modes.messages), 20, step=feed
    ), "never engaged"
    count = len(setpoints.messages)
    assert spin_until(ros_node, lambda: len(setpoints.messages) > count + 5, 10, step=feed)
    # The object is on the right: the spiral starts by turning left (positive ENU yaw rate).
    assert setpoints.messages[-1].twist.angular.z > 0
    assert setpoints.messages[-1].twist.linear.x == pytest.approx(0.2)
    # RViz markers in odom (ENU): the bearing arrow from the aircraft along the feature,
    # the reference bearing and the predicted path starting at the aircraft.
    drawn = {m.ns: m for m in marker_arrays.messages[-1].markers}
    assert set(drawn) == {"object_bearing", "reference_bearing", "predicted_path"}
    bearing = drawn["object_bearing"]
    assert bearing.type == Marker.ARROW and bearing.header.frame_id == "odom"
    assert (bearing.lifetime.sec, bearing.lifetime.nanosec) == (0, 500_000_000)
    start, tip = (np.array([p.x, p.y, p.z]) for p in bearing.points)
    sigma, gamma = math.radians(75), math.radians(8)  # heading north: NED (n, e, d) → ENU
    s_sin = math.sin(sigma)
    along = [s_sin * math.sin(gamma), s_sin * math.cos(gamma), -math.cos(sigma)]
    assert start == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)
    assert tip - start == pytest.approx(2.0 * np.array(along), abs=1e-9)
    path = drawn["predicted_path"]
    assert path.type == Marker.LINE_STRIP and len(path.points) == 11
    assert path.points[-1].y > 0.05  # 0.4 s north at 0.2 m/s, turning
    # A NaN feature is rejected and counted; the node keeps publishing.
    spin_until(ros_node, lambda: False, 0.5, step=lambda: feed(bad=True))
    count = len(setpoints.messages)
    assert spin_until(ros_node, lambda: len(setpoints.messages) > count + 3, 10, step=feed)
    assert process.poll() is None

    def rejected_features() -> int:
        for array in reversed(diagnostics.messages):
            values = {kv.key: kv.value for kv in array.status[0].values}
            if "features_rejected" in values:
                return int(values["features_rejected"])
        return 0

    assert spin_until(ros_node, lambda: rejected_features() >= 1, 5, step=feed)
    # A parameter change that breaks the settings is refused with a reason …
    result = _set_parameter(
        ros_node,
        "vpc_avoider",
        "cost.r_diag",
        ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[-1.0, 0.5]),
    )
    assert not result.successful and "cost.r_diag" in result.reason
    # … a read-only one too, and a valid one is taken.
    result = _set_parameter(
        ros_node,
        "vpc_avoider",
        "solver.horizon",
        ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=5),
    )
    assert not result.successful
    result = _set_parameter(
        ros_node,
        "vpc_avoider",
        "avoidance.stop_threshold",
        ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.9),
    )
    assert result.successful
    # Stale state: back to the safe hold.
    assert spin_until(ros_node, lambda: modes.messages[-1].data == "hold_no_state", 10)


def test_sphere_projector_node(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.sphere_projector")
    features = Inbox(ros_node, Vector3Stamped, "feature")
    info_pub = ros_node.create_publisher(CameraInfo, "camera_info", SENSOR_PUB_QOS)
    imu_pub = ros_node.create_publisher(Imu, "imu", SENSOR_PUB_QOS)
    det_pub = ros_node.create_publisher(PointStamped, "detection", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [info_pub, imu_pub, det_pub])
    camera = CameraModel(
        640,
        480,
        np.array([[400.0, 0, 330], [0, 405.0, 236], [0, 0, 1]]),
        np.array([-0.2, 0.05, 0.0, 0.0, 0.0]),
        "plumb_bob",
        mount_rotation(0.0),  # the projector's default mount: looking ahead
    )
    roll, pitch = 0.05, -0.03

    def feed(u=400.0, v=200.0):
        stamp = ros_node.get_clock().now().to_msg()
        info_pub.publish(camera_info_from_model(camera, stamp, "camera_optical_frame"))
        imu_pub.publish(imu_from_attitude(roll, pitch, 0.4, stamp, "base_link"))
        det = PointStamped()
        det.header.stamp = stamp
        det.point.x, det.point.y = u, v
        det_pub.publish(det)

    assert spin_until(ros_node, lambda: len(features.messages) >= 3, 20, step=feed)
    got = feature_from_msg(features.messages[-1])
    expected = pixel_to_level_features(camera, [[400.0, 200.0]], roll, pitch)[0]
    assert got.sigma == pytest.approx(expected[0], abs=1e-6)
    assert got.gamma == pytest.approx(expected[1], abs=1e-6)
    # A pixel outside the image is rejected, the node keeps going.
    spin_until(ros_node, lambda: False, 0.5)  # drain what is in flight
    count = len(features.messages)
    spin_until(ros_node, lambda: False, 0.5, step=lambda: feed(u=-50.0))
    spin_until(ros_node, lambda: False, 0.3)
    assert len(features.messages) == count
    assert spin_until(ros_node, lambda: len(features.messages) > count, 10, step=feed)


def test_sphere_projector_rig_tags_each_camera(ros_node, node_process):
    """Two fisheyes, ahead and astern: each camera's detections go through its own
    calibration and mount, to ``feature`` and to the camera's own ``c/feature``."""
    node_process(
        "spherical_vpc_ros.nodes.sphere_projector",
        "-p",
        "cameras:=['front', 'rear']",
        "-p",
        f"rig_mounts:=[0.0, 0.0, 0.0, {math.pi}, 0.0, 0.0]",
    )
    merged = Inbox(ros_node, Vector3Stamped, "feature")
    tagged = {
        name: Inbox(ros_node, Vector3Stamped, f"{name}/feature") for name in ("front", "rear")
    }
    imu_pub = ros_node.create_publisher(Imu, "imu", SENSOR_PUB_QOS)
    pubs = {
        name: (
            ros_node.create_publisher(CameraInfo, f"{name}/camera_info", SENSOR_PUB_QOS),
            ros_node.create_publisher(PointStamped, f"{name}/detection", COMMAND_QOS),
        )
        for name in ("front", "rear")
    }
    assert wait_for_subscribers(ros_node, [imu_pub, *(p for pair in pubs.values() for p in pair)])
    fisheye = CameraModel.fisheye(1280, 1024, math.radians(200.0))
    pixel = (1100.0, 400.0)  # 70° right of the optical axis, above it

    def feed():
        stamp = ros_node.get_clock().now().to_msg()
        imu_pub.publish(imu_from_attitude(0.0, 0.0, 0.0, stamp, "base_link"))
        for info_pub, det_pub in pubs.values():
            info_pub.publish(camera_info_from_model(fisheye, stamp, "camera_optical_frame"))
            det = PointStamped()
            det.header.stamp = stamp
            det.point.x, det.point.y = pixel
            det_pub.publish(det)

    assert spin_until(
        ros_node, lambda: all(len(t.messages) >= 3 for t in tagged.values()), 20, step=feed
    )
    for name, azimuth in (("front", 0.0), ("rear", math.pi)):
        mounted = replace(fisheye, R_body_cam=mount_rotation(azimuth))
        expected = pixel_to_level_features(mounted, [list(pixel)], 0.0, 0.0)[0]
        got = feature_from_msg(tagged[name].messages[-1])
        assert got.sigma == pytest.approx(expected[0], abs=1e-6)
        assert float(angle_diff(got.gamma, expected[1])) == pytest.approx(0.0, abs=1e-6)

    # The merged topic carries both cameras' features (what the avoider reads).
    def both_cameras() -> bool:
        gammas = [abs(feature_from_msg(m).gamma) for m in merged.messages]
        return bool(gammas) and min(gammas) < 1.6 < max(gammas)

    assert spin_until(ros_node, both_cameras, 20, step=feed)


def test_feature_detector_node(ros_node, node_process):
    process = node_process("spherical_vpc_ros.nodes.feature_detector")
    detections = Inbox(ros_node, PointStamped, "detection")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    image_pub = ros_node.create_publisher(Image, "image", SENSOR_PUB_QOS)
    assert wait_for_subscribers(ros_node, [image_pub])
    renderer = SkyRenderer(SkySettings(horizon_fraction=None), seed=2)
    frame = {"k": 0}
    truth = (300.4, 180.6)
    sent: set[tuple[int, int]] = set()

    def feed(bad=False):
        k = frame["k"]
        frame["k"] += 1
        image = renderer.render(k, [Target(truth[0], truth[1], 3.0, -20.0)])
        msg = array_to_image(image, "mono8", seconds_to_stamp(k / 30.0), "camera")
        sent.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
        if bad:
            msg.step = 10  # inconsistent with the width
        image_pub.publish(msg)

    assert spin_until(ros_node, lambda: len(detections.messages) >= 5, 30, step=feed)
    d = detections.messages[-1].point
    assert math.hypot(d.x - truth[0], d.y - truth[1]) < 1.0
    header = detections.messages[-1].header  # the image's own stamp and frame
    assert header.frame_id == "camera"
    assert (header.stamp.sec, header.stamp.nanosec) in sent
    spin_until(ros_node, lambda: False, 0.3, step=lambda: feed(bad=True))
    count = len(detections.messages)
    assert spin_until(ros_node, lambda: len(detections.messages) > count + 2, 10, step=feed)
    assert process.poll() is None
    # Where the frame time goes: decode, detect, publish (and the arrival lag) in diagnostics.
    assert spin_until(
        ros_node,
        lambda: any(
            s.name.startswith("feature_detector")
            and {"decode_ms_p50", "detect_ms_p95", "publish_ms_p50", "arrival_lag_ms_p50"}
            <= {v.key for v in s.values}
            for a in diagnostics.messages
            for s in a.status
        ),
        10,
        step=feed,
    )


def test_state_estimator_node(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.state_estimator")
    states = Inbox(ros_node, Odometry, "state", SENSOR_PUB_QOS)
    pose_pub = ros_node.create_publisher(PoseStamped, "mocap/pose", SENSOR_PUB_QOS)
    assert wait_for_subscribers(ros_node, [pose_pub])
    clock = {"t": 100.0}

    def feed(bad=False):
        clock["t"] += 0.01
        t = clock["t"]
        position = np.array([0.3 * (t - 100.0), 0.0, -1.0])  # north at 0.3 m/s, heading north
        msg = mocap_to_pose(t, position, 0.0, 0.0, 0.0, "odom")
        if bad:
            msg.pose.position.x = float("nan")
        pose_pub.publish(msg)

    assert spin_until(ros_node, lambda: len(states.messages) >= 200, 30, step=feed)
    state = state_from_odometry(states.messages[-1])
    assert state.v_forward == pytest.approx(0.3, abs=0.03)
    assert abs(state.v_lateral) < 0.03 and abs(state.yaw) < 0.01
    count = len(states.messages)
    spin_until(ros_node, lambda: False, 0.2, step=lambda: feed(bad=True))
    assert spin_until(ros_node, lambda: len(states.messages) > count + 5, 10, step=feed)


def test_lateral_controller_node(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.lateral_controller")
    commands = Inbox(ros_node, JointState, "autopilot/command")
    state_pub = ros_node.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
    thrust_pub = ros_node.create_publisher(WrenchStamped, "vpc/thrust", COMMAND_QOS)
    setpoint_pub = ros_node.create_publisher(TwistStamped, "vpc/setpoint", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [state_pub, thrust_pub, setpoint_pub])

    def feed(with_state=True):
        t = ros_node.get_clock().now().nanoseconds * 1e-9
        stamp = seconds_to_stamp(t)
        if with_state:
            state_pub.publish(
                state_to_odometry(
                    AircraftState(t, v_forward=0.0),
                    frame_id="odom",
                    child_frame_id="base_stabilized",
                )
            )
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.wrench.force.z = 7.0
        thrust_pub.publish(wrench)
        setpoint = TwistStamped()
        setpoint.header.stamp = stamp
        setpoint.twist.linear.x = 0.5  # speed up: pitch nose down (negative)
        setpoint.twist.angular.z = 0.2
        setpoint_pub.publish(setpoint)

    def last_command() -> dict[str, float]:
        last = commands.messages[-1]
        return dict(zip(last.name, last.position, strict=True))

    # Even with every topic matched, the first setpoint can still beat the first state
    # (separate topics): such a command is the level hold. Wait for the LQRI's answer.
    assert spin_until(
        ros_node,
        lambda: len(commands.messages) >= 5 and last_command()["pitch_rad"] != 0.0,
        20,
        step=feed,
    ), "the LQRI never answered a setpoint with fresh state and thrust"
    c = dict(zip(commands.messages[-1].name, commands.messages[-1].position, strict=True))
    assert set(c) == {"thrust_n", "yaw_rate_radps", "pitch_rad", "roll_rad"}
    assert c["pitch_rad"] < 0 and c["yaw_rate_radps"] == pytest.approx(-0.2)
    assert c["thrust_n"] == pytest.approx(7.0)
    # Without a fresh state: the level hold at hover thrust.
    spin_until(ros_node, lambda: False, 0.6, step=lambda: feed(with_state=False))
    c = dict(zip(commands.messages[-1].name, commands.messages[-1].position, strict=True))
    assert c["pitch_rad"] == 0.0 and c["thrust_n"] == pytest.approx(0.71 * 9.81)


def test_container_composes_nodes_with_node_specific_remaps(ros_node, node_process):
    """svpc_container: detector and projector in one process; a remap for one node only."""
    node_process(
        "spherical_vpc_ros.nodes.container",
        "-r",
        "sphere_projector:feature:=/composed/feature",
        program_args=("feature_detector", "sphere_projector"),
    )
    features = Inbox(ros_node, Vector3Stamped, "/composed/feature")
    image_pub = ros_node.create_publisher(Image, "image", SENSOR_PUB_QOS)
    info_pub = ros_node.create_publisher(CameraInfo, "camera_info", SENSOR_PUB_QOS)
    imu_pub = ros_node.create_publisher(Imu, "imu", SENSOR_PUB_QOS)
    assert wait_for_subscribers(ros_node, [image_pub, info_pub, imu_pub])
    camera = CameraModel.pinhole(640, 480, math.radians(90), R_body_cam=mount_rotation(0.0))
    renderer = SkyRenderer(SkySettings(horizon_fraction=None), seed=4)
    truth = (400.3, 200.7)
    frame = {"k": 0}

    def feed():
        k = frame["k"]
        frame["k"] += 1
        stamp = seconds_to_stamp(50.0 + k / 30.0)
        info_pub.publish(camera_info_from_model(camera, stamp, "camera_optical_frame"))
        imu_pub.publish(imu_from_attitude(0.0, 0.0, 0.0, stamp, "base_link"))
        image = renderer.render(k, [Target(truth[0], truth[1], 3.0, -20.0)])
        image_pub.publish(array_to_image(image, "mono8", stamp, "camera_optical_frame"))

    assert spin_until(ros_node, lambda: len(features.messages) >= 3, 30, step=feed)
    got = feature_from_msg(features.messages[-1])
    expected = pixel_to_level_features(camera, [list(truth)], 0.0, 0.0)[0]  # default mount
    assert got.sigma == pytest.approx(expected[0], abs=2e-3)  # ≈ 0.5 px of 320 px focal
    assert got.gamma == pytest.approx(expected[1], abs=2e-3)


def test_container_refuses_unknown_nodes():
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "spherical_vpc_ros.nodes.container", "no_such_node"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "unknown node" in result.stderr

"""Managed command nodes over real DDS: lifecycle, enable, failsafe, health, parameters,
the MAVROS profile and the MAVLink bridge, each node in its own process."""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from ros_helpers import REPO, Inbox, ros_env, spin_until, start_node, stop_node
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

from spherical_vpc_ros.core.camera import CameraModel
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.nodes.common import COMMAND_QOS, LATCHED_QOS, SENSOR_PUB_QOS
from spherical_vpc_ros.nodes.conversions import (
    array_to_image,
    camera_info_from_model,
    command_to_joint_state,
    imu_from_attitude,
    mocap_to_pose,
    seconds_to_stamp,
    state_to_odometry,
)

AVOIDER = "spherical_vpc_ros.nodes.vpc_avoider"
LATERAL = "spherical_vpc_ros.nodes.lateral_controller"


@pytest.fixture
def node_process(tmp_path):
    processes = []

    def start(module, *args, name=None):
        log = tmp_path / f"{name or module.split('.')[-1]}.log"
        process = start_node(module, *args, log=log)
        processes.append((process, log))
        return process, log

    yield start
    for process, log in processes:
        assert stop_node(process) == 0, log.read_text()[-4000:]


def _call(node, service_type, name, request, timeout=20.0):
    client = node.create_client(service_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
    future = client.call_async(request)
    assert spin_until(node, future.done, timeout), f"{name} did not answer"
    node.destroy_client(client)
    return future.result()


def _transition(node, target, transition_id):
    request = ChangeState.Request()
    request.transition.id = transition_id
    return _call(node, ChangeState, f"/{target}/change_state", request).success


def _lifecycle_state(node, target):
    return _call(node, GetState, f"/{target}/get_state", GetState.Request()).current_state.label


class StateFeed:
    """Publishes the estimated state at 50 Hz from the test node's clock while ``on``."""

    def __init__(self, node, yaw=0.0):
        self.node = node
        self.pub = node.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
        self.yaw = yaw
        self.on = True
        self._last = 0.0

    def __call__(self):
        now = time.monotonic()
        if not self.on or now - self._last < 0.02:
            return
        self._last = now
        t = self.node.get_clock().now().nanoseconds * 1e-9
        state = AircraftState(t, np.array([0.0, 0.0, -1.0]), yaw=self.yaw, v_forward=0.2)
        self.pub.publish(state_to_odometry(state, frame_id="odom", child_frame_id="base_link"))


def _levels(diagnostics: Inbox, prefix: str) -> list[int]:
    return [
        s.level[0] if isinstance(s.level, bytes) else int(s.level)
        for a in diagnostics.messages
        for s in a.status
        if s.name.startswith(prefix)
    ]


def test_avoider_commands_only_while_active_and_enabled(ros_node, node_process):
    node_process(AVOIDER, "-p", "autostart:=inactive")
    setpoints = Inbox(ros_node, TwistStamped, "vpc/setpoint")
    statuses = Inbox(ros_node, String, "vpc/status", LATCHED_QOS)
    feed = StateFeed(ros_node)
    assert spin_until(
        ros_node, lambda: statuses.messages and statuses.messages[-1].data == "ready", 30, feed
    )
    assert _lifecycle_state(ros_node, "vpc_avoider") == "inactive"
    spin_until(ros_node, lambda: False, 1.5, feed)
    assert setpoints.messages == [], "inactive: nothing on the command topics"

    assert _transition(ros_node, "vpc_avoider", Transition.TRANSITION_ACTIVATE)
    assert spin_until(ros_node, lambda: len(setpoints.messages) >= 10, 10, feed)
    assert spin_until(ros_node, lambda: statuses.messages[-1].data == "active", 10, feed)

    assert _call(ros_node, SetBool, "/vpc_avoider/enable", SetBool.Request(data=False)).success
    spin_until(ros_node, lambda: False, 0.3, feed)  # let in-flight commands arrive
    count = len(setpoints.messages)
    spin_until(ros_node, lambda: False, 1.0, feed)
    assert len(setpoints.messages) == count, "disabled: nothing commanded"
    assert statuses.messages[-1].data == "ready"
    assert _call(ros_node, SetBool, "/vpc_avoider/enable", SetBool.Request(data=True)).success
    assert spin_until(ros_node, lambda: len(setpoints.messages) > count + 5, 10, feed)

    assert _transition(ros_node, "vpc_avoider", Transition.TRANSITION_DEACTIVATE)
    spin_until(ros_node, lambda: False, 0.3, feed)
    count = len(setpoints.messages)
    spin_until(ros_node, lambda: False, 1.0, feed)
    assert len(setpoints.messages) == count, "deactivated: nothing commanded"
    assert _transition(ros_node, "vpc_avoider", Transition.TRANSITION_CLEANUP)
    assert _lifecycle_state(ros_node, "vpc_avoider") == "unconfigured"


def test_stale_state_stops_the_stream_under_stop_and_status_says_degraded(ros_node, node_process):
    node_process(AVOIDER, "-p", "on_stale_state:=stop", "-p", "health_window_s:=1.0")
    setpoints = Inbox(ros_node, TwistStamped, "vpc/setpoint")
    statuses = Inbox(ros_node, String, "vpc/status", LATCHED_QOS)
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    feed = StateFeed(ros_node)
    assert spin_until(ros_node, lambda: len(setpoints.messages) >= 20, 30, feed)
    # nominal: OK and active once a health window has passed with state flowing
    assert spin_until(
        ros_node, lambda: _levels(diagnostics, "vpc_avoider")[-1:] == [0], 10, feed
    ), _levels(diagnostics, "vpc_avoider")
    assert statuses.messages[-1].data == "active"
    feed.on = False
    spin_until(ros_node, lambda: False, 0.6, feed)  # past state_timeout_s (0.2 s)
    count = len(setpoints.messages)
    spin_until(ros_node, lambda: False, 1.5, feed)
    assert len(setpoints.messages) == count, "stale state under 'stop': no commands"
    assert spin_until(ros_node, lambda: _levels(diagnostics, "vpc_avoider")[-1:] == [1], 5)
    assert statuses.messages[-1].data == "degraded"
    feed.on = True  # the state comes back: commands and OK again
    assert spin_until(ros_node, lambda: len(setpoints.messages) > count + 10, 10, feed)
    assert spin_until(ros_node, lambda: _levels(diagnostics, "vpc_avoider")[-1:] == [0], 10, feed)
    assert statuses.messages[-1].data == "active"


def test_a_typo_in_a_parameter_file_is_reported_with_the_nearest_key(
    ros_node, node_process, tmp_path
):
    params = tmp_path / "typo.yaml"
    params.write_text(
        "vpc_avoider:\n  ros__parameters:\n    avoidance:\n      stop_treshold: 0.3\n"
    )
    _, log = node_process(AVOIDER, "--params-file", str(params))
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    assert spin_until(ros_node, lambda: len(diagnostics.messages) > 0, 30)
    text = log.read_text()
    assert "unknown parameter 'avoidance.stop_treshold'" in text
    assert "did you mean 'avoidance.stop_threshold'" in text
    values = {v.key: v.value for v in diagnostics.messages[-1].status[0].values}
    assert values["unknown_parameters"] == "avoidance.stop_treshold"
    assert "started: inputs /feature, /state; outputs" in text  # the start-up line


def test_lateral_controller_refuses_a_vehicle_that_disagrees_with_the_avoider(
    ros_node, node_process
):
    node_process(AVOIDER, "-p", "autostart:=inactive")  # publishes its settings, latched
    node_process(LATERAL, "-p", "mass_kg:=1.0")
    commands = Inbox(ros_node, JointState, "autopilot/command")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    setpoint_pub = ros_node.create_publisher(TwistStamped, "vpc/setpoint", COMMAND_QOS)

    def step():
        msg = TwistStamped()
        msg.header.stamp = ros_node.get_clock().now().to_msg()
        setpoint_pub.publish(msg)

    assert spin_until(
        ros_node,
        lambda: any(
            s.name.startswith("lateral_controller")
            and s.level == b"\x02"
            and "mass_kg" in s.message
            for a in diagnostics.messages
            for s in a.status
        ),
        30,
        step,
    )
    # Commands sent before the avoider's latched settings were discovered stop with it.
    spin_until(ros_node, lambda: False, 0.3, step)
    count = len(commands.messages)
    spin_until(ros_node, lambda: False, 1.0, step)
    assert len(commands.messages) == count


def test_mavros_profile_yields_enu_setpoints_after_activation(ros_node, tmp_path):
    """The onboard graph with a foreign client playing MAVROS and a camera driver."""
    env = ros_env()
    out = tmp_path / "onboard"
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "spherical_vpc_ros.nodes.launcher",
            "--profile",
            "mavros",
            "--duration",
            "40",
            "--out",
            str(out),
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    yaw = math.radians(30.0)  # NED heading: 30° east of north
    pose_pub = ros_node.create_publisher(
        PoseStamped, "/mavros/local_position/pose", SENSOR_PUB_QOS
    )
    imu_pub = ros_node.create_publisher(Imu, "/mavros/imu/data", SENSOR_PUB_QOS)
    image_pub = ros_node.create_publisher(Image, "/camera/image_raw", SENSOR_PUB_QOS)
    info_pub = ros_node.create_publisher(CameraInfo, "/camera/camera_info", SENSOR_PUB_QOS)
    setpoints = Inbox(ros_node, TwistStamped, "/mavros/setpoint_velocity/cmd_vel")
    camera = CameraModel.pinhole(320, 240, math.radians(90.0))
    last = {"t": 0.0}

    def drive():
        now = time.monotonic()
        if now - last["t"] < 0.02:
            return
        last["t"] = now
        t = ros_node.get_clock().now().nanoseconds * 1e-9
        stamp = seconds_to_stamp(t)
        pose_pub.publish(mocap_to_pose(t, np.array([0.0, 0.0, -1.5]), 0.0, 0.0, yaw, "map"))
        imu_pub.publish(imu_from_attitude(0.0, 0.0, yaw, stamp, "base_link"))
        if int(now * 50) % 3 == 0:
            image = np.full((240, 320), 40, dtype=np.uint8)
            image_pub.publish(array_to_image(image, "mono8", stamp, "camera"))
            info_pub.publish(camera_info_from_model(camera, stamp, "camera"))

    try:
        for target in ("vpc_avoider", "lateral_controller"):
            assert spin_until(
                ros_node, lambda t=target: _get_state_ok(ros_node, t) == "inactive", 60, drive
            ), target
        spin_until(ros_node, lambda: False, 1.0, drive)
        assert setpoints.messages == [], "inactive onboard: nothing to MAVROS"
        for target in ("vpc_avoider", "lateral_controller"):
            assert _transition(ros_node, target, Transition.TRANSITION_ACTIVATE)
        assert spin_until(ros_node, lambda: len(setpoints.messages) >= 10, 20, drive)
        last_setpoint = setpoints.messages[-1].twist
        # cruise: 0.2 m/s forward, heading 30° east of north → ENU (east, north)
        assert last_setpoint.linear.x == pytest.approx(0.2 * math.sin(yaw), abs=0.02)
        assert last_setpoint.linear.y == pytest.approx(0.2 * math.cos(yaw), abs=0.02)
        assert setpoints.messages[-1].header.frame_id == "map"
        # MAVROS falls silent: the onboard profile stops the stream (no hover hold)
        spin_until(ros_node, lambda: False, 0.8)
        count = len(setpoints.messages)
        spin_until(ros_node, lambda: False, 1.5)
        assert len(setpoints.messages) == count, "stale state onboard: nothing to MAVROS"
    finally:
        launcher.send_signal(2)
        output, _ = launcher.communicate(timeout=60)
    assert launcher.returncode == 0, output


def _get_state_ok(node, target) -> str:
    client = node.create_client(GetState, f"/{target}/get_state")
    try:
        if not client.service_is_ready():
            return ""
        future = client.call_async(GetState.Request())
        spin_until(node, future.done, 5)
        return future.result().current_state.label if future.done() else ""
    finally:
        node.destroy_client(client)


def test_mavros_profile_runs_for_a_duration_and_exits_cleanly(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "spherical_vpc_ros.nodes.launcher",
            "--profile",
            "mavros",
            "--duration",
            "8",
            "--out",
            str(tmp_path),
        ],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    for name in ("vpc_avoider", "lateral_controller", "state_estimator"):
        assert "started: inputs" in (tmp_path / "logs" / f"{name}.log").read_text()
    assert not (tmp_path / "logs" / "sim.log").exists()


class MavlinkReceiver:
    """A UDP socket the bridge sends to, decoded with pymavlink's own parser."""

    def __init__(self) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.mavlink = mavutil.mavlink
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.url = f"udpout:127.0.0.1:{self.sock.getsockname()[1]}"
        self.parser = mavutil.mavlink.MAVLink(None)
        self.received: list = []

    def pump(self) -> None:
        try:
            data, _ = self.sock.recvfrom(4096)
            self.received.extend(self.parser.parse_buffer(data) or [])
        except TimeoutError:
            pass

    def of_type(self, name: str) -> list:
        return [m for m in self.received if m.get_type() == name]


@pytest.fixture
def mavlink_receiver():
    receiver = MavlinkReceiver()
    yield receiver
    receiver.sock.close()


def test_mavlink_bridge_sends_what_pymavlink_decodes(ros_node, node_process, mavlink_receiver):
    rx = mavlink_receiver
    node_process(
        "spherical_vpc_ros.nodes.mavlink_bridge", "-p", f"url:={rx.url}", "-p", "heartbeat_hz:=5.0"
    )
    feed = StateFeed(ros_node, yaw=math.pi / 2)  # heading east
    setpoint_pub = ros_node.create_publisher(TwistStamped, "vpc/setpoint", COMMAND_QOS)

    def step():
        feed()
        msg = TwistStamped()
        msg.header.stamp = ros_node.get_clock().now().to_msg()
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = 0.2, 0.1, 0.3
        setpoint_pub.publish(msg)
        rx.pump()

    assert spin_until(
        ros_node,
        lambda: rx.of_type("HEARTBEAT") and rx.of_type("SET_POSITION_TARGET_LOCAL_NED"),
        30,
        step,
    ), {m.get_type() for m in rx.received}
    heartbeat = rx.of_type("HEARTBEAT")[0]
    assert heartbeat.type == rx.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert heartbeat.get_srcComponent() == 191
    target = rx.of_type("SET_POSITION_TARGET_LOCAL_NED")[-1]
    assert target.coordinate_frame == rx.mavlink.MAV_FRAME_LOCAL_NED
    # FLU (0.2 forward, 0.1 left) heading east → north +0.1, east +0.2; yaw rate FRD −0.3
    assert (target.vx, target.vy, target.vz) == pytest.approx((0.1, 0.2, 0.0), abs=1e-6)
    assert target.yaw_rate == pytest.approx(-0.3)


def test_mavlink_bridge_sends_attitude_targets_with_normalised_thrust(
    ros_node, node_process, mavlink_receiver
):
    from spherical_vpc_ros.core.autopilot import quaternion_ned_from_euler

    rx = mavlink_receiver
    node_process(
        "spherical_vpc_ros.nodes.mavlink_bridge",
        "-p",
        f"url:={rx.url}",
        "-p",
        "output:=attitude",
        "-p",
        "hover_throttle:=0.4",
    )
    feed = StateFeed(ros_node, yaw=0.5)
    command_pub = ros_node.create_publisher(JointState, "autopilot/command", COMMAND_QOS)

    def step():
        feed()
        stamp = ros_node.get_clock().now().to_msg()
        command_pub.publish(command_to_joint_state(0.71 * 9.81 * 1.1, 0.2, -0.05, 0.03, stamp))
        rx.pump()

    assert spin_until(ros_node, lambda: rx.of_type("SET_ATTITUDE_TARGET"), 30, step)
    target = rx.of_type("SET_ATTITUDE_TARGET")[-1]
    assert target.thrust == pytest.approx(0.44, abs=1e-5)  # 1.1 m g at hover throttle 0.4
    assert target.body_yaw_rate == pytest.approx(0.2)
    assert tuple(target.q) == pytest.approx(quaternion_ned_from_euler(0.03, -0.05, 0.5), abs=1e-5)


def test_launch_file_profiles_come_from_the_graph_description():
    from spherical_vpc_ros.nodes.graph import profile_names, profile_nodes

    assert profile_names()[:2] == ["sim", "mavros"]
    nodes = {n.name: n for n in profile_nodes("mavros")}
    assert "sim" not in nodes and len(nodes) == 5
    assert all(not n.use_sim_time for n in nodes.values())
    assert nodes["state_estimator"].remap["mocap/pose"] == "/mavros/local_position/pose"
    assert nodes["sphere_projector"].remap["imu"] == "/mavros/imu/data"
    assert nodes["feature_detector"].remap["image"] == "/camera/image_raw"
    assert (
        nodes["vpc_avoider"].remap["autopilot/velocity_setpoint"]
        == "/mavros/setpoint_velocity/cmd_vel"
    )
    assert REPO.joinpath("config", "profiles", "mavros.yaml").exists()
    with pytest.raises(ValueError, match="onboard profiles"):
        profile_nodes("sim")


def test_every_solve_over_the_control_period_counts_as_slow(ros_node):
    """The solve-time budget is judged on every solve (not on the one that happens to be
    the last when diagnostics run): each slow solve is counted and makes the node degraded."""
    from dataclasses import replace

    from spherical_vpc_ros.core.state import FeatureMeasurement
    from spherical_vpc_ros.nodes.conversions import feature_to_msg
    from spherical_vpc_ros.nodes.vpc_avoider import VpcAvoiderNode

    node = VpcAvoiderNode()
    try:
        solver = node.avoider.solver
        solve, calls = solver.solve, {"n": 0, "slow": 0}

        def timed(*args, **kwargs):  # every other solve reported as taking a whole second
            calls["n"] += 1
            result = solve(*args, **kwargs)
            if calls["n"] % 2:
                calls["slow"] += 1
                return replace(result, solve_time_s=1.0)
            return result

        solver.solve = timed
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            t = node.get_clock().now().nanoseconds * 1e-9
            state = AircraftState(t, np.array([0.0, 0.0, -1.0]), v_forward=0.2)
            node._on_state(state_to_odometry(state, frame_id="odom", child_frame_id="base_link"))
            node._on_feature(feature_to_msg(FeatureMeasurement(t, 1.3, 0.14), "base_stabilized"))
            node._control_step()
            time.sleep(0.04)
        assert calls["slow"] >= 3, calls  # the avoider engaged and solved
        assert node.counters["slow_solves"] == calls["slow"]
        level, cause = node._assess()
        assert level == 1 and "slow solves" in cause
    finally:
        node.destroy_node()

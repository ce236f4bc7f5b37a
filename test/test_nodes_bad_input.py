"""Inputs that crashed or blocked nodes in review (issue 13), replayed over real DDS.

Each node runs in its own process; a peer publishes the bad input the review found, then
good input, and the test asserts the node is still running, serves the good input, and
counts the rejection in its diagnostics.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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
from sensor_msgs.msg import CameraInfo, Imu, JointState

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.nodes.common import COMMAND_QOS, SENSOR_PUB_QOS
from spherical_vpc_ros.nodes.conversions import (
    camera_info_from_model,
    command_from_joint_state,
    feature_to_msg,
    imu_from_attitude,
    mocap_to_pose,
    seconds_to_stamp,
    state_to_odometry,
)


def _diagnostic_values(inbox: Inbox, node_name: str) -> dict[str, str]:
    for array in reversed(inbox.messages):
        for status in array.status:
            if status.name.startswith(f"{node_name}:"):
                return {kv.key: kv.value for kv in status.values}
    return {}


@pytest.fixture
def node_process(tmp_path):
    processes = []

    def start(module, *args):
        log = tmp_path / f"{module.split('.')[-1]}.log"
        processes.append((start_node(module, *args, log=log), log))
        return processes[-1][0]

    yield start
    for process, log in processes:
        assert stop_node(process) == 0, log.read_text()[-3000:]


def paced(step, period: float = 0.02):
    """``step`` at most every ``period`` s: spin_until calls it on every wake-up, and an
    unpaced peer floods the nodes' depth-5 best-effort inputs until single messages drop."""
    last = [-1.0]

    def call() -> None:
        now = time.monotonic()
        if now - last[0] >= period:
            last[0] = now
            step()

    return call


def _now(node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def test_state_estimator_survives_overflow_jumps_and_future_stamps(ros_node, node_process):
    process = node_process("spherical_vpc_ros.nodes.state_estimator")
    states = Inbox(ros_node, Odometry, "state")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    pose_pub = ros_node.create_publisher(PoseStamped, "mocap/pose", SENSOR_PUB_QOS)
    command_pub = ros_node.create_publisher(JointState, "autopilot/command", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [pose_pub, command_pub])

    def good():
        t = _now(ros_node)
        pose_pub.publish(mocap_to_pose(t, np.array([0.2 * (t % 100), 0.0, -1.0]), 0, 0, 0, "odom"))

    assert spin_until(ros_node, lambda: len(states.messages) > 20, 20, step=paced(good))
    t = _now(ros_node)
    bad = [
        mocap_to_pose(t + 0.001, np.zeros(3), 0, 0, 0, "odom"),  # quaternion overflow below
        mocap_to_pose(t + 0.002, np.array([1e300, 0.0, 0.0]), 0, 0, 0, "odom"),
        mocap_to_pose(t + 0.003, np.array([0.0, 800.0, -1.0]), 0, 0, 0, "odom"),
        mocap_to_pose(t + 1e6, np.zeros(3), 0, 0, 0, "odom"),  # far future
    ]
    o = bad[0].pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, 1e200, 1e200
    command = JointState(name=["thrust_n", "yaw_rate_radps", "pitch_rad", "roll_rad"])
    command.position = [1e300, 0.0, 0.0, 0.0]
    command_pub.publish(command)
    for msg in bad:
        pose_pub.publish(msg)
        spin_until(ros_node, lambda: False, 0.1)
    count = len(states.messages)
    assert spin_until(ros_node, lambda: len(states.messages) > count + 50, 20, step=paced(good))
    assert process.poll() is None
    last = states.messages[-1].pose.pose.position
    assert all(math.isfinite(v) and abs(v) < 1e3 for v in (last.x, last.y, last.z))
    assert spin_until(
        ros_node,
        lambda: (
            int(_diagnostic_values(diagnostics, "state_estimator").get("rejected_future", 0)) >= 1
        ),
        5,
        step=paced(good),
    )
    values = _diagnostic_values(diagnostics, "state_estimator")
    assert int(values["rejected_non_finite"]) >= 1 and int(values["rejected_outliers"]) >= 1
    assert int(values["callback_errors"]) == 0


def test_sphere_projector_survives_overflow_and_absurd_calibrations(ros_node, node_process):
    process = node_process("spherical_vpc_ros.nodes.sphere_projector")
    features = Inbox(ros_node, Vector3Stamped, "feature")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    info_pub = ros_node.create_publisher(CameraInfo, "camera_info", SENSOR_PUB_QOS)
    imu_pub = ros_node.create_publisher(Imu, "imu", SENSOR_PUB_QOS)
    det_pub = ros_node.create_publisher(PointStamped, "detection", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [info_pub, imu_pub, det_pub])
    camera = CameraModel.pinhole(640, 480, math.radians(90), R_body_cam=mount_rotation(0.0))

    def feed(info=None, imu=None):
        stamp = ros_node.get_clock().now().to_msg()
        info_pub.publish(info or camera_info_from_model(camera, stamp, "cam"))
        imu_pub.publish(imu or imu_from_attitude(0.0, 0.0, 0.0, stamp, "base_link"))
        det = PointStamped()
        det.header.stamp = stamp
        det.point.x, det.point.y = 330.0, 250.0
        det_pub.publish(det)

    assert spin_until(ros_node, lambda: len(features.messages) > 3, 20, step=paced(feed))
    stamp = ros_node.get_clock().now().to_msg()
    huge_imu = imu_from_attitude(0.0, 0.0, 0.0, stamp, "base_link")
    huge_imu.orientation.z = huge_imu.orientation.w = 1e200
    for d, f in ((1e10, 400.0), (0.0, 1e300)):
        info = camera_info_from_model(camera, stamp, "cam")
        info.d = [d, 0.0, 0.0, 0.0, 0.0]
        info.k = [f, 0.0, 320.0, 0.0, f, 240.0, 0.0, 0.0, 1.0]
        feed(info=info, imu=huge_imu)
        spin_until(ros_node, lambda: False, 0.3)
    count = len(features.messages)
    assert spin_until(ros_node, lambda: len(features.messages) > count + 5, 20, step=paced(feed))
    assert process.poll() is None
    assert spin_until(
        ros_node,
        lambda: (
            int(_diagnostic_values(diagnostics, "sphere_projector").get("camera_info_rejected", 0))
            >= 2
        ),
        5,
        step=paced(feed),
    ), str(_diagnostic_values(diagnostics, "sphere_projector"))
    assert int(_diagnostic_values(diagnostics, "sphere_projector")["callback_errors"]) == 0


def test_vpc_avoider_survives_overflow_and_a_future_feature(ros_node, node_process):
    process = node_process(
        "spherical_vpc_ros.nodes.vpc_avoider", "-p", "avoidance.engage_window_s:=0.0"
    )
    setpoints = Inbox(ros_node, TwistStamped, "vpc/setpoint")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    state_pub = ros_node.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
    feature_pub = ros_node.create_publisher(Vector3Stamped, "feature", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [state_pub, feature_pub])

    def state_msg(t):
        return state_to_odometry(
            AircraftState(t, np.array([0.0, 0.0, -1.0]), v_forward=0.2),
            frame_id="odom",
            child_frame_id="base_stabilized",
        )

    def feed(feature_time=None):
        t = _now(ros_node)
        state_pub.publish(state_msg(t))
        feature = FeatureMeasurement(t if feature_time is None else feature_time, 1.3, 0.14)
        feature_pub.publish(feature_to_msg(feature, "base_stabilized"))

    spin_until(ros_node, lambda: len(setpoints.messages) > 5, 20, step=lambda: None)

    def counted(name: str) -> int:
        return int(_diagnostic_values(diagnostics, "vpc_avoider").get(name, 0))

    # Overflowing orientation on the state (normalised, or rejected: never a crash), then a
    # feature stamped 1e6 s ahead, repeated (paced, nothing else in between) until the node
    # has counted it: the inputs are best effort (sensor QoS), so a single message may drop
    # on a loaded machine.
    bad = state_msg(_now(ros_node))
    bad.pose.pose.orientation.z = bad.pose.pose.orientation.w = 1e200
    state_pub.publish(bad)
    spin_until(ros_node, lambda: False, 0.1)
    assert spin_until(
        ros_node,
        lambda: counted("features_rejected") >= 1,
        10,
        step=paced(lambda: feed(feature_time=_now(ros_node) + 1e6), 0.3),
    ), _diagnostic_values(diagnostics, "vpc_avoider")
    # Good input after it still engages avoidance: the yaw-rate command turns (≠ 0).
    assert spin_until(
        ros_node, lambda: abs(setpoints.messages[-1].twist.angular.z) > 0.05, 20, step=feed
    )
    assert process.poll() is None
    assert int(_diagnostic_values(diagnostics, "vpc_avoider")["callback_errors"]) == 0


def _double(name: str, value: float) -> Parameter:
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


def test_vpc_avoider_refuses_bounds_that_exclude_zero_yaw_rate(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.vpc_avoider")
    results = set_parameters(
        ros_node,
        "vpc_avoider",
        [_double("bounds.yaw_rate_cmd_min", 0.5), _double("bounds.yaw_rate_cmd_max", -0.5)],
    )
    assert [r.successful for r in results] == [False, False]
    assert "min < 0 < max" in results[0].reason


def test_lateral_controller_never_publishes_non_finite_or_out_of_envelope(ros_node, node_process):
    process = node_process("spherical_vpc_ros.nodes.lateral_controller")
    commands = Inbox(ros_node, JointState, "autopilot/command")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")
    state_pub = ros_node.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
    thrust_pub = ros_node.create_publisher(WrenchStamped, "vpc/thrust", COMMAND_QOS)
    setpoint_pub = ros_node.create_publisher(TwistStamped, "vpc/setpoint", COMMAND_QOS)
    assert wait_for_subscribers(ros_node, [state_pub, thrust_pub, setpoint_pub])
    hover = 0.71 * 9.81

    def feed(thrust=hover, yaw_rate=0.1):
        t = _now(ros_node)
        stamp = seconds_to_stamp(t)
        state_pub.publish(
            state_to_odometry(
                AircraftState(t, np.zeros(3), roll=0.5, v_forward=0.1),
                frame_id="odom",
                child_frame_id="base_stabilized",
            )
        )
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.wrench.force.z = stamp, thrust
        thrust_pub.publish(wrench)
        setpoint = TwistStamped()
        setpoint.header.stamp = stamp
        setpoint.twist.linear.x, setpoint.twist.angular.z = 0.2, yaw_rate
        setpoint_pub.publish(setpoint)

    assert spin_until(ros_node, lambda: len(commands.messages) > 5, 10, step=paced(feed))
    for thrust, yaw_rate in ((1.7e308, 0.1), (-100.0, 0.1), (1e9, 1e9), (hover, 1e9)):
        spin_until(ros_node, lambda: False, 0.3, step=lambda th=thrust, y=yaw_rate: feed(th, y))
    assert spin_until(ros_node, lambda: len(commands.messages) > 10, 10, step=paced(feed))
    assert process.poll() is None
    for msg in commands.messages:
        thrust, yaw_rate, _pitch, _roll = command_from_joint_state(msg)  # raises on NaN/inf
        assert 0.0 <= thrust <= 2.0 * hover and abs(yaw_rate) <= 2.0
    assert spin_until(
        ros_node,
        lambda: (
            int(_diagnostic_values(diagnostics, "lateral_controller").get("rejected", 0)) >= 1
            and int(_diagnostic_values(diagnostics, "lateral_controller").get("clamped", 0)) >= 1
        ),
        5,
        step=paced(feed),
    )


def test_sim_time_without_clock_is_reported_not_silent(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.vpc_avoider", "-p", "use_sim_time:=true")
    diagnostics = Inbox(ros_node, DiagnosticArray, "/diagnostics")

    def waiting() -> bool:
        return any(
            s.name.startswith("vpc_avoider:")
            and "waiting for /clock" in s.message
            and s.level == DiagnosticStatus.ERROR
            for array in diagnostics.messages
            for s in array.status
        )

    assert spin_until(ros_node, waiting, 30)


def _string(name: str, value: str) -> Parameter:
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    )


def test_run_time_parameter_changes_that_cannot_take_effect_are_refused(ros_node, node_process):
    node_process("spherical_vpc_ros.nodes.state_estimator")
    node_process("spherical_vpc_ros.nodes.feature_detector")
    (source,) = set_parameters(ros_node, "state_estimator", [_string("source", "garbage")])
    assert not source.successful
    (mask,) = set_parameters(
        ros_node, "feature_detector", [_string("mask_file", "/nonexistent/mask.png")]
    )
    assert not mask.successful and "cannot be read" in mask.reason
    (threshold,) = set_parameters(
        ros_node, "feature_detector", [_double("detector.detection_threshold", 1.0)]
    )
    assert not threshold.successful and "snr_clip" in threshold.reason

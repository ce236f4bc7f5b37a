"""Property-based fuzzing of every node input (issue 13).

The nodes are built in this process and their callbacks are called directly with messages
whose fields hypothesis draws from the whole float range (±1e308, NaN, ±inf, subnormals)
and extreme stamps. Property: no callback raises (the checks in the callbacks, not the
``guarded`` net, must handle it: the net's counter stays 0) and everything published is
finite.
"""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import (
    PointStamped,
    PoseStamped,
    TwistStamped,
    Vector3Stamped,
    WrenchStamped,
)
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Imu, JointState

from spherical_vpc_ros.nodes.conversions import command_from_joint_state

ANY_FLOAT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 1.7e308, 5e-324, math.nan, math.inf, -math.inf]),
)
STAMP_SEC = st.integers(min_value=-(2**31), max_value=2**31 - 1)
STAMP_NSEC = st.integers(min_value=0, max_value=2**32 - 1)
FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _stamp(msg, sec: int, nanosec: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec


class Captured:
    """Replaces a publisher's ``publish`` to keep what the node sends."""

    def __init__(self, publisher) -> None:
        self.messages: list = []
        publisher.publish = self.messages.append


def _finite_fields(msg) -> bool:
    """Every float field of a (nested) message, arrays included, is finite."""
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if hasattr(value, "get_fields_and_field_types") and not _finite_fields(value):
            return False
        if hasattr(value, "__iter__") and not isinstance(value, (str, bytes)):
            for item in value:
                if isinstance(item, float) and not math.isfinite(item):
                    return False
                if hasattr(item, "get_fields_and_field_types") and not _finite_fields(item):
                    return False
    return True


@pytest.fixture(scope="module")
def nodes(ros_node):
    from spherical_vpc_ros.nodes.lateral_controller import LateralControllerNode
    from spherical_vpc_ros.nodes.sphere_projector import SphereProjectorNode
    from spherical_vpc_ros.nodes.state_estimator import StateEstimatorNode
    from spherical_vpc_ros.nodes.vpc_avoider import VpcAvoiderNode

    built = {
        "estimator": StateEstimatorNode(),
        "projector": SphereProjectorNode(),
        "avoider": VpcAvoiderNode(),
        "lateral": LateralControllerNode(),
    }
    yield built
    for node in built.values():
        node.destroy_node()


@FUZZ
@given(
    x=ANY_FLOAT,
    y=ANY_FLOAT,
    z=ANY_FLOAT,
    qx=ANY_FLOAT,
    qy=ANY_FLOAT,
    qz=ANY_FLOAT,
    qw=ANY_FLOAT,
    sec=STAMP_SEC,
    nsec=STAMP_NSEC,
)
def test_state_estimator_pose_input(nodes, x, y, z, qx, qy, qz, qw, sec, nsec):
    node = nodes["estimator"]
    out = Captured(node._state)
    msg = PoseStamped()
    _stamp(msg, sec, nsec)
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = x, y, z, qx, qy, qz, qw
    node._on_pose(msg)
    command = JointState(
        name=["thrust_n", "yaw_rate_radps", "pitch_rad", "roll_rad"], position=[x, y, z, qw]
    )
    node._on_command(command)
    assert node.counters["callback_errors"] == 0
    assert all(_finite_fields(m) for m in out.messages)


@FUZZ
@given(values=st.lists(ANY_FLOAT, min_size=13, max_size=13), sec=STAMP_SEC, nsec=STAMP_NSEC)
def test_vpc_avoider_state_and_feature_inputs(nodes, values, sec, nsec):
    node = nodes["avoider"]
    captured = [
        Captured(node._setpoint),
        Captured(node._thrust),
        Captured(node._path),
        Captured(node._markers),
    ]
    state = Odometry()
    _stamp(state, sec, nsec)
    p, q, v = state.pose.pose.position, state.pose.pose.orientation, state.twist.twist.linear
    p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z = values[:10]
    state.twist.twist.angular.z = values[10]
    node._on_state(state)
    feature = Vector3Stamped()
    _stamp(feature, sec, nsec)
    feature.vector.x, feature.vector.y, feature.vector.z = values[10], values[11], values[12]
    node._on_feature(feature)
    node._control_step()
    assert node.counters["callback_errors"] == 0
    for inbox in captured:
        assert all(_finite_fields(m) for m in inbox.messages)


@FUZZ
@given(values=st.lists(ANY_FLOAT, min_size=12, max_size=12), sec=STAMP_SEC, nsec=STAMP_NSEC)
# Always tried: a good state and setpoint with a negative thrust input (must be rejected, not
# passed on as a negative thrust command).
@example(values=[0.0, 0.0, 0.0, 1.0, 0.2, 0.0, -5.0, 0.2, 0.0, 0.0, 0.0, 0.0], sec=5, nsec=0)
def test_lateral_controller_inputs(nodes, values, sec, nsec):
    node = nodes["lateral"]
    out = Captured(node._command)
    state = Odometry()
    _stamp(state, sec, nsec)
    q, v = state.pose.pose.orientation, state.twist.twist.linear
    q.x, q.y, q.z, q.w, v.x, v.y = values[:6]
    node._on_state(state)
    wrench = WrenchStamped()
    _stamp(wrench, sec, nsec)
    wrench.wrench.force.z = values[6]
    node._on_thrust(wrench)
    setpoint = TwistStamped()
    _stamp(setpoint, sec, nsec)
    setpoint.twist.linear.x, setpoint.twist.linear.y, setpoint.twist.angular.z = values[7:10]
    node._on_setpoint(setpoint)
    assert node.counters["callback_errors"] == 0
    for msg in out.messages:
        thrust, yaw_rate, _pitch, _roll = command_from_joint_state(msg)  # raises on NaN/inf
        assert 0.0 <= thrust <= 2.0 * 0.71 * 9.81 + 1e-9 and abs(yaw_rate) <= 2.0


@FUZZ
@given(values=st.lists(ANY_FLOAT, min_size=16, max_size=16), sec=STAMP_SEC, nsec=STAMP_NSEC)
def test_sphere_projector_inputs(nodes, values, sec, nsec):
    node = nodes["projector"]
    out = Captured(node._feature)
    info = CameraInfo()
    _stamp(info, sec, nsec)
    info.width, info.height = 640, 480
    info.distortion_model = "plumb_bob"
    info.k = [values[0], 0.0, values[1], 0.0, values[2], values[3], 0.0, 0.0, 1.0]
    info.d = [values[4], values[5], 0.0, 0.0, values[6]]
    camera = node._inputs[0]  # the node's one (unnamed) camera
    node._on_info(camera, info)
    imu = Imu()
    _stamp(imu, sec, nsec)
    o = imu.orientation
    o.x, o.y, o.z, o.w = values[7:11]
    node._on_imu(imu)
    detection = PointStamped()
    _stamp(detection, sec, nsec)
    detection.point.x, detection.point.y, detection.point.z = values[11:14]
    node._on_detection(camera, detection)
    assert node.counters["callback_errors"] == 0
    assert all(_finite_fields(m) for m in out.messages)


def _camera_info(focal_px: float, cx: float = 320.0) -> CameraInfo:
    info = CameraInfo()
    info.width, info.height, info.distortion_model = 640, 480, "plumb_bob"
    info.k = [focal_px, 0.0, cx, 0.0, focal_px, 240.0, 0.0, 0.0, 1.0]
    info.d = [0.0] * 5
    return info


def test_sphere_projector_rebuilds_the_camera_only_when_the_calibration_changes(nodes):
    """The CameraInfo sent with every frame is built into a camera model once; a changed
    calibration replaces it, an implausible one never does."""
    node = nodes["projector"]
    camera = node._inputs[0]
    node._on_info(camera, _camera_info(500.0))
    built = camera.camera
    assert built is not None and built.K[0, 0] == 500.0
    node._on_info(camera, _camera_info(500.0))  # the same calibration, a new message
    assert camera.camera is built
    node._on_info(camera, _camera_info(520.0, cx=330.0))  # recalibrated
    assert camera.camera is not built
    assert camera.camera.K[0, 0] == 520.0 and camera.camera.K[0, 2] == 330.0
    rejected = node.counters["camera_info_rejected"]
    node._on_info(camera, _camera_info(math.nan))
    assert node.counters["camera_info_rejected"] == rejected + 1
    assert camera.camera.K[0, 0] == 520.0  # kept
    node._on_info(camera, _camera_info(520.0, cx=330.0))  # back to the one in use: kept
    assert camera.camera.K[0, 0] == 520.0
    node._on_info(camera, _camera_info(520.0, cx=320.0))  # only the principal point moved
    assert camera.camera.K[0, 2] == 320.0
    node._on_info(camera, _camera_info(500.0))  # and back to the first one: rebuilt
    assert camera.camera.K[0, 0] == 500.0
    distorted = _camera_info(500.0)
    distorted.d = [-0.1, 0.01, 0.0, 0.0, 0.0]  # only the distortion changed
    node._on_info(camera, distorted)
    assert camera.camera.distortion[0] == -0.1


def test_node_outputs_carry_no_middleware_event_handlers(nodes):
    """Every handler is a waitable the executor walks on every wake-up (common.py): the
    publishers have none, the subscriptions keep rclpy's incompatible-QoS and -type ones."""
    for name, node in nodes.items():
        publishers, subscriptions = list(node.publishers), list(node.subscriptions)
        assert publishers and subscriptions, name
        assert all(p.event_handlers == [] for p in publishers), name
        assert all(len(s.event_handlers) == 2 for s in subscriptions), name
        assert len(list(node.waitables)) == 2 * len(subscriptions), name

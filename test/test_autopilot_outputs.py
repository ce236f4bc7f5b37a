"""What reaches an autopilot: setpoint frames, normalised thrust, MAVLink as pymavlink reads it."""

from __future__ import annotations

import math
import os
import socket

import numpy as np
import pytest

from spherical_vpc_ros.core.autopilot import (
    BodyVelocity,
    body_to_local_enu,
    body_to_local_ned,
    normalized_thrust,
    quaternion_ned_from_euler,
    velocity_setpoint,
)
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.frames import ned_to_enu
from spherical_vpc_ros.core.mavlink_link import LinkSettings, MavlinkLink


def _rotate(q_wxyz: tuple[float, ...], v: np.ndarray) -> np.ndarray:
    """v rotated by a unit quaternion, written out: v' = v + 2w(u×v) + 2u×(u×v)."""
    w, u = q_wxyz[0], np.asarray(q_wxyz[1:])
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_body_velocity_rotates_into_north_east_down_by_the_heading():
    forward = BodyVelocity(1.0, 0.0, 0.0, 0.0)
    right = BodyVelocity(0.0, 1.0, 0.0, 0.0)
    assert body_to_local_ned(forward, 0.0) == pytest.approx((1.0, 0.0, 0.0))
    assert body_to_local_ned(forward, math.pi / 2) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    assert body_to_local_ned(right, 0.0) == pytest.approx((0.0, 1.0, 0.0))  # right of north
    assert body_to_local_ned(right, math.pi / 2) == pytest.approx((-1.0, 0.0, 0.0), abs=1e-12)


def test_local_enu_setpoint_is_the_ned_one_in_enu_axes_with_yaw_rate_about_up():
    rng = np.random.default_rng(3)
    for _ in range(50):
        f, r, d, w, yaw = rng.uniform(-2, 2, 5)
        command = BodyVelocity(f, r, d, w)
        east, north, up, yaw_rate_up = body_to_local_enu(command, yaw)
        expected = ned_to_enu(np.array(body_to_local_ned(command, yaw)))
        assert (east, north, up) == pytest.approx(tuple(expected))
        assert yaw_rate_up == pytest.approx(-w)
        # the horizontal speed is kept by the rotation
        assert math.hypot(east, north) == pytest.approx(math.hypot(f, r))


def test_body_setpoint_is_flu_and_unknown_frames_are_refused():
    command = BodyVelocity(0.2, 0.1, -0.3, 0.4)
    assert velocity_setpoint(command, "body", 1.0) == pytest.approx((0.2, -0.1, 0.3, -0.4))
    with pytest.raises(ConfigError, match="allowed"):
        velocity_setpoint(command, "map", 0.0)


def test_attitude_quaternion_points_the_nose_where_the_euler_angles_say():
    nose = np.array([1.0, 0.0, 0.0])
    east = _rotate(quaternion_ned_from_euler(0.0, 0.0, math.pi / 2), nose)
    assert east == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    pitched = _rotate(quaternion_ned_from_euler(0.0, 0.1, 0.0), nose)
    assert pitched == pytest.approx([math.cos(0.1), 0.0, -math.sin(0.1)])  # nose up: −down
    right_wing = _rotate(quaternion_ned_from_euler(0.2, 0.0, 0.0), np.array([0.0, 1.0, 0.0]))
    assert right_wing == pytest.approx([0.0, math.cos(0.2), math.sin(0.2)])  # right wing down


def test_normalised_thrust_is_the_hover_throttle_at_m_g_and_clamped():
    assert normalized_thrust(6.965, 6.965, 0.45) == pytest.approx(0.45)
    assert normalized_thrust(2 * 6.965, 6.965, 0.45) == pytest.approx(0.9)
    assert normalized_thrust(10 * 6.965, 6.965, 0.45) == 1.0
    assert normalized_thrust(-1.0, 6.965, 0.45) == 0.0
    with pytest.raises(ConfigError):
        normalized_thrust(math.nan, 6.965, 0.45)


def _receive(sock: socket.socket, count: int) -> list:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    parser = mavutil.mavlink.MAVLink(None)
    messages: list = []
    while len(messages) < count:
        data, _ = sock.recvfrom(4096)
        messages += parser.parse_buffer(data) or []
    return messages


def test_pymavlink_decodes_heartbeat_velocity_and_attitude_with_their_fields():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(5.0)
        port = sock.getsockname()[1]
        link = MavlinkLink(LinkSettings(f"udpout:127.0.0.1:{port}", 7, 191, 1, 1))
        command = BodyVelocity(0.2, -0.1, 0.05, 0.3)
        link.heartbeat()
        link.velocity(command, math.pi / 2, "local_ned")
        link.velocity(command, math.pi / 2, "body_ned")
        link.attitude(0.05, -0.1, 1.0, 0.3, 0.55)
        heartbeat, local, body, attitude = _receive(sock, 4)
        link.close()
    assert heartbeat.get_type() == "HEARTBEAT" and heartbeat.type == 18  # onboard controller
    assert heartbeat.get_srcSystem() == 7 and heartbeat.get_srcComponent() == 191
    assert local.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert local.coordinate_frame == 1 and body.coordinate_frame == 8
    assert local.type_mask == 0b0000_0101_1100_0111  # velocity + yaw rate used, rest ignored
    # heading east: forward 0.2 → east, right −0.1 → north +0.1
    assert (local.vx, local.vy, local.vz) == pytest.approx((0.1, 0.2, 0.05), abs=1e-6)
    assert (body.vx, body.vy, body.vz) == pytest.approx((0.2, -0.1, 0.05), abs=1e-6)
    assert local.yaw_rate == pytest.approx(0.3)
    assert local.target_system == 1 and local.target_component == 1
    assert attitude.get_type() == "SET_ATTITUDE_TARGET"
    assert attitude.thrust == pytest.approx(0.55)
    assert attitude.body_yaw_rate == pytest.approx(0.3)
    assert attitude.type_mask == 3  # roll and pitch rates ignored
    assert tuple(attitude.q) == pytest.approx(quaternion_ned_from_euler(0.05, -0.1, 1.0), abs=1e-6)


def test_link_refuses_bad_frames_and_thrust():
    link = MavlinkLink(LinkSettings("udpout:127.0.0.1:9"))
    with pytest.raises(ConfigError):
        link.velocity(BodyVelocity(0, 0, 0, 0), 0.0, "enu")
    with pytest.raises(ConfigError):
        link.attitude(0, 0, 0, 0, 1.5)
    link.close()

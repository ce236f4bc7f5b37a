"""MAVLink output to PX4 or ArduPilot with pymavlink (ROS-free).

Sends what an offboard/guided-mode autopilot accepts from a companion computer:
``HEARTBEAT`` (MAV_TYPE_ONBOARD_CONTROLLER, so the autopilot sees the link alive),
``SET_POSITION_TARGET_LOCAL_NED`` with velocities and yaw rate only, and
``SET_ATTITUDE_TARGET`` with an attitude quaternion, a yaw rate and normalised thrust.
The frames and masks are written out in :mod:`spherical_vpc_ros.core.autopilot`.

    link = MavlinkLink("udpout:127.0.0.1:14540")     # PX4 SITL's offboard port
    link.velocity(command, yaw, frame="local_ned")
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from spherical_vpc_ros.core.autopilot import (
    ATTITUDE_YAW_RATE_TYPEMASK,
    MAV_FRAME_BODY_NED,
    MAV_FRAME_LOCAL_NED,
    VELOCITY_YAW_RATE_TYPEMASK,
    BodyVelocity,
    body_to_local_ned,
    quaternion_ned_from_euler,
)
from spherical_vpc_ros.core.errors import ConfigError

#: MAVLink velocity frames the link can send in.
VELOCITY_FRAMES = {"local_ned": MAV_FRAME_LOCAL_NED, "body_ned": MAV_FRAME_BODY_NED}


@dataclass(frozen=True)
class LinkSettings:
    """Where to send and as whom (MAV_COMP_ID_ONBOARD_COMPUTER = 191)."""

    url: str = "udpout:127.0.0.1:14540"
    source_system: int = 1
    source_component: int = 191
    target_system: int = 1
    target_component: int = 1


class MavlinkLink:
    """One MAVLink 2 connection (pymavlink's ``common`` dialect)."""

    def __init__(self, settings: LinkSettings) -> None:
        os.environ.setdefault("MAVLINK20", "1")  # read by pymavlink when it loads a dialect
        from pymavlink import mavutil

        self.settings = settings
        self._mavlink = mavutil.mavlink
        try:
            self._connection: Any = mavutil.mavlink_connection(
                settings.url,
                source_system=settings.source_system,
                source_component=settings.source_component,
                dialect="common",
            )
        except Exception as error:  # pymavlink raises bare exceptions for bad URLs
            raise ConfigError(
                f"cannot open MAVLink connection {settings.url!r}: {error}"
            ) from error
        self._started = time.monotonic()
        self.sent = {"heartbeat": 0, "velocity": 0, "attitude": 0}

    def time_boot_ms(self) -> int:
        return int((time.monotonic() - self._started) * 1e3) & 0xFFFFFFFF

    def heartbeat(self) -> None:
        m = self._mavlink
        self._connection.mav.heartbeat_send(
            m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE
        )
        self.sent["heartbeat"] += 1

    def velocity(self, command: BodyVelocity, yaw: float, frame: str) -> None:
        """Velocity + yaw-rate setpoint; ``frame`` 'local_ned' (rotated by ``yaw``) or
        'body_ned' (forward, right, down)."""
        if frame not in VELOCITY_FRAMES:
            raise ConfigError(f"MAVLink velocity frame {frame!r}: allowed {list(VELOCITY_FRAMES)}")
        if frame == "local_ned":
            vx, vy, vz = body_to_local_ned(command, yaw)
        else:
            vx, vy, vz = command.forward, command.right, command.down
        s = self.settings
        self._connection.mav.set_position_target_local_ned_send(
            self.time_boot_ms(),
            s.target_system,
            s.target_component,
            VELOCITY_FRAMES[frame],
            VELOCITY_YAW_RATE_TYPEMASK,
            0.0,
            0.0,
            0.0,
            vx,
            vy,
            vz,
            0.0,
            0.0,
            0.0,
            0.0,
            command.yaw_rate_frd,
        )
        self.sent["velocity"] += 1

    def attitude(
        self, roll: float, pitch: float, yaw: float, yaw_rate_frd: float, thrust: float
    ) -> None:
        """Attitude (FRD in NED), body yaw rate and thrust in [0, 1]."""
        if not 0.0 <= thrust <= 1.0:
            raise ConfigError(f"normalised thrust {thrust} outside [0, 1]")
        s = self.settings
        self._connection.mav.set_attitude_target_send(
            self.time_boot_ms(),
            s.target_system,
            s.target_component,
            ATTITUDE_YAW_RATE_TYPEMASK,
            list(quaternion_ned_from_euler(roll, pitch, yaw)),
            0.0,
            0.0,
            yaw_rate_frd,
            thrust,
        )
        self.sent["attitude"] += 1

    def close(self) -> None:
        self._connection.close()

"""What an autopilot is sent: velocity setpoints in its frame, attitude with normalised thrust.

ROS-free. The avoider's command is (forward speed, lateral speed to the right, down speed,
yaw rate FRD) in the level aircraft frame; autopilots take

* MAVROS ``setpoint_velocity/cmd_vel``: a twist in the *local ENU* frame (x east, y north,
  z up; angular z = yaw rate about up), unless its ``mav_frame`` parameter is set to
  ``BODY_NED`` — then the twist is taken in the body frame (FLU as MAVROS converts it);
* MAVLink ``SET_POSITION_TARGET_LOCAL_NED``: velocities in ``MAV_FRAME_LOCAL_NED`` (north,
  east, down) or ``MAV_FRAME_BODY_NED`` (forward, right, down, rotated by yaw only), yaw rate
  about down;
* MAVLink ``SET_ATTITUDE_TARGET``: an FRD/NED attitude quaternion (w, x, y, z), a body yaw
  rate and thrust normalised to [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.spatial.transform import Rotation

from spherical_vpc_ros.core.errors import ConfigError

#: MAVLink MAV_FRAME values.
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_NED = 8
#: POSITION_TARGET_TYPEMASK: ignore position (1|2|4), acceleration (64|128|256) and yaw
#: (1024): velocities and yaw rate are used.
VELOCITY_YAW_RATE_TYPEMASK = 1 | 2 | 4 | 64 | 128 | 256 | 1024
#: ATTITUDE_TARGET_TYPEMASK: ignore body roll and pitch rates (1|2): attitude, yaw rate and
#: thrust are used.
ATTITUDE_YAW_RATE_TYPEMASK = 1 | 2


@dataclass(frozen=True)
class BodyVelocity:
    """The avoider's velocity command in the level frame (FRD, SI units)."""

    forward: float
    right: float
    down: float
    yaw_rate_frd: float

    @classmethod
    def from_flu(cls, x: float, y: float, z: float, yaw_rate_up: float) -> BodyVelocity:
        """From a ``base_stabilized`` (FLU) twist: the inverse of :func:`body_flu`."""
        return cls(x, -y, -z, -yaw_rate_up)


def body_to_local_ned(command: BodyVelocity, yaw: float) -> tuple[float, float, float]:
    """(north, east, down) velocity for an aircraft heading ``yaw`` (rad, from north to
    east)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (
        command.forward * c - command.right * s,
        command.forward * s + command.right * c,
        command.down,
    )


def body_to_local_enu(command: BodyVelocity, yaw: float) -> tuple[float, float, float, float]:
    """(east, north, up) velocity and yaw rate about up (REP-103, what MAVROS takes)."""
    north, east, down = body_to_local_ned(command, yaw)
    return east, north, -down, -command.yaw_rate_frd


def body_flu(command: BodyVelocity) -> tuple[float, float, float, float]:
    """(forward, left, up) velocity and yaw rate about up (``base_stabilized``, REP-103)."""
    return command.forward, -command.right, -command.down, -command.yaw_rate_frd


SETPOINT_FRAMES = ("body", "local_enu")


def velocity_setpoint(
    command: BodyVelocity, frame: str, yaw: float
) -> tuple[float, float, float, float]:
    """The twist (vx, vy, vz, yaw rate) in ``frame``: 'body' (FLU) or 'local_enu'."""
    if frame == "body":
        return body_flu(command)
    if frame == "local_enu":
        return body_to_local_enu(command, yaw)
    raise ConfigError(f"velocity setpoint frame {frame!r}: allowed {', '.join(SETPOINT_FRAMES)}")


def normalized_thrust(thrust_n: float, hover_thrust_n: float, hover_throttle: float) -> float:
    """Thrust as the autopilot's [0, 1] throttle: linear through (m g ↦ hover_throttle)."""
    if not (hover_thrust_n > 0.0 and 0.0 < hover_throttle < 1.0):
        raise ConfigError("hover thrust must be > 0 and hover throttle in (0, 1)")
    if not math.isfinite(thrust_n):
        raise ConfigError(f"thrust {thrust_n} is not finite")
    return min(1.0, max(0.0, hover_throttle * thrust_n / hover_thrust_n))


def quaternion_ned_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """(w, x, y, z) of the FRD body in NED for Z-Y-X Euler angles (MAVLink's order)."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    return float(w), float(x), float(y), float(z)

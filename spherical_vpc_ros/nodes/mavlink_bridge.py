"""``mavlink_bridge``: the avoider's commands straight to PX4 or ArduPilot over MAVLink.

An alternative to MAVROS (pymavlink, UDP or serial: any pymavlink URL in ``url``).

Subscribes
    ``vpc/setpoint`` (geometry_msgs/TwistStamped, FLU ``base_stabilized``): velocity and
    yaw-rate command, sent as ``SET_POSITION_TARGET_LOCAL_NED`` (``output: velocity``) in
    ``velocity_frame``: ``local_ned`` (rotated by the estimated yaw) or ``body_ned``.
    ``autopilot/command`` (sensor_msgs/JointState from ``lateral_controller``): attitude and
    thrust, sent as ``SET_ATTITUDE_TARGET`` (``output: attitude``) with thrust normalised
    through ``hover_throttle`` at m g.
    ``state`` (nav_msgs/Odometry): the estimated yaw (for ``local_ned`` and the attitude).
Sends ``HEARTBEAT`` (MAV_TYPE_ONBOARD_CONTROLLER) at ``heartbeat_hz`` always, and a setpoint
for every command received while the inputs are fresh (``input_timeout_s``): when they stop,
setpoints stop, so the autopilot's offboard-loss failsafe acts. ``/diagnostics`` 1 Hz.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from spherical_vpc_ros.core.autopilot import BodyVelocity, normalized_thrust
from spherical_vpc_ros.core.errors import ConfigError, GeometryError
from spherical_vpc_ros.core.health import HealthMonitor
from spherical_vpc_ros.core.mavlink_link import VELOCITY_FRAMES, LinkSettings, MavlinkLink
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG, hover_thrust_n
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    SENSOR_QOS,
    NodeWithoutPublisherEvents,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    log_startup,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.conversions import command_from_joint_state, state_from_odometry
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters

SPECS = [
    ParamSpec("url", "udpout:127.0.0.1:14540", "pymavlink connection URL", read_only=True),
    ParamSpec("source_system", 1, "our MAVLink system id", "", 1, 255, read_only=True),
    ParamSpec("source_component", 191, "our component id (onboard computer)", "", 1, 255, True),
    ParamSpec("target_system", 1, "the autopilot's system id", "", 1, 255, read_only=True),
    ParamSpec("target_component", 1, "the autopilot's component id", "", 0, 255, True),
    ParamSpec("output", "velocity", "'velocity' (SET_POSITION_TARGET_LOCAL_NED) or 'attitude'"),
    ParamSpec("velocity_frame", "local_ned", "'local_ned' or 'body_ned'"),
    ParamSpec("heartbeat_hz", 1.0, "HEARTBEAT rate", "Hz", 0.2, 50.0, read_only=True),
    ParamSpec("input_timeout_s", 0.5, "older inputs stop the setpoints", "s", 0.01, 10.0),
    ParamSpec("hover_throttle", 0.5, "normalised thrust that holds m g", "", 0.05, 0.95),
    ParamSpec("mass_kg", DEFAULT_MASS_KG, "mass m (hover thrust m g)", "kg", 0.01, 100.0),
    ParamSpec("gravity_mps2", DEFAULT_GRAVITY_MPS2, "gravity g", "m/s^2", 1.0, 20.0),
]


def _check(values: dict[str, Any]) -> str | None:
    if values["output"] not in ("velocity", "attitude"):
        return f"output = {values['output']!r}: allowed 'velocity' or 'attitude'"
    if values["velocity_frame"] not in VELOCITY_FRAMES:
        return f"velocity_frame = {values['velocity_frame']!r}: allowed {list(VELOCITY_FRAMES)}"
    return None


class MavlinkBridgeNode(NodeWithoutPublisherEvents):
    """Thin adapter around :class:`MavlinkLink`."""

    def __init__(self) -> None:
        super().__init__("mavlink_bridge")
        self._values = declare_parameters(self, SPECS)
        reason = _check(self._values)
        if reason is not None:
            raise ConfigError(f"mavlink_bridge: {reason}")
        self.unknown_parameters = unknown_parameters(self)
        v = self._values
        self.link = MavlinkLink(
            LinkSettings(
                str(v["url"]),
                int(v["source_system"]),
                int(v["source_component"]),
                int(v["target_system"]),
                int(v["target_component"]),
            )
        )
        self._yaw: tuple[float, float] | None = None  # (receipt monotonic s, yaw)
        self.counters = {"setpoints": 0, "sent": 0, "stale": 0, "rejected": 0}
        self.health = HealthMonitor()
        self.health.add_event("commands not sent (stale heading)")
        self.health.add_event("rejected commands")
        self.create_subscription(
            TwistStamped,
            "vpc/setpoint",
            guarded(self, self._on_setpoint, self.counters),
            COMMAND_QOS,
        )
        self.create_subscription(
            JointState,
            "autopilot/command",
            guarded(self, self._on_attitude, self.counters),
            COMMAND_QOS,
        )
        self.create_subscription(
            Odometry, "state", guarded(self, self._on_state, self.counters), SENSOR_QOS
        )
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.create_timer(
            1.0 / float(v["heartbeat_hz"]), guarded(self, self.link.heartbeat, self.counters)
        )
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self.link.heartbeat()
        log_startup(
            self,
            f"MAVLink to {v['url']} ({v['output']}, {v['velocity_frame']}), heartbeat "
            f"{v['heartbeat_hz']} Hz",
        )

    def _fresh_yaw(self) -> float | None:
        if self._yaw is None:
            return None
        received, yaw = self._yaw
        return (
            yaw if time.monotonic() - received <= float(self._values["input_timeout_s"]) else None
        )

    def _on_state(self, msg: Odometry) -> None:
        try:
            self._yaw = (time.monotonic(), state_from_odometry(msg).yaw)
        except GeometryError:
            self.counters["rejected"] += 1

    def _on_setpoint(self, msg: TwistStamped) -> None:
        if self._values["output"] != "velocity":
            return
        self.counters["setpoints"] += 1
        t = msg.twist
        values = (t.linear.x, t.linear.y, t.linear.z, t.angular.z)
        yaw = self._fresh_yaw()
        if not all(math.isfinite(x) for x in values):
            self.counters["rejected"] += 1
            return
        if yaw is None and self._values["velocity_frame"] == "local_ned":
            self.counters["stale"] += 1  # no heading to rotate by: send nothing
            return
        command = BodyVelocity.from_flu(t.linear.x, t.linear.y, t.linear.z, t.angular.z)
        self.link.velocity(command, yaw or 0.0, str(self._values["velocity_frame"]))
        self.counters["sent"] += 1

    def _on_attitude(self, msg: JointState) -> None:
        if self._values["output"] != "attitude":
            return
        self.counters["setpoints"] += 1
        yaw = self._fresh_yaw()
        if yaw is None:
            self.counters["stale"] += 1
            return
        try:
            thrust_n, yaw_rate_frd, pitch, roll = command_from_joint_state(msg)
            hover = hover_thrust_n(
                float(self._values["mass_kg"]), float(self._values["gravity_mps2"])
            )
            thrust = normalized_thrust(thrust_n, hover, float(self._values["hover_throttle"]))
        except (GeometryError, ConfigError, ValueError) as error:
            self.counters["rejected"] += 1
            self.get_logger().warning(f"command rejected: {error}", throttle_duration_sec=1.0)
            return
        self.link.attitude(roll, pitch, yaw, yaw_rate_frd, thrust)
        self.counters["sent"] += 1

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        self.health.counted("commands not sent (stale heading)", self.counters["stale"], now)
        self.health.counted("rejected commands", self.counters["rejected"], now)
        level, cause = self.health.assess(now)
        values = {
            **self.counters,
            **{f"mavlink_{k}": n for k, n in self.link.sent.items()},
            "unknown_parameters": ",".join(self.unknown_parameters) or "none",
        }
        self._diagnostics.publish(
            diagnostic_array(self, "mavlink", level, cause or str(self._values["url"]), values)
        )

    def destroy_node(self) -> None:
        self.link.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros mavlink_bridge``)."""
    sys.exit(spin_node(MavlinkBridgeNode, args))


if __name__ == "__main__":
    main()

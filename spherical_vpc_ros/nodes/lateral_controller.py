"""``lateral_controller``: state + VPC setpoint → the autopilot command û (LQRI, eqs. 12–13).

Subscribes ``state`` (nav_msgs/Odometry), ``vpc/setpoint`` (geometry_msgs/TwistStamped:
forward/lateral speed references, yaw-rate command) and ``vpc/thrust``
(geometry_msgs/WrenchStamped, force.z = u_T). On each setpoint it runs the two LQRIs and
publishes ``autopilot/command`` (sensor_msgs/JointState, names ``thrust_n``,
``yaw_rate_radps``, ``pitch_rad``, ``roll_rad`` in ``position``; FRD aircraft convention,
thrust tilt-compensated by 1/(cos φ cos θ)). A state or thrust older than
``input_timeout_s`` gives level attitude, zero yaw rate and hover thrust (counted). A thrust
input outside [0, ``max_thrust_ratio`` m g] is rejected (counted); the yaw-rate setpoint is
clamped to ±``max_yaw_rate_radps`` and the output thrust to [0, ``max_thrust_ratio`` m g]
(counted), so what reaches the autopilot is always finite and inside its envelope.
"""

from __future__ import annotations

import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.lqri import LateralController, LqriSettings, autopilot_command
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG, hover_thrust_n
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    SENSOR_QOS,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    spin_node,
)
from spherical_vpc_ros.nodes.conversions import (
    command_to_joint_state,
    stamp_to_seconds,
    state_from_odometry,
)
from spherical_vpc_ros.nodes.params import (
    Doc,
    ParamSpec,
    dataclass_specs,
    declare_parameters,
    declare_settings,
    install_validator,
)

DOCS: dict[str, Doc] = {
    "q_velocity": ("(s/m)^2", "LQR weight on (v − v_ref)^2", 1e-9, 1e6),
    "q_integral": ("1/m^2", "LQR weight on the integral state", 1e-12, 1e6),
    "r_command": ("1/rad^2", "LQR weight on the tilt command", 1e-9, 1e6),
    "max_tilt_rad": ("rad", "pitch/roll command limit (anti-windup engages there)", 0.01, 1.0),
    "sample_time_s": ("s", "controller sample time (the VPC's Ts)", 1e-3, 1.0),
}
NODE_SPECS = [
    ParamSpec("mass_kg", DEFAULT_MASS_KG, "mass (hover thrust = m g)", "kg", 0.01, 100.0),
    ParamSpec("gravity_mps2", DEFAULT_GRAVITY_MPS2, "gravity", "m/s^2", 1.0, 20.0),
    ParamSpec(
        "input_timeout_s", 0.2, "older state/thrust triggers the level hold", "s", 0.01, 10.0
    ),
    ParamSpec(
        "max_thrust_ratio", 2.0, "thrust input/output limit as a multiple of m g", "", 1.0, 5.0
    ),
    ParamSpec("max_yaw_rate_radps", 2.0, "yaw-rate command limit", "rad/s", 0.01, 20.0),
]


def lqri_specs() -> list[ParamSpec]:
    """Parameter schema of the LQRI settings."""
    return dataclass_specs(LqriSettings(), DOCS, prefix="lqri.")


class LateralControllerNode(Node):
    """Thin adapter around :class:`LateralController`."""

    def __init__(self) -> None:
        super().__init__("lateral_controller")
        self._options: dict[str, Any] = declare_parameters(self, NODE_SPECS)
        self._build(declare_settings(self, lqri_specs(), LqriSettings, "lqri.", self._build))
        install_validator(self, NODE_SPECS, lambda _v: None, self._options.update)
        self._state: AircraftState | None = None
        self._thrust: tuple[float, float] | None = None  # (stamp, N)
        self.counters = {
            "setpoints": 0,
            "commands": 0,
            "held": 0,
            "rejected": 0,
            "clamped": 0,
        }
        self._command = self.create_publisher(JointState, "autopilot/command", COMMAND_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.create_subscription(
            Odometry, "state", guarded(self, self._on_state, self.counters), SENSOR_QOS
        )
        self.create_subscription(
            WrenchStamped, "vpc/thrust", guarded(self, self._on_thrust, self.counters), COMMAND_QOS
        )
        self.create_subscription(
            TwistStamped,
            "vpc/setpoint",
            guarded(self, self._on_setpoint, self.counters),
            COMMAND_QOS,
        )
        diagnostics_timer(self, self._publish_diagnostics, self.counters)

    def _build(self, settings: LqriSettings) -> None:
        self.controller = LateralController(
            settings,
            mass_kg=float(self._options["mass_kg"]),
            gravity_mps2=float(self._options["gravity_mps2"]),
        )

    def _on_state(self, msg: Odometry) -> None:
        try:
            self._state = state_from_odometry(msg)
        except GeometryError:
            self.counters["rejected"] += 1

    def _hover_thrust(self) -> float:
        return hover_thrust_n(
            float(self._options["mass_kg"]), float(self._options["gravity_mps2"])
        )

    def _max_thrust(self) -> float:
        return float(self._options["max_thrust_ratio"]) * self._hover_thrust()

    def _on_thrust(self, msg: WrenchStamped) -> None:
        thrust = float(msg.wrench.force.z)
        if 0.0 <= thrust <= self._max_thrust():  # NaN fails too
            self._thrust = (stamp_to_seconds(msg.header.stamp), thrust)
        else:
            self.counters["rejected"] += 1
            self.get_logger().warning(
                f"thrust input {thrust} N rejected: outside [0, {self._max_thrust():.2f}] N",
                throttle_duration_sec=1.0,
            )

    def _on_setpoint(self, msg: TwistStamped) -> None:
        self.counters["setpoints"] += 1
        setpoint = (msg.twist.linear.x, -msg.twist.linear.y, -msg.twist.angular.z)  # → FRD
        command = autopilot_command(
            self.controller,
            stamp_to_seconds(msg.header.stamp),
            setpoint,
            self._state,
            self._thrust,
            hover_thrust_n=self._hover_thrust(),
            max_thrust_n=self._max_thrust(),
            max_yaw_rate=float(self._options["max_yaw_rate_radps"]),
            input_timeout_s=float(self._options["input_timeout_s"]),
        )
        self.counters["clamped"] += command.clamped
        self.counters["held" if command.held else "commands"] += 1
        self._command.publish(
            command_to_joint_state(
                command.thrust_n,
                command.yaw_rate_frd,
                command.pitch,
                command.roll,
                msg.header.stamp,
            )
        )

    def _publish_diagnostics(self) -> None:
        bad = self.counters["held"] + self.counters["rejected"] + self.counters["callback_errors"]
        level = DiagnosticStatus.OK if bad == 0 else DiagnosticStatus.WARN
        self._diagnostics.publish(
            diagnostic_array(self, "lqri", level, "running", dict(self.counters))
        )


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros lateral_controller``)."""
    sys.exit(spin_node(LateralControllerNode, args))


if __name__ == "__main__":
    main()

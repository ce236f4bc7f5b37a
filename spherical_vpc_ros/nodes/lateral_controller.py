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

It also publishes ``autopilot/attitude_target`` (geometry_msgs/PoseStamped, frame
``world_frame_id``): the commanded roll and pitch with the estimated yaw as a REP-103 (ENU/
FLU) orientation — what MAVROS ``setpoint_attitude/attitude`` takes.

Managed like ``vpc_avoider`` (:mod:`.managed`): lifecycle, ``~/enable``, ``lateral/status``.
A stale state or thrust, ``on_stale_input``: ``hold`` (level hover command, the simulation
default) or ``stop`` (nothing: the autopilot's failsafe acts). The vehicle it was given
(``mass_kg``, ``gravity_mps2``, ``lqri.sample_time_s``) is checked against the avoider's
(latched ``vpc/provenance_inputs``): if they disagree it commands nothing and reports ERROR.
"""

from __future__ import annotations

import sys
from typing import Any

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from spherical_vpc_ros.core.autopilot import BodyVelocity
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import enu_quaternion_from_euler_ned
from spherical_vpc_ros.core.health import HealthMonitor, Level
from spherical_vpc_ros.core.lqri import LateralController, LqriSettings, autopilot_command
from spherical_vpc_ros.core.state import AircraftState
from spherical_vpc_ros.core.vehicle import DEFAULT_GRAVITY_MPS2, DEFAULT_MASS_KG, hover_thrust_n
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    LATCHED_QOS,
    SENSOR_QOS,
    clock_seconds,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    log_startup,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.conversions import (
    command_to_joint_state,
    stamp_to_seconds,
    state_from_odometry,
)
from spherical_vpc_ros.nodes.managed import MANAGED_SPECS, STALE_ACTIONS, ManagedCommandNode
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
    "reference_time_constant_s": (
        "s",
        "reference model a new speed reference is flown along (with feed-forward); 0: a step",
        0.0,
        10.0,
    ),
    "feedforward_tilt_fraction": (
        "",
        "share of max_tilt_rad the reference model's acceleration may take",
        0.01,
        1.0,
    ),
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
    ParamSpec(
        "on_stale_input",
        "hold",
        "stale state/thrust: 'hold' (level hover command) or 'stop' (no command)",
    ),
    ParamSpec("world_frame_id", "odom", "frame of autopilot/attitude_target"),
    ParamSpec(
        "expected_setpoint_hz", 25.0, "setpoint rate below half of this is degraded", "Hz", 0, 1e4
    ),
    ParamSpec(
        "health_window_s", 5.0, "faults this recent make the node degraded", "s", 0.1, 600.0
    ),
    *MANAGED_SPECS,
]

#: Vehicle parameters that must agree with the avoider's (theirs, ours).
SHARED_VEHICLE = {
    ("model", "mass_kg"): "mass_kg",
    ("model", "gravity_mps2"): "gravity_mps2",
    ("solver", "sample_time_s"): "lqri.sample_time_s",
}


def _check_options(values: dict[str, Any]) -> str | None:
    if values.get("on_stale_input") not in STALE_ACTIONS:
        return f"on_stale_input = {values.get('on_stale_input')!r}: allowed 'hold' or 'stop'"
    return None


def lqri_specs() -> list[ParamSpec]:
    """Parameter schema of the LQRI settings."""
    return dataclass_specs(LqriSettings(), DOCS, prefix="lqri.")


class LateralControllerNode(ManagedCommandNode):
    """Thin adapter around :class:`LateralController`, managed (:mod:`.managed`)."""

    def __init__(self) -> None:
        super().__init__("lateral_controller")
        self._options: dict[str, Any] = declare_parameters(self, NODE_SPECS)
        reason = _check_options(self._options)
        if reason is not None:
            raise ValueError(f"invalid parameters: {reason}")
        self._lqri = declare_settings(self, lqri_specs(), LqriSettings, "lqri.", self._build)
        self._build(self._lqri)
        install_validator(self, NODE_SPECS, _check_options, self._options.update)
        self.unknown_parameters = unknown_parameters(self)
        self._state: AircraftState | None = None
        self._thrust: tuple[float, float] | None = None  # (stamp, N)
        self._vehicle_mismatch = ""
        self.counters = {
            "setpoints": 0,
            "commands": 0,
            "held": 0,
            "rejected": 0,
            "clamped": 0,
            "stopped": 0,
            "suppressed": 0,
        }
        window = float(self._options["health_window_s"])
        self.health = HealthMonitor()
        self.health.add_input("setpoint", float(self._options["expected_setpoint_hz"]))
        self.health.add_input("state", 0.0)
        for fault in ("held commands", "rejected inputs", "callback errors"):
            self.health.add_event(fault, window_s=window)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self._start_management(self._options, "lateral/status")
        log_startup(
            self,
            f"lifecycle {self.lifecycle_name()}, enabled {self._enabled}, m = "
            f"{self._options['mass_kg']} kg, Ts = {self._lqri.sample_time_s} s, stale input → "
            f"{self._options['on_stale_input']}",
        )

    def _build(self, settings: LqriSettings) -> None:
        self._lqri = settings
        self.controller = LateralController(
            settings,
            mass_kg=float(self._options["mass_kg"]),
            gravity_mps2=float(self._options["gravity_mps2"]),
        )

    def _configure(self) -> list[Any]:
        self._command = self.create_publisher(JointState, "autopilot/command", COMMAND_QOS)
        self._attitude = self.create_publisher(
            PoseStamped, "autopilot/attitude_target", COMMAND_QOS
        )
        return [
            self._command,
            self._attitude,
            self.create_subscription(
                Odometry, "state", guarded(self, self._on_state, self.counters), SENSOR_QOS
            ),
            self.create_subscription(
                WrenchStamped,
                "vpc/thrust",
                guarded(self, self._on_thrust, self.counters),
                COMMAND_QOS,
            ),
            self.create_subscription(
                TwistStamped,
                "vpc/setpoint",
                guarded(self, self._on_setpoint, self.counters),
                COMMAND_QOS,
            ),
            self.create_subscription(
                String,
                "vpc/provenance_inputs",
                guarded(self, self._on_avoider_settings, self.counters),
                LATCHED_QOS,
            ),
        ]

    def _on_activated(self) -> None:
        self._build(self._lqri)  # integrators start from zero

    def _on_avoider_settings(self, msg: String) -> None:
        """Refuse to command with a vehicle that disagrees with the avoider's."""
        settings = yaml.safe_load(msg.data)["settings"]
        ours = {**self._options, **{f"lqri.{k}": v for k, v in vars(self._lqri).items()}}
        wrong = [
            f"{section}.{name} = {settings[section][name]} vs {mine} = {ours[mine]}"
            for (section, name), mine in SHARED_VEHICLE.items()
            if abs(float(settings[section][name]) - float(ours[mine])) > 1e-9
        ]
        self._vehicle_mismatch = "; ".join(wrong)
        if wrong:
            self.get_logger().error(
                f"vehicle disagrees with vpc_avoider, no commands: {self._vehicle_mismatch}"
            )

    def _on_state(self, msg: Odometry) -> None:
        try:
            self._state = state_from_odometry(msg)
        except GeometryError:
            self.counters["rejected"] += 1
            return
        now = clock_seconds(self)
        if now is not None:
            self.health.received("state", now)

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
        now = clock_seconds(self)
        if now is not None:
            self.health.received("setpoint", now)
        if not self.commanding() or self._vehicle_mismatch:
            self.counters["suppressed"] += 1
            return
        t = msg.twist
        frd = BodyVelocity.from_flu(t.linear.x, t.linear.y, t.linear.z, t.angular.z)
        setpoint = (frd.forward, frd.right, frd.yaw_rate_frd)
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
        if command.held and self._options["on_stale_input"] == "stop":
            self.counters["stopped"] += 1
            return
        self._command.publish(
            command_to_joint_state(
                command.thrust_n,
                command.yaw_rate_frd,
                command.pitch,
                command.roll,
                msg.header.stamp,
            )
        )
        yaw = self._state.yaw if self._state is not None else 0.0
        target = PoseStamped()
        target.header.stamp = msg.header.stamp
        target.header.frame_id = str(self._options["world_frame_id"])
        q = enu_quaternion_from_euler_ned(command.roll, command.pitch, yaw)
        o = target.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in q)
        self._attitude.publish(target)

    def _assess(self) -> tuple[Level, str]:
        if self._configure_error:
            return Level.ERROR, f"configure failed: {self._configure_error}"
        if self._vehicle_mismatch:
            return Level.ERROR, f"vehicle disagrees with vpc_avoider: {self._vehicle_mismatch}"
        faults = {
            "held commands": self.counters["held"],
            "rejected inputs": self.counters["rejected"],
            "callback errors": self.counters["callback_errors"],
        }
        return self._assess_inputs(self.health, faults)

    def _publish_diagnostics(self) -> None:
        level, cause = self._assess()
        self.publish_status(level)
        now = clock_seconds(self) or 0.0
        values = {
            **self.counters,
            **self.management_values(),
            "unknown_parameters": ",".join(self.unknown_parameters) or "none",
            **self.health.values(now),
        }
        self._diagnostics.publish(
            diagnostic_array(self, "lqri", level, cause or self.lifecycle_name(), values)
        )


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros lateral_controller``)."""
    sys.exit(spin_node(LateralControllerNode, args))


if __name__ == "__main__":
    main()

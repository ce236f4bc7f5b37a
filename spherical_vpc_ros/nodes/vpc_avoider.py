"""``vpc_avoider``: de-rotated feature + estimated state → VPC commands (paper §IV).

Subscribes
    ``feature`` (geometry_msgs/Vector3Stamped, sensor QoS): unit line of sight to the
    object in ``base_stabilized`` (FLU, roll/pitch removed).
    ``state`` (nav_msgs/Odometry, sensor QoS): estimated pose (ENU) and level-frame twist.
Publishes (each control period Ts, on the node's clock — sim time when ``use_sim_time``)
    ``vpc/setpoint`` (geometry_msgs/TwistStamped): forward/lateral speed references (m/s,
    FLU ``base_stabilized``) and yaw-rate command (rad/s about ENU z, up).
    ``vpc/thrust`` (geometry_msgs/WrenchStamped): thrust command u_T (N) as force.z, FLU.
    ``vpc/cost`` (std_msgs/Float64): J_OPT (NaN outside AVOID).
    ``vpc/solve_time_ms`` (std_msgs/Float64): VPC solve time of the step (ms), when solved.
    ``vpc/mode`` (std_msgs/String, latched): cruise | avoid | hold | resume.
    ``vpc/input_stamp`` (std_msgs/Header): stamp of the image whose feature the command used
    (for end-to-end latency).
    ``vpc/provenance`` (std_msgs/Int64MultiArray), every control step: what the step's
    command depends on, for exact replay (``bag.replay avoider``): [step, step time ns,
    stamp ns of the state used (−1: none, safe hold), stamp ns of the feature held (−1:
    none), settings revision].
    ``vpc/provenance_inputs`` (std_msgs/String, latched; again on every parameter change):
    YAML with the resolved state and feature topics and the VPC settings of each revision.
    ``vpc/predicted_path`` (nav_msgs/Path, ``world_frame_id``): the predicted flight over the
    horizon, dead-reckoned from the predicted headings and vertical speeds at the forward
    speed (the VPC state holds no position); orientation = predicted yaw.
    ``vpc/markers`` (visualization_msgs/MarkerArray, ``world_frame_id``): the measured
    object bearing (arrow, ``marker_bearing_length_m`` long: the range is unknown; orange
    while predicted through a dropout), the reference bearing s* while avoiding (green),
    and the predicted path (blue line strip); each expires after ``marker_lifetime_s``.
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz.
    ``autopilot/velocity_setpoint`` (geometry_msgs/TwistStamped): the same velocity command
    for an autopilot, in ``velocity_setpoint_frame``: ``body`` (FLU ``base_stabilized``) or
    ``local_enu`` (rotated by the estimated yaw into ENU, frame ``world_frame_id``: what
    MAVROS ``setpoint_velocity/cmd_vel`` takes with its default ``mav_frame``).
    ``vpc/status`` (std_msgs/String, latched, again every second): unconfigured | ready
    (configured, no command output: inactive or disabled) | active | degraded (active with
    an input stale, slow or rejected, or the solver failing) | failed.

Managed (``rclpy.lifecycle``): *configure* builds or loads the compiled solver and creates
the topics, *activate* starts command output, *deactivate* stops it (nothing is published
on the command topics while inactive), *cleanup* releases them. ``autostart`` takes the node
to ``active`` (simulation), ``inactive`` (configured and ready, onboard) or leaves it
``unconfigured``. ``~/enable`` (std_srvs/SetBool) is the operator's switch on top: disabled,
nothing is commanded either.

Stale state (older than ``state_timeout_s``) or none, ``on_stale_state``: ``hold`` sends a
safe hold command (hover thrust, zero yaw rate, zero speed references; the simulation
default), ``stop`` sends nothing, so that the autopilot's own offboard-loss failsafe acts
(the onboard default). Either way it is counted, and ``vpc/status`` says degraded.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from typing import Any

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64, Header, Int64MultiArray, MultiArrayDimension, String
from visualization_msgs.msg import Marker, MarkerArray

from spherical_vpc_ros.core.autopilot import SETPOINT_FRAMES, BodyVelocity, velocity_setpoint
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.frames import enu_quaternion_from_euler_ned
from spherical_vpc_ros.core.health import HealthMonitor, Level
from spherical_vpc_ros.core.state import AircraftState, FeatureMeasurement
from spherical_vpc_ros.core.types import FloatArray
from spherical_vpc_ros.core.vpc.avoider import AvoiderOutput, VpcAvoider
from spherical_vpc_ros.core.vpc.prediction import level_bearing_to_world, predicted_positions
from spherical_vpc_ros.nodes import markers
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
    waiting_for_clock,
)
from spherical_vpc_ros.nodes.conversions import (
    feature_from_msg,
    seconds_to_stamp,
    stamp_nanoseconds,
    state_from_odometry,
)
from spherical_vpc_ros.nodes.managed import (
    AUTOSTART,
    MANAGED_SPECS,
    STALE_ACTIONS,
    ManagedCommandNode,
)
from spherical_vpc_ros.nodes.params import ParamSpec, declare_parameters, install_validator
from spherical_vpc_ros.nodes.vpc_avoider_schema import (
    settings_from_parameters,
    validation_error,
    vpc_parameter_specs,
)

NODE_SPECS = [
    ParamSpec(
        "state_timeout_s", 0.2, "state older than this triggers the safe hold", "s", 0.01, 10.0
    ),
    ParamSpec("frame_id", "base_stabilized", "frame of the published setpoints"),
    ParamSpec("world_frame_id", "odom", "frame of the predicted path"),
    ParamSpec("publish_markers", True, "publish vpc/markers for RViz"),
    ParamSpec(
        "marker_bearing_length_m",
        2.0,
        "drawn length of the bearing arrows (the range is unknown)",
        "m",
        0.01,
        100.0,
    ),
    ParamSpec(
        "marker_lifetime_s", 0.5, "markers not refreshed for this long vanish", "s", 0.01, 60.0
    ),
    ParamSpec(
        "control_trigger",
        "timer",
        "'timer' (every Ts) or 'feature' (also on each feature, for the lowest latency)",
    ),
    ParamSpec(
        "on_stale_state",
        "hold",
        "stale or no state: 'hold' (hover-hold command) or 'stop' (no command: the "
        "autopilot's failsafe acts)",
    ),
    ParamSpec(
        "velocity_setpoint_frame",
        "body",
        "frame of autopilot/velocity_setpoint: 'body' (FLU) or 'local_enu' (MAVROS cmd_vel)",
    ),
    ParamSpec(
        "expected_state_hz", 20.0, "state rate below half of this is degraded", "Hz", 0.0, 1e4
    ),
    ParamSpec(
        "health_window_s",
        5.0,
        "faults (rejections, solver failures, stale steps) this recent make the node degraded",
        "s",
        0.1,
        600.0,
    ),
]
NODE_SPECS += MANAGED_SPECS


#: Labels of the ``vpc/provenance`` entries (the layout's one dimension label).
PROVENANCE_FIELDS = "step,step_time_ns,state_stamp_ns,feature_stamp_ns,settings_revision"


def _check_node_values(values: dict[str, Any]) -> str | None:
    allowed = {
        "control_trigger": ("timer", "feature"),
        "autostart": AUTOSTART,
        "on_stale_state": STALE_ACTIONS,
        "velocity_setpoint_frame": SETPOINT_FRAMES,
    }
    for name, choices in allowed.items():
        if values.get(name) not in choices:
            return f"{name} = {values.get(name)!r}: allowed {', '.join(map(repr, choices))}"
    return None


class VpcAvoiderNode(ManagedCommandNode):
    """Thin adapter around :class:`VpcAvoider`, managed (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("vpc_avoider")
        self._vpc_specs = vpc_parameter_specs()
        values = declare_parameters(self, self._vpc_specs)
        self._node_values = declare_parameters(self, NODE_SPECS)
        reason = validation_error(values) or _check_node_values(self._node_values)
        if reason is not None:
            raise ValueError(f"invalid parameters: {reason}")
        self.unknown_parameters = unknown_parameters(self)
        self.settings = settings_from_parameters(values)
        self.avoider: VpcAvoider | None = None  # built by configure
        self._revision = 0  # settings revision, counted up on every accepted change
        install_validator(self, self._vpc_specs, validation_error, self._apply)
        install_validator(self, NODE_SPECS, _check_node_values, self._node_values.update)
        self._state: AircraftState | None = None
        self._feature: FeatureMeasurement | None = None
        self._state_stamp_ns = -1  # exact header stamps of the held inputs (provenance)
        self._feature_stamp_ns = -1
        self.counters = {
            "features": 0,
            "features_rejected": 0,
            "states": 0,
            "states_rejected": 0,
            "stale_state_steps": 0,
            "steps": 0,
            "unplottable_plans": 0,
            "commands_suppressed": 0,
            "slow_solves": 0,  # solves that took longer than Ts (the control period)
        }
        window = float(self._node_values["health_window_s"])
        self.health = HealthMonitor()
        self.health.add_input("state", float(self._node_values["expected_state_hz"]))
        self.health.add_input("feature", 0.0)  # no object, no feature: never judged
        for fault in ("rejected inputs", "solver failures", "stale-state steps", "slow solves"):
            self.health.add_event(fault, window_s=window)
        self.health.add_event("callback errors", window_s=window)
        self._last_mode = ""
        self._last_step = -float("inf")
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self._start_management(self._node_values, "vpc/status")
        log_startup(
            self,
            f"lifecycle {self.lifecycle_name()}, enabled {self._enabled}, N = "
            f"{self.settings.solver.horizon}, Ts = {self.settings.solver.sample_time_s} s, "
            f"stale state → {self._node_values['on_stale_state']}, velocity setpoint "
            f"{self._node_values['velocity_setpoint_frame']}",
        )

    # ------------------------------------------------------------ lifecycle
    def _configure(self) -> list[Any]:
        self.avoider = VpcAvoider(self.settings)  # builds/loads the compiled solver once
        self._feature_sub = self.create_subscription(
            Vector3Stamped, "feature", guarded(self, self._on_feature, self.counters), SENSOR_QOS
        )
        self._state_sub = self.create_subscription(
            Odometry, "state", guarded(self, self._on_state, self.counters), SENSOR_QOS
        )
        self._setpoint = self.create_publisher(TwistStamped, "vpc/setpoint", COMMAND_QOS)
        self._velocity = self.create_publisher(
            TwistStamped, "autopilot/velocity_setpoint", COMMAND_QOS
        )
        self._thrust = self.create_publisher(WrenchStamped, "vpc/thrust", COMMAND_QOS)
        self._cost = self.create_publisher(Float64, "vpc/cost", COMMAND_QOS)
        self._mode = self.create_publisher(String, "vpc/mode", LATCHED_QOS)
        self._path = self.create_publisher(Path, "vpc/predicted_path", COMMAND_QOS)
        self._markers = self.create_publisher(MarkerArray, "vpc/markers", COMMAND_QOS)
        self._input_stamp = self.create_publisher(Header, "vpc/input_stamp", COMMAND_QOS)
        self._solve_time = self.create_publisher(Float64, "vpc/solve_time_ms", COMMAND_QOS)
        self._provenance = self.create_publisher(Int64MultiArray, "vpc/provenance", COMMAND_QOS)
        self._provenance_inputs = self.create_publisher(
            String, "vpc/provenance_inputs", LATCHED_QOS
        )
        timer = self.create_timer(
            self.settings.solver.sample_time_s, guarded(self, self._on_timer, self.counters)
        )
        self._publish_provenance_inputs()
        self.get_logger().info(f"VPC ready (compiled: {self.avoider.solver.compiled})")
        return [
            self._feature_sub,
            self._state_sub,
            self._setpoint,
            self._velocity,
            self._thrust,
            self._cost,
            self._mode,
            self._path,
            self._markers,
            self._input_stamp,
            self._solve_time,
            self._provenance,
            self._provenance_inputs,
            timer,
        ]

    def _on_activated(self) -> None:
        assert self.avoider is not None
        # A fresh state machine (same compiled solver): nothing carried over from before.
        self.avoider = VpcAvoider(self.settings, solver=self.avoider.solver)
        self._last_mode = ""

    def _release(self) -> None:
        self.avoider = None
        self._state = self._feature = None

    # ------------------------------------------------------------ parameters
    def _apply(self, values: dict[str, Any]) -> None:
        settings = settings_from_parameters(values)
        self.settings = settings
        self._revision += 1
        if self.avoider is not None:
            self.avoider.settings = settings
            self.avoider.solver.update_settings(settings)
            self._publish_provenance_inputs()

    def _publish_provenance_inputs(self) -> None:
        """What a replay needs besides the bag's messages: where the inputs came from and
        the settings from this revision on."""
        text = yaml.safe_dump(
            {
                "state_topic": self._state_sub.topic_name,
                "feature_topic": self._feature_sub.topic_name,
                "settings_revision": self._revision,
                "settings": self.settings.to_dict(),
            }
        )
        self._provenance_inputs.publish(String(data=text))

    # ------------------------------------------------------------ inputs
    def _on_feature(self, msg: Vector3Stamped) -> None:
        try:
            feature = feature_from_msg(msg)
        except GeometryError as error:
            self.counters["features_rejected"] += 1
            self.get_logger().warning(f"feature rejected: {error}", throttle_duration_sec=1.0)
            return
        now = clock_seconds(self)
        lead = self.settings.avoidance.max_feature_lead_s
        if now is not None and feature.time_s > now + lead:  # would mask every later feature
            self.counters["features_rejected"] += 1
            self.get_logger().warning(
                f"feature stamped {feature.time_s - now:.3g} s in the future rejected",
                throttle_duration_sec=1.0,
            )
            return
        self.counters["features"] += 1
        if now is not None:
            self.health.received("feature", now)
        self._feature = feature
        self._feature_stamp_ns = stamp_nanoseconds(msg.header.stamp)
        if self._node_values["control_trigger"] == "feature":
            self._control_step()

    def _on_state(self, msg: Odometry) -> None:
        try:
            self._state = state_from_odometry(msg)
            self._state_stamp_ns = stamp_nanoseconds(msg.header.stamp)
            self.counters["states"] += 1
            now = clock_seconds(self)
            if now is not None:
                self.health.received("state", now)
        except GeometryError as error:
            self.counters["states_rejected"] += 1
            self.get_logger().warning(f"state rejected: {error}", throttle_duration_sec=1.0)

    # ------------------------------------------------------------ control step
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_timer(self) -> None:
        if (
            self._node_values["control_trigger"] == "feature"
            and self._now() - self._last_step < 0.99 * self.settings.solver.sample_time_s
        ):
            return  # a feature has just triggered a step
        self._control_step()

    def _control_step(self) -> None:
        if not self.commanding():  # inactive or disabled: nothing on the command topics
            self.counters["commands_suppressed"] += 1
            return
        assert self.avoider is not None
        now_ns = self.get_clock().now().nanoseconds
        now = now_ns * 1e-9  # the step time, exactly as replay recomputes it
        self._last_step = now
        self.counters["steps"] += 1
        state = self._state
        timeout = float(self._node_values["state_timeout_s"])
        if state is None or now - state.time_s > timeout or now < state.time_s - timeout:
            self.counters["stale_state_steps"] += 1
            if self._node_values["on_stale_state"] == "hold":
                self._publish_step_provenance(now_ns, -1)
                self._publish_hold(now)
            else:  # stop: silence, so that the autopilot's offboard-loss failsafe acts
                self._publish_mode("stopped_no_state")
            return
        output = self.avoider.step(replace(state, time_s=now), self._feature)
        self._publish(output, state, now_ns)
        self.avoider.finish_step()  # off the image-to-command path (the evasion's fit)

    def _publish_step_provenance(self, now_ns: int, state_stamp_ns: int) -> None:
        feature_ns = self._feature_stamp_ns if self._feature is not None else -1
        row = [self.counters["steps"], now_ns, state_stamp_ns, feature_ns, self._revision]
        msg = Int64MultiArray(data=row)
        msg.layout.dim = [MultiArrayDimension(label=PROVENANCE_FIELDS, size=len(row), stride=1)]
        self._provenance.publish(msg)

    def _publish_hold(self, now: float) -> None:
        hover = self.settings.model.hover_thrust_n
        self._publish_command(now, hover, 0.0, 0.0, 0.0, yaw=0.0)
        self._publish_mode("hold_no_state")

    def _publish_command(
        self,
        now: float,
        thrust: float,
        yaw_rate_frd: float,
        forward: float,
        lateral_frd: float,
        v_down: float = 0.0,
        *,
        yaw: float,
    ) -> None:
        stamp = seconds_to_stamp(now)
        command = BodyVelocity(forward, lateral_frd, v_down, yaw_rate_frd)
        self._setpoint.publish(
            _twist(
                stamp, str(self._node_values["frame_id"]), velocity_setpoint(command, "body", yaw)
            )
        )
        frame = str(self._node_values["velocity_setpoint_frame"])
        frame_id = self._node_values["frame_id" if frame == "body" else "world_frame_id"]
        self._velocity.publish(
            _twist(stamp, str(frame_id), velocity_setpoint(command, frame, yaw))
        )
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, "base_link"
        wrench.wrench.force.z = thrust
        self._thrust.publish(wrench)
        if self._feature is not None:  # right after the command, for latency measurement
            used = Header(stamp=seconds_to_stamp(self._feature.time_s), frame_id="feature")
            self._input_stamp.publish(used)

    def _publish_mode(self, mode: str) -> None:
        if mode != self._last_mode:
            self._mode.publish(String(data=mode))
            self._last_mode = mode

    def _publish(self, out: AvoiderOutput, state: AircraftState, now_ns: int) -> None:
        self._publish_command(
            out.time_s,
            out.thrust_n,
            out.yaw_rate_cmd,
            out.forward_speed_ref,
            out.lateral_speed_ref,
            out.v_down_ref,
            yaw=state.yaw,
        )
        # the step's provenance after its command (off the image-to-command path; replay
        # pairs the two by step time, not by order)
        self._publish_step_provenance(now_ns, self._state_stamp_ns)
        self._cost.publish(Float64(data=float(out.cost)))
        if out.solve is not None:
            self._solve_time.publish(Float64(data=out.solve.solve_time_s * 1e3))
            if out.solve.solve_time_s > self.settings.solver.sample_time_s:
                self.counters["slow_solves"] += 1
        self._publish_mode(out.mode.value)
        for event in out.events:
            self.get_logger().info(f"t = {out.time_s:.2f} s: {event}")
        positions = None
        if out.solve is not None and len(out.solve.states):
            try:
                positions = predicted_positions(
                    state.position_ned,
                    out.solve.states,
                    out.forward_speed_ref,
                    self.settings.solver.sample_time_s,
                    out.lateral_speed_ref,
                )
            except GeometryError:  # a failed solve's plan (e.g. NaN): nothing to draw
                self.counters["unplottable_plans"] += 1
        if positions is not None:
            self._path.publish(self._predicted_path(out, positions))
        if self._node_values["publish_markers"]:
            self._markers.publish(self._marker_array(out, state, positions))

    def _predicted_path(self, out: AvoiderOutput, positions: FloatArray) -> Path:
        assert out.solve is not None
        path = Path()
        path.header.stamp = seconds_to_stamp(out.time_s)
        path.header.frame_id = str(self._node_values["world_frame_id"])
        for k, (x, position) in enumerate(zip(out.solve.states, positions, strict=True)):
            pose = PoseStamped()
            pose.header.stamp = seconds_to_stamp(
                out.time_s + k * self.settings.solver.sample_time_s
            )
            pose.header.frame_id = path.header.frame_id
            n, e, d = (float(v) for v in position)
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = e, n, -d
            q = enu_quaternion_from_euler_ned(0.0, 0.0, float(x[0]))
            o = pose.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in q)
            path.poses.append(pose)
        return path

    def _marker_array(
        self, out: AvoiderOutput, state: AircraftState, positions: FloatArray | None
    ) -> MarkerArray:
        stamp = seconds_to_stamp(out.time_s)
        frame = str(self._node_values["world_frame_id"])
        lifetime = float(self._node_values["marker_lifetime_s"])
        length = float(self._node_values["marker_bearing_length_m"])
        start = state.position_ned
        items: list[Marker] = []
        feature = self._feature
        if feature is not None and out.time_s - feature.time_s <= lifetime:
            tip = start + length * level_bearing_to_world(feature.sigma, feature.gamma, state.yaw)
            predicted = out.feature_predicted
            rgba = markers.PREDICTED_BEARING_RGBA if predicted else markers.BEARING_RGBA
            items.append(markers.arrow("object_bearing", start, tip, stamp, frame, rgba, lifetime))
        if out.reference is not None:
            sigma_ref, gamma_ref = float(out.reference[3]), float(out.reference[4])
            tip = start + length * level_bearing_to_world(sigma_ref, gamma_ref, state.yaw)
            items.append(
                markers.arrow(
                    "reference_bearing", start, tip, stamp, frame, markers.REFERENCE_RGBA, lifetime
                )
            )
        if positions is not None:
            items.append(
                markers.line_strip(
                    "predicted_path", positions, stamp, frame, markers.PATH_RGBA, lifetime
                )
            )
        return MarkerArray(markers=items)

    def _assess(self) -> tuple[Level, str]:
        """Level and cause from the last ``health_window_s``: inputs and recent faults."""
        if self._configure_error:
            return Level.ERROR, f"configure failed: {self._configure_error}"
        if waiting_for_clock(self):  # sim time without /clock: the control timer stands still
            self.get_logger().warning(
                "use_sim_time is true but no /clock has arrived: no commands are published",
                throttle_duration_sec=5.0,
            )
        solver = self.avoider.solver.counters.failures if self.avoider is not None else 0
        rejected = self.counters["features_rejected"] + self.counters["states_rejected"]
        if self.avoider is not None:
            rejected += self.avoider.counters.rejected_features
            rejected += self.avoider.counters.rejected_states
        faults = {
            "rejected inputs": rejected,
            "solver failures": solver,
            "stale-state steps": self.counters["stale_state_steps"],
            "slow solves": self.counters["slow_solves"],
            "callback errors": self.counters["callback_errors"],
        }
        return self._assess_inputs(self.health, faults)

    def _publish_diagnostics(self) -> None:
        level, cause = self._assess()
        self.publish_status(level)  # the 1 Hz heartbeat
        now = clock_seconds(self) or 0.0
        avoider = self.avoider
        last = avoider.last_output if avoider is not None else None
        solve_ms = (
            last.solve.solve_time_s * 1e3
            if last is not None and last.solve is not None
            else math.nan
        )
        message = cause or (avoider.mode.value if avoider is not None else self._last_status)
        values: dict[str, object] = {
            **self.counters,
            **self.management_values(),
            "unknown_parameters": ",".join(self.unknown_parameters) or "none",
            **self.health.values(now),
        }
        if avoider is not None:
            values |= {
                "mode": avoider.mode.value,
                "solver_failures": avoider.solver.counters.failures,
                "features_rejected_by_avoider": avoider.counters.rejected_features,
                "states_rejected_by_avoider": avoider.counters.rejected_states,
                "engagements": avoider.counters.engagements,
                "side_switches": avoider.counters.side_switches,
                "passed_objects_ignored": avoider.counters.passed_ignored,
                "altitude_guarded_steps": avoider.counters.altitude_guarded,
                "views_given_up": avoider.counters.view_given_up,
                "edge_escapes": avoider.counters.edge_escapes,
                "side_escapes": avoider.counters.side_escapes,
                "return_looks": avoider.counters.return_looks,
                "brake_looks": avoider.counters.brake_looks,
                "speed_up_looks": avoider.counters.speed_up_looks,
                "evasions": avoider.counters.evasions,
                "last_solve_ms": f"{solve_ms:.3f}",
                "compiled": avoider.solver.compiled,
            }
        self._diagnostics.publish(diagnostic_array(self, "vpc", level, message, values))


def _twist(stamp: Any, frame_id: str, twist: tuple[float, float, float, float]) -> TwistStamped:
    """A TwistStamped of (vx, vy, vz, yaw rate about z)."""
    message = TwistStamped()
    message.header.stamp, message.header.frame_id = stamp, frame_id
    message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = twist[:3]
    message.twist.angular.z = twist[3]
    return message


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros vpc_avoider``)."""
    sys.exit(spin_node(VpcAvoiderNode, args))


if __name__ == "__main__":
    main()

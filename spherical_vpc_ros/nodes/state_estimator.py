"""``state_estimator``: mocap pose (or autopilot odometry) → estimated state (EKF).

Subscribes ``mocap/pose`` (geometry_msgs/PoseStamped, ENU, as common mocap drivers publish)
when ``source = mocap``, or ``odometry/in`` (nav_msgs/Odometry; only its pose is used) when
``source = odometry``; optionally ``autopilot/command`` (sensor_msgs/JointState û) whose yaw
rate and thrust drive the EKF's model (eqs. 9–10). Publishes ``state`` (nav_msgs/Odometry):
pose in ``odom`` (ENU) with the attitude as measured, twist in ``base_stabilized`` (FLU level
frame: forward, left, up velocities and the yaw rate), with covariances (−1 = not
estimated). Time comes from the measurement stamps; out-of-order, duplicate and NaN samples
are rejected and counted; long gaps re-initialise the filter.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.estimation import EstimatorSettings, MocapEstimator
from spherical_vpc_ros.core.health import HealthMonitor
from spherical_vpc_ros.core.message_fields import odometry_to_mocap
from spherical_vpc_ros.nodes.common import (
    COMMAND_QOS,
    SENSOR_PUB_QOS,
    SENSOR_QOS,
    NodeWithoutPublisherEvents,
    assess_health,
    clock_seconds,
    diagnostic_array,
    diagnostics_timer,
    guarded,
    log_startup,
    spin_node,
    unknown_parameters,
)
from spherical_vpc_ros.nodes.conversions import (
    command_from_joint_state,
    pose_to_mocap,
    state_to_odometry,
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
    "position_noise_m": ("m", "mocap position noise σ", 1e-6, 10.0),
    "yaw_noise_rad": ("rad", "mocap yaw noise σ", 1e-6, 1.0),
    "accel_noise": ("(m/s^2)^2 s", "horizontal acceleration spectral density", 1e-9, 1e3),
    "yaw_accel_noise": ("(rad/s^2)^2 s", "yaw acceleration spectral density", 1e-9, 1e3),
    "vertical_accel_noise": ("(m/s^2)^2 s", "vertical acceleration spectral density", 1e-9, 1e3),
    "yaw_damping": ("1/s", "λ of eq. (10) when the yaw-rate command is fused", 0.01, 100.0),
    "mass_kg": ("kg", "mass for the thrust input (eq. 9)", 0.01, 100.0),
    "gravity_mps2": ("m/s^2", "gravity", 1.0, 20.0),
    "max_gap_s": ("s", "longer gaps re-initialise the filter", 0.001, 60.0),
    "innovation_gate": ("", "χ² (4 dof) gate on the mocap innovation; above: outlier", 1.0, 1e6),
    "rejections_before_reset": ("", "rejections in a row that re-initialise the filter", 1, 10000),
    "max_future_s": ("s", "stamps further ahead of the node clock are rejected", 0.0, 3600.0),
    "max_abs_position_m": ("m", "positions farther from the origin are rejected", 1.0, 1e7),
    "max_thrust_ratio": ("", "thrust inputs above this × m g are not fused", 1.0, 10.0),
    "max_yaw_rate_input": ("rad/s", "larger yaw-rate inputs are not fused", 0.1, 100.0),
}
NODE_SPECS = [
    ParamSpec(
        "source",
        "mocap",
        "'mocap' (PoseStamped) or 'odometry' (nav_msgs/Odometry); fixed at start",
        read_only=True,
    ),
    ParamSpec("use_command_inputs", True, "fuse û's yaw rate and thrust into the model"),
    ParamSpec("frame_id", "odom", "world frame of the published pose"),
    ParamSpec("child_frame_id", "base_stabilized", "frame of the published twist"),
    ParamSpec(
        "expected_pose_hz", 20.0, "pose rate below half of this is degraded", "Hz", 0.0, 1e4
    ),
    ParamSpec(
        "health_window_s", 5.0, "rejections this recent make the node degraded", "s", 0.1, 600.0
    ),
]


def estimator_specs() -> list[ParamSpec]:
    """Parameter schema of the EKF settings."""
    return dataclass_specs(EstimatorSettings(), DOCS, prefix="ekf.")


def _check_node(values: dict[str, Any]) -> str | None:
    if values.get("source") not in ("mocap", "odometry"):
        return f"source = {values.get('source')!r}: allowed 'mocap' or 'odometry'"
    return None


class StateEstimatorNode(NodeWithoutPublisherEvents):
    """Thin adapter around :class:`MocapEstimator`."""

    def __init__(self) -> None:
        super().__init__("state_estimator")
        self._options = declare_parameters(self, NODE_SPECS)
        reason = _check_node(self._options)
        if reason is not None:
            raise ValueError(f"invalid parameters: {reason}")
        self.estimator = MocapEstimator(
            declare_settings(self, estimator_specs(), EstimatorSettings, "ekf.", self._apply)
        )
        install_validator(
            self, [s for s in NODE_SPECS if not s.read_only], lambda _v: None, self._options.update
        )
        self.counters: dict[str, int] = {"malformed": 0}
        self._command: tuple[float, float, float, float] | None = None
        self._state = self.create_publisher(Odometry, "state", SENSOR_PUB_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        if self._options["source"] == "mocap":
            on_pose = guarded(self, self._on_pose, self.counters)
            self.create_subscription(PoseStamped, "mocap/pose", on_pose, SENSOR_QOS)
        else:
            on_odometry = guarded(self, self._on_odometry, self.counters)
            self.create_subscription(Odometry, "odometry/in", on_odometry, SENSOR_QOS)
        on_command = guarded(self, self._on_command, self.counters)
        self.create_subscription(JointState, "autopilot/command", on_command, COMMAND_QOS)
        self.health = HealthMonitor()
        self.health.add_input("pose", float(self._options["expected_pose_hz"]))
        self.health.add_event("rejected samples", window_s=float(self._options["health_window_s"]))
        diagnostics_timer(self, self._publish_diagnostics, self.counters)
        self.unknown_parameters = unknown_parameters(self)
        log_startup(self, f"source {self._options['source']}, EKF on the paper's model")

    def _apply(self, settings: EstimatorSettings) -> None:
        # New noise settings take effect on a fresh filter (covariances depend on them).
        self.estimator = MocapEstimator(settings)

    def _on_command(self, msg: JointState) -> None:
        try:
            self._command = command_from_joint_state(msg)
        except ValueError:
            self.counters["malformed"] += 1

    def _on_pose(self, msg: PoseStamped) -> None:
        self._fuse(pose_to_mocap, msg)

    def _on_odometry(self, msg: Odometry) -> None:
        self._fuse(odometry_to_mocap, msg)

    def _fuse(self, to_mocap: Callable[[Any], Any], msg: Any) -> None:
        now = clock_seconds(self)
        if now is not None:
            self.health.received("pose", now)
        try:
            sample = to_mocap(msg)
        except GeometryError:
            self.counters["malformed"] += 1
            return
        command = self._command if self._options["use_command_inputs"] else None
        if not self.estimator.add_sample(sample, command, received_s=clock_seconds(self)):
            self.get_logger().warning(
                "mocap sample rejected (out of order, future stamp, outlier or NaN)",
                throttle_duration_sec=1.0,
            )
            return
        self._state.publish(
            state_to_odometry(
                self.estimator.state(),
                frame_id=str(self._options["frame_id"]),
                child_frame_id=str(self._options["child_frame_id"]),
                covariance=self.estimator.covariance(),
            )
        )

    def _publish_diagnostics(self) -> None:
        c = self.estimator.counters
        values = {**asdict(c), **self.counters}
        bad = sum(v for k, v in values.items() if k not in ("accepted", "resets"))
        level, cause, health = assess_health(self, self.health, {"rejected samples": bad})
        values |= health
        values["unknown_parameters"] = ",".join(self.unknown_parameters) or "none"
        self._diagnostics.publish(diagnostic_array(self, "ekf", level, cause or "running", values))


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros state_estimator``)."""
    sys.exit(spin_node(StateEstimatorNode, args))


if __name__ == "__main__":
    main()

"""Managed command nodes: lifecycle, the operator's enable switch and a status heartbeat.

``vpc_avoider`` and ``lateral_controller`` command the aircraft, so neither may do so before
it is asked to: both are ``rclpy.lifecycle`` nodes. *configure* builds what they need and
creates their topics, *activate* starts command output, *deactivate* stops it, *cleanup*
releases the topics. ``autostart`` takes a node to ``active`` (the simulation default),
``inactive`` (configured and ready: onboard) or leaves it ``unconfigured``. ``~/enable``
(std_srvs/SetBool) is the operator's switch on top. The status topic (std_msgs/String,
latched, again every second) says: unconfigured | ready (configured, no command output:
inactive or disabled) | active | degraded (active, but an input is stale, slow or rejected,
or faults are recent) | failed (configuration failed, no clock, or inputs that disagree).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from std_msgs.msg import String
from std_srvs.srv import SetBool

from spherical_vpc_ros.core.health import HealthMonitor, Level
from spherical_vpc_ros.nodes.common import LATCHED_QOS, NodeWithoutPublisherEvents, assess_health
from spherical_vpc_ros.nodes.params import ParamSpec

#: Lifecycle states ``autostart`` may name.
AUTOSTART = ("active", "inactive", "unconfigured")
#: What a stale input makes a command node do.
STALE_ACTIONS = ("hold", "stop")

MANAGED_SPECS = [
    ParamSpec(
        "autostart",
        "active",
        "lifecycle state reached at start: 'active', 'inactive' (configured) or 'unconfigured'",
        read_only=True,
    ),
    ParamSpec("enabled_at_start", True, "the operator enable (~/enable) at start"),
]


class ManagedCommandNode(NodeWithoutPublisherEvents, LifecycleNode):
    """A lifecycle node whose command output also needs the operator's enable.

    Subclasses implement :meth:`_configure` (build, create topics; return them) and
    :meth:`_assess` (level and cause now), and call :meth:`_start_management` at the end of
    their ``__init__``.
    """

    def _start_management(self, values: dict[str, Any], status_topic: str) -> None:
        self._active = False
        self._configured = False
        self._enabled = bool(values["enabled_at_start"])
        self._configure_error = ""
        self._entities: list[Any] = []
        self._status = self.create_publisher(String, status_topic, LATCHED_QOS)
        self._last_status = ""
        self.create_service(SetBool, "~/enable", self._on_enable)
        autostart = str(values["autostart"])
        if autostart != "unconfigured":
            self.trigger_configure()
        if autostart == "active" and self._configured:
            self.trigger_activate()
        self.publish_status()

    # ------------------------------------------------------------ to implement
    def _configure(self) -> Iterable[Any]:
        """Build and create topics/timers; return them (released by cleanup)."""
        raise NotImplementedError

    def _on_activated(self) -> None:
        """Called on activation, before output starts (reset state machines here)."""

    def _assess(self) -> tuple[Level, str]:
        raise NotImplementedError

    def _release(self) -> None:
        """Called by cleanup/shutdown after the topics are destroyed."""

    # ------------------------------------------------------------ for subclasses
    def _assess_inputs(self, health: HealthMonitor, faults: dict[str, int]) -> tuple[Level, str]:
        """:func:`~spherical_vpc_ros.nodes.common.assess_health` of ``faults`` (totals by
        kind); below ERROR a node that is not commanding is OK, since its inputs are not
        expected to flow before activation."""
        level, cause, _ = assess_health(self, health, faults)
        if level < Level.ERROR and not self.commanding():
            return Level.OK, ""
        return level, cause

    # ------------------------------------------------------------ lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._entities = list(self._configure())
        except Exception as error:  # e.g. a solver that cannot be built: say why
            self._configure_error = f"{type(error).__name__}: {error}"
            self.get_logger().error(f"configure failed: {self._configure_error}")
            return TransitionCallbackReturn.FAILURE
        self._configure_error = ""
        self._configured = True
        self.get_logger().info("configured: ready")
        self.publish_status()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._on_activated()
        self._active = True
        self.get_logger().info(f"activated: command output on (enabled: {self._enabled})")
        self.publish_status()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self.get_logger().info("deactivated: no command output")
        self.publish_status()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.publish_status()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_entities(self) -> None:
        for entity in self._entities:
            if isinstance(entity, Timer):
                self.destroy_timer(entity)
            elif isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            else:
                self.destroy_publisher(entity)
        self._entities = []
        self._configured = False
        self._release()

    # ------------------------------------------------------------ enable and status
    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self._enabled = bool(request.data)
        response.success = True
        response.message = f"command output {'enabled' if self._enabled else 'disabled'}"
        self.get_logger().info(f"operator: {response.message}")
        self.publish_status()
        return response

    def lifecycle_name(self) -> str:
        if not self._configured:
            return "unconfigured"
        return "active" if self._active else "inactive"

    def commanding(self) -> bool:
        """Active, configured and enabled: command output is on."""
        return self._active and self._enabled and self._configured

    def status_name(self, level: Level) -> str:
        if self._configure_error or level >= Level.ERROR:
            return "failed"
        if not self._configured:
            return "unconfigured"
        if not self.commanding():
            return "ready"
        return "degraded" if level >= Level.WARN else "active"

    def publish_status(self, level: Level | None = None) -> None:
        status = self.status_name(self._assess()[0] if level is None else level)
        if status != self._last_status:
            self.get_logger().info(f"status: {status}")
        self._last_status = status
        self._status.publish(String(data=status))

    def management_values(self) -> dict[str, object]:
        """Diagnostics values of the management state."""
        return {
            "status": self._last_status,
            "lifecycle": self.lifecycle_name(),
            "enabled": self._enabled,
        }

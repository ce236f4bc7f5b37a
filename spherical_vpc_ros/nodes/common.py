"""Shared node plumbing: QoS profiles, the Jazzy ``main`` pattern, diagnostics helpers."""

from __future__ import annotations

import difflib
import faulthandler
import gc
import importlib
import signal
import threading
import time
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any

import rclpy
import rclpy.clock
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from spherical_vpc_ros.core.health import HealthMonitor, Level

#: Subscriptions to camera, IMU, mocap and state streams.
SENSOR_QOS = qos_profile_sensor_data
#: Publishers of those streams: reliable (a reliable publisher also serves best-effort
#: subscribers, and lets the recorder count every message), shallow.
SENSOR_PUB_QOS = QoSProfile(
    depth=5, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
COMMAND_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)


#: No middleware-event handlers on a publisher (see :class:`NodeWithoutPublisherEvents`).
_NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class NodeWithoutPublisherEvents(Node):
    """An rclpy node whose publishers carry no middleware-event handlers.

    rclpy gives every publisher two by default (incompatible QoS, incompatible type: a
    logged warning each), and each is a waitable that the single-threaded executor gathers,
    enters and polls on every wake-up, in Python: the avoider's 13 publishers made 26 of its
    32 waitables, and its idle ``spin_once`` costs 189 µs without them against 394 µs with
    them, on every message it receives (docs/testing.md, "Latency and throughput").
    Subscriptions keep theirs: a reader is where a mismatch costs the data, and it reports
    the mismatch on its side."""

    def create_publisher(self, *args: Any, **kwargs: Any) -> Publisher:
        kwargs.setdefault("event_callbacks", _NO_PUBLISHER_EVENTS)
        return super().create_publisher(*args, **kwargs)


def diagnostic_array(
    node: Node, name: str, level: bytes | Level, message: str, values: Mapping[str, object]
) -> DiagnosticArray:
    """A one-status DiagnosticArray stamped with the node's clock."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(
        level=bytes([int(level)]) if isinstance(level, Level) else level,
        name=f"{node.get_name()}: {name}",
        message=message,
        hardware_id=node.get_fully_qualified_name(),
    )
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    array.status = [status]
    return array


def guarded(
    node: Node, callback: Callable[..., None], counters: MutableMapping[str, int]
) -> Callable[..., None]:
    """Wrap a subscription or timer callback so that no input can stop the node.

    The nodes validate their inputs and count each rejection by kind; this is the net
    beneath those checks: an exception that still escapes a callback drops that one input,
    is counted in ``counters['callback_errors']`` (reported in diagnostics) and logged,
    and the node keeps serving.
    """
    counters.setdefault("callback_errors", 0)

    def wrapper(*args: Any) -> None:
        try:
            callback(*args)
        except Exception as error:
            counters["callback_errors"] += 1
            node.get_logger().error(
                f"{getattr(callback, '__name__', 'callback')}: input dropped "
                f"({type(error).__name__}: {error})",
                throttle_duration_sec=1.0,
            )

    return wrapper


def diagnostics_timer(
    node: Node, callback: Callable[[], None], counters: MutableMapping[str, int]
) -> None:
    """Call ``callback`` once a second on the *steady* clock, so that diagnostics keep coming
    when sim time stands still (``use_sim_time`` with no ``/clock``)."""
    steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
    node.create_timer(1.0, guarded(node, callback, counters), clock=steady)


def waiting_for_clock(node: Node) -> bool:
    """True while the node runs on sim time and no ``/clock`` message has arrived."""
    return clock_seconds(node) is None


def clock_seconds(node: Node) -> float | None:
    """The node's clock in seconds, or None while sim time has not received /clock yet."""
    nanoseconds = node.get_clock().now().nanoseconds
    return nanoseconds * 1e-9 if nanoseconds > 0 else None


def assess_health(
    node: Node, health: HealthMonitor, fault_totals: Mapping[str, int]
) -> tuple[Level, str, dict[str, str]]:
    """Diagnostics level, cause and values now: ``fault_totals`` (cumulative counters by
    fault kind) are turned into recent faults, inputs judged by rate and age. ERROR while
    sim time has no /clock (nothing can be judged then)."""
    now = clock_seconds(node)
    if now is None:
        return Level.ERROR, "waiting for /clock (use_sim_time is true)", {}
    for name, total in fault_totals.items():
        health.counted(name, total, now)
    level, cause = health.assess(now)
    return level, cause, health.values(now)


def spin_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The Jazzy main pattern (ros2/demos): init, spin, clean shutdown on SIGINT."""
    return spin_nodes([factory], args)


def spin_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """Several nodes in one process on one single-threaded executor (ROS 2 composition).

    Returns the exit code: 0 on SIGINT or SIGTERM, 1 when a node refuses its configuration
    at start. SIGUSR1 writes every thread's Python stack to stderr (``faulthandler``): the
    launcher asks for them before it kills a node that would not stop.
    """
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    # rclpy's own SIGINT handler shuts the context down (spin then raises
    # ExternalShutdownException) and chains to Python's, which would raise
    # KeyboardInterrupt wherever the main thread is — once inside rclpy's Task.__init__,
    # whose half-built Task printed a traceback from its __del__ at exit. Chained to this
    # one instead, SIGINT stops the process only through the context's shutdown.
    if threading.current_thread() is threading.main_thread():  # (signal.signal's rule)
        signal.signal(signal.SIGINT, _leave_it_to_rclpy)
    rclpy.init(args=args)
    nodes: list[Node] = []
    code = 0
    executor = SingleThreadedExecutor()
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        freeze_startup_objects()
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        if len(nodes) < len(factories) and rclpy.ok():  # a configuration refused: say why
            rclpy.logging.get_logger("spherical_vpc_ros").fatal(f"cannot start: {error}")
            code = 1
        elif not _shutting_down():
            raise
        # Otherwise SIGINT was shutting the context down while a node was being built or
        # the executor was taking a message (rclpy raises from the half-torn-down
        # subscription — a RuntimeError from take_message, seen with the context still ok
        # for a moment): a clean stop.
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown(timeout_sec=0.0)
        rclpy.try_shutdown()
    return code


def freeze_startup_objects() -> None:
    """Take what start-up built (modules, nodes, a loaded solver: ≈ 150 000 objects in a
    node process) out of the cyclic garbage collector's reach.

    A full collection over all of it takes 60–160 ms here — a callback stalled for more than
    a control period (40 ms) whenever one falls due: one did, 123–129 ms, inside the
    measuring window of the composed container in benchmarks/graph_latency.py (timed with
    ``gc.callbacks``). Frozen objects are never scanned again; what the callbacks allocate
    later is collected as before. Collected first, so that start-up's garbage is freed
    rather than kept for good.
    """
    gc.collect()
    gc.freeze()


def _leave_it_to_rclpy(signum: int, frame: object) -> None:
    """SIGINT's Python handler (see spin_nodes): nothing — rclpy's handler, which runs
    first, has begun the context's shutdown."""


def _shutting_down(within_s: float = 1.0) -> bool:
    """Does the default context shut down within ``within_s``? (SIGINT's shutdown runs
    while the executor's take fails: ``rclpy.ok()`` can still be true at that moment.)"""
    deadline = time.monotonic() + within_s
    while rclpy.ok():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


#: Parameters every rclpy node has without declaring them.
BUILTIN_PARAMETERS = ("use_sim_time", "start_type_description_service")


def unknown_parameters(node: Node) -> list[str]:
    """Report parameters given to ``node`` (parameter file or ``-p``) that it never
    declared — a typo'd key would otherwise be ignored without a word. Logged at WARN by
    name with the nearest declared key; returns the unknown names. Call after declaring."""
    declared = set(node._parameters) | set(BUILTIN_PARAMETERS)
    unknown = sorted(
        name
        for name in node._parameter_overrides
        if name not in declared and not name.startswith("qos_overrides.")
    )
    for name in unknown:
        nearest = difflib.get_close_matches(name, sorted(declared), n=1, cutoff=0.6)
        hint = f"; did you mean '{nearest[0]}'?" if nearest else ""
        node.get_logger().warning(f"unknown parameter '{name}' ignored{hint}")
    return unknown


def log_startup(node: Node, settings: str) -> None:
    """One start-up line: the node's resolved inputs and outputs and its key settings."""
    inputs = sorted({s.topic_name for s in node.subscriptions} - {"/parameter_events"})
    outputs = sorted({p.topic_name for p in node.publishers} - {"/parameter_events", "/rosout"})
    node.get_logger().info(
        f"started: inputs {', '.join(inputs) or '-'}; outputs {', '.join(outputs) or '-'}; "
        f"{settings}"
    )


def message_class(type_name: str) -> Any:
    """'pkg/msg/Type' → the rclpy message class (ImportError, AttributeError or ValueError
    when there is none)."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)

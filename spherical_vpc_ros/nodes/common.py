"""Shared node plumbing: QoS profiles, the Jazzy ``main`` pattern, diagnostics helpers."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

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


def diagnostic_array(
    node: Node, name: str, level: bytes, message: str, values: Mapping[str, object]
) -> DiagnosticArray:
    """A one-status DiagnosticArray stamped with the node's clock."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(
        level=level,
        name=f"{node.get_name()}: {name}",
        message=message,
        hardware_id=node.get_fully_qualified_name(),
    )
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    array.status = [status]
    return array


def spin_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The Jazzy main pattern (ros2/demos): init, spin, clean shutdown on SIGINT."""
    return spin_nodes([factory], args)


def spin_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """Several nodes in one process on one single-threaded executor (ROS 2 composition).

    Returns the exit code: 0 on SIGINT, 1 when a node refuses its configuration at start.
    """
    rclpy.init(args=args)
    nodes: list[Node] = []
    code = 0
    executor = SingleThreadedExecutor()
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        if len(nodes) < len(factories):  # a configuration refused at start: say why
            rclpy.logging.get_logger("spherical_vpc_ros").fatal(f"cannot start: {error}")
            code = 1
        elif rclpy.ok():
            raise
        # Otherwise SIGINT had already shut the context down while the executor was taking
        # a message (rclpy raises from the half-torn-down subscription): a clean stop.
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown(timeout_sec=0.0)
        rclpy.try_shutdown()
    return code

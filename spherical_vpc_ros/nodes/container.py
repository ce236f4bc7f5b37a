"""``svpc_container``: several of the package's nodes in one process (ROS 2 composition).

    svpc_container feature_detector sphere_projector vpc_avoider --ros-args \\
        --params-file config/feature_detector.yaml --params-file config/vpc_avoider.yaml \\
        -r feature_detector:image:=/camera/image

Each node keeps its name, its parameters (a parameter file's section is chosen by node
name, as with separate processes) and its topics; a remap for one node only uses ROS 2's
``node_name:from:=to`` form. The nodes still exchange messages through the rmw, exactly as
separate processes do, and share one single-threaded executor. One Python interpreter
instead of several saves about 80 MB of resident memory per node on a companion computer;
image → command latency measured the same within noise on this machine
(``benchmarks/graph_latency.py`` measures both layouts).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

from rclpy.node import Node

from spherical_vpc_ros.nodes.common import spin_nodes

#: Node name → (module, class) of every node that can be composed.
COMPOSABLE: dict[str, tuple[str, str]] = {
    "feature_detector": ("spherical_vpc_ros.nodes.feature_detector", "FeatureDetectorNode"),
    "sphere_projector": ("spherical_vpc_ros.nodes.sphere_projector", "SphereProjectorNode"),
    "state_estimator": ("spherical_vpc_ros.nodes.state_estimator", "StateEstimatorNode"),
    "lateral_controller": (
        "spherical_vpc_ros.nodes.lateral_controller",
        "LateralControllerNode",
    ),
    "vpc_avoider": ("spherical_vpc_ros.nodes.vpc_avoider", "VpcAvoiderNode"),
}

USAGE = (
    "usage: svpc_container NODE [NODE ...] [--ros-args ...]\n"
    f"  NODE: one of {', '.join(COMPOSABLE)} (each at most once)"
)


def node_factories(names: list[str]) -> list[Callable[[], Node]]:
    """The node classes for ``names``; :class:`ValueError` for an unknown or repeated name."""
    if not names:
        raise ValueError("no node named")
    unknown = [n for n in names if n not in COMPOSABLE]
    if unknown:
        raise ValueError(f"unknown node(s) {unknown}")
    if len(set(names)) != len(names):
        raise ValueError(f"a node is named twice in {names}")
    return [getattr(importlib.import_module(COMPOSABLE[n][0]), COMPOSABLE[n][1]) for n in names]


def main(args: list[str] | None = None) -> None:
    """Entry point (``ros2 run spherical_vpc_ros svpc_container NODE ...``)."""
    argv = sys.argv if args is None else args
    ros_start = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    names = argv[1:ros_start]
    try:
        factories = node_factories(names)
    except ValueError as error:
        print(f"svpc_container: {error}\n{USAGE}", file=sys.stderr)
        sys.exit(2)
    sys.exit(spin_nodes(factories, argv))


if __name__ == "__main__":
    main()

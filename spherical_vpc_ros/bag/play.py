"""``python -m spherical_vpc_ros.bag.play BAG …``: play a bag into a live ROS 2 graph.

The player publishes, so it lives with the ROS adapters
(:mod:`spherical_vpc_ros.nodes.bag_player`); this module is its command-line name beside
the other bag tools, and imports it only when run.
"""

from __future__ import annotations

import importlib
import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point (``svpc_play`` when installed)."""
    player = importlib.import_module("spherical_vpc_ros.nodes.bag_player")
    return int(player.main(argv))


if __name__ == "__main__":
    sys.exit(main())

"""Replay a recorded encounter through the ROS-free avoider core and diff its commands.

``python -m spherical_vpc_ros.bag.replay runs/demo/bag [--params FILE …]`` reads the
recorded ``/state`` and feature stream (the one whose stamps the commands used, from
``/vpc/input_stamp``), steps a fresh :class:`VpcAvoider` at every recorded control step
(``/vpc/setpoint`` stamps) with the inputs the recorder had received by then, and compares
its yaw-rate and forward-speed commands with the recorded ones (the state and feature
the recorder had received by each recorded command). A change that alters the
controller's behaviour shows up as a large mismatch; which sample the node had actually
received by then (DDS timing) explains small residuals, hence the tolerance. Exit code 1
if fewer than ``--min-match`` of the steps agree within ``--tolerance``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spherical_vpc_ros.bag.reader import messages
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.message_fields import (
    feature_from_vector,
    stamp_seconds,
    state_from_odometry_fields,
)
from spherical_vpc_ros.core.vpc.avoider import VpcAvoider
from spherical_vpc_ros.core.vpc.settings import VpcSettings

FEATURE_TOPICS = ("/sim/virtual_feature", "/camera/feature")


def settings_from_files(files: list[Path]) -> VpcSettings:
    """VPC settings from vpc_avoider parameter files (later files override earlier ones)."""
    sections: dict[str, dict[str, Any]] = {}
    for path in files:
        parameters = yaml.safe_load(path.read_text())["vpc_avoider"]["ros__parameters"]
        for section, values in parameters.items():
            if isinstance(values, dict):  # the VPC sections; node-level values are skipped
                sections.setdefault(section, {}).update(values)
    return VpcSettings.from_dict(sections)


def feature_topic_used(bag: Path) -> str:
    """The feature topic whose stamps appear in /vpc/input_stamp."""
    used = {(m.stamp.sec, m.stamp.nanosec) for _, _, m in messages(bag, ["/vpc/input_stamp"])}
    best, hits = FEATURE_TOPICS[0], -1
    for topic in FEATURE_TOPICS:
        stamps = {
            (m.header.stamp.sec, m.header.stamp.nanosec) for _, _, m in messages(bag, [topic])
        }
        if len(stamps & used) > hits:
            best, hits = topic, len(stamps & used)
    return best


def replay(bag: Path, settings: VpcSettings, *, tolerance: float = 0.02) -> dict[str, Any]:
    """Step the avoider through the bag; figures of agreement with the recording."""
    feature_topic = feature_topic_used(bag)
    avoider = VpcAvoider(settings)
    state = feature = None
    diffs, speed_diffs = [], []
    # In reception order: what the recorder had received by each recorded command is the
    # best available stand-in for what the node had.
    for topic, _, msg in messages(bag, ["/state", feature_topic, "/vpc/setpoint"]):
        try:
            if topic == "/state":
                state = state_from_odometry_fields(msg)
                continue
            if topic == feature_topic:
                feature = feature_from_vector(msg)
                continue
        except GeometryError:
            continue
        t = stamp_seconds(msg.header.stamp)
        if state is None or abs(t - state.time_s) > 0.2:
            continue  # the node held (no fresh state): nothing to compare
        out = avoider.step(replace(state, time_s=t), feature)
        diffs.append(abs(out.yaw_rate_cmd - (-msg.twist.angular.z)))
        speed_diffs.append(abs(out.forward_speed_ref - msg.twist.linear.x))
    d = np.array(diffs)
    return {
        "feature_topic": feature_topic,
        "steps": len(d),
        "match_fraction": float(np.mean(d <= tolerance)) if len(d) else 0.0,
        "yaw_rate_diff_max": float(d.max()) if len(d) else float("nan"),
        "yaw_rate_diff_median": float(np.median(d)) if len(d) else float("nan"),
        "forward_speed_diff_max": float(np.max(speed_diffs)) if speed_diffs else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point: replay a bag and print the agreement."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("bag", type=Path)
    parser.add_argument(
        "--params",
        type=Path,
        nargs="*",
        default=None,
        help="vpc_avoider parameter files (default: config/vpc_avoider.yaml "
        "and the run's params/vpc_avoider.scenario.yaml)",
    )
    parser.add_argument(
        "--min-match", type=float, default=0.7, help="fraction of steps that must agree"
    )
    parser.add_argument(
        "--tolerance", type=float, default=0.02, help="yaw-rate agreement per step (rad/s)"
    )
    args = parser.parse_args(argv)
    files = args.params
    if files is None:
        config = Path(__file__).resolve().parents[2] / "config" / "vpc_avoider.yaml"
        files = [config, args.bag.parent / "params" / "vpc_avoider.scenario.yaml"]
    result = replay(
        args.bag, settings_from_files([f for f in files if f.exists()]), tolerance=args.tolerance
    )
    for key, value in result.items():
        print(f"{key}: {value}")
    return 0 if result["match_fraction"] >= args.min_match else 1


if __name__ == "__main__":
    sys.exit(main())

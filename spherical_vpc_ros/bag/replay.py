"""Replay recorded bags for regression: the avoider exactly, or the whole pipeline.

``python -m spherical_vpc_ros.bag.replay avoider BAG [--params FILE …]``
    Feeds the exact inputs each recorded control step of ``vpc_avoider`` used (its
    ``vpc/provenance``) to a fresh core, with the recorded settings (``--params`` files
    override them), and compares every command. Last line
    ``match_fraction=<f> max_abs_diff=<f> first_mismatch_step=<n|none>``; exit code 1 unless
    every step is reproduced within ``--tolerance`` (1e-9).

``python -m spherical_vpc_ros.bag.replay pipeline BAG --out OUT [--remap NAME:=TOPIC …]``
    Runs detector → projector → estimator → avoider → lateral controller over the bag's raw
    inputs (image, camera_info, IMU, pose or odometry) without DDS, writes their outputs to
    the MCAP bag OUT under the graph's topic names and prints a per-stage diff against the
    outputs the bag recorded (see :mod:`.pipeline_replay`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from spherical_vpc_ros.bag.avoider_replay import ReplayError, overrides_from_files, replay_avoider


def _avoider(args: argparse.Namespace) -> int:
    try:
        result = replay_avoider(
            args.bag,
            overrides_from_files(args.params or []),
            tolerance=args.tolerance,
            namespace=args.namespace,
        )
    except ReplayError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"state: {result.state_topic}  feature: {result.feature_topic}")
    print(f"settings revisions: {result.revisions}")
    print(f"steps compared: {result.steps}  matched: {result.matched}")
    print(f"missing inputs: {result.missing_inputs}  missing commands: {result.missing_commands}")
    firsts = ", ".join(f"{mode} {step}" for mode, step in result.first_step_in_mode.items())
    print(f"first step in each mode (replayed): {firsts or 'none'}")
    if result.first_mismatch:
        print("first mismatch: " + json.dumps(result.first_mismatch, default=float))
    print(result.summary_line())
    return 0 if result.ok else 1


def _pipeline(args: argparse.Namespace) -> int:
    from spherical_vpc_ros.bag.pipeline_replay import main_pipeline

    return main_pipeline(args)


def build_parser() -> argparse.ArgumentParser:
    """The command line (``svpc_replay`` when installed)."""
    parser = argparse.ArgumentParser(
        prog="svpc_replay",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    avoider = sub.add_parser("avoider", help="exact replay of the recorded avoider")
    avoider.add_argument("bag", type=Path)
    avoider.add_argument(
        "--params", type=Path, nargs="*", help="vpc_avoider parameter files overriding the bag's"
    )
    avoider.add_argument("--tolerance", type=float, default=1e-9, help="per component")
    avoider.add_argument("--namespace", default=None, help="of the avoider, if several")
    avoider.set_defaults(run=_avoider)
    pipeline = sub.add_parser("pipeline", help="run the whole pipeline over a bag's raw inputs")
    pipeline.add_argument("bag", type=Path)
    pipeline.add_argument("--out", type=Path, required=True, help="bag directory to write")
    pipeline.add_argument(
        "--remap",
        nargs="*",
        default=[],
        metavar="NAME:=TOPIC",
        help="input names (image, camera_info, imu, mocap/pose, odometry) to the bag's topics",
    )
    pipeline.add_argument("--params", type=Path, nargs="*", help="node parameter files")
    pipeline.set_defaults(run=_pipeline)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = build_parser().parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())

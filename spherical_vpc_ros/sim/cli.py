"""``svpc_sim``: run scenarios, the reproduction report, and the demo encounter.

Examples::

    svpc_sim run config/scenarios/fig5.yaml --out runs/fig5
    svpc_sim report --out runs/report          # the whole paper set
    svpc_sim demo --out runs/demo              # the main job
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from spherical_vpc_ros.sim.report import (
    default_scenario_dir,
    load_scenarios,
    results_table,
    run_many,
    write_report,
)
from spherical_vpc_ros.sim.scenario import with_seed


def _summary(metrics: dict) -> str:
    keep = (
        "scenario",
        "min_range_m",
        "safety_radius_m",
        "violated_safety",
        "stop_time_s",
        "final_feature_error_deg",
        "solver_ms_median",
        "solver_ms_max",
        "solver_failures",
        "realtime_factor",
    )
    return json.dumps({k: metrics[k] for k in keep}, indent=2)


def cmd_run(args: argparse.Namespace) -> int:
    scenarios = load_scenarios(args.scenarios)
    if args.seed is not None:
        scenarios = [with_seed(s, args.seed) for s in scenarios]
    results = run_many(scenarios, args.out, plot=not args.no_plot)
    print(results_table(results))
    print(f"\nwritten to {args.out}/<scenario>/ (metrics.json, series.csv, figure.png)")
    return 1 if any(r.metrics["violated_safety"] for r in results) else 0


def cmd_report(args: argparse.Namespace) -> int:
    scenarios = load_scenarios(args.scenarios or [default_scenario_dir()])
    results = run_many(scenarios, args.out, plot=not args.no_plot)
    path = write_report(results, args.out)
    print(results_table(results))
    print(f"\nreport: {path}")
    return 1 if any(r.metrics["violated_safety"] for r in results) else 0


def cmd_demo(args: argparse.Namespace) -> int:
    scenario_path = args.scenario or default_scenario_dir() / "fig5.yaml"
    (result,) = run_many(load_scenarios([scenario_path]), args.out)
    print(f"demo encounter: {result.scenario.description}")
    print(_summary(result.metrics))
    print(f"events: {result.events}")
    print(f"written to {args.out / result.scenario.name}/ (metrics.json, series.csv, figure.png)")
    return 1 if result.metrics["violated_safety"] else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="svpc_sim", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run scenario files or directories of them")
    run.add_argument("scenarios", nargs="+", type=Path, help="scenario YAML(s) or directories")
    run.add_argument("--out", type=Path, default=Path("runs"), help="output directory")
    run.add_argument("--seed", type=int, default=None, help="override every scenario's seed")
    run.add_argument("--no-plot", action="store_true", help="skip the figures")
    run.set_defaults(func=cmd_run)
    report = sub.add_parser("report", help="run the paper's set and write report.md")
    report.add_argument(
        "--scenarios",
        nargs="*",
        type=Path,
        default=None,
        help="scenario files/directories (default: the installed paper set)",
    )
    report.add_argument("--out", type=Path, default=Path("runs/report"))
    report.add_argument("--no-plot", action="store_true")
    report.set_defaults(func=cmd_report)
    demo = sub.add_parser("demo", help="the demo encounter (fig. 5) with summary and plot")
    demo.add_argument("--scenario", type=Path, default=None)
    demo.add_argument("--out", type=Path, default=Path("runs/demo"))
    demo.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``svpc_sim``."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())

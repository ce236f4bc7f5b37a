"""``svpc_sim``: run scenarios, the reproduction report, and the demo encounter.

Examples::

    svpc_sim run config/scenarios/fig5.yaml --out runs/fig5
    svpc_sim report --out runs/report          # the whole paper set
    svpc_sim demo --out runs/demo              # the main job
    svpc_sim detect frames/ --labels truth.csv # the point detector on your own images
    svpc_sim montecarlo --runs 3000            # encounter campaign on every core (Dask)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.sim.report import (
    default_encounter_model,
    default_scenario_dir,
    load_scenarios,
    results_table,
    run_many,
    write_report,
)
from spherical_vpc_ros.sim.scenario import Scenario, with_seed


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


def cmd_detect(args: argparse.Namespace) -> int:
    """Run the detector over one's own image files; score against labels if given."""
    import csv
    import math

    import cv2

    from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector

    files = sorted(
        p
        for pattern in args.images
        for p in (Path(pattern).glob("*") if Path(pattern).is_dir() else [Path(pattern)])
        if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
    )
    if not files:
        print("no images found", file=sys.stderr)
        return 2
    labels: dict[str, tuple[float, float]] = {}
    if args.labels:
        with open(args.labels, encoding="utf-8") as stream:
            for row in csv.DictReader(stream):
                labels[Path(row["file"]).name] = (float(row["u"]), float(row["v"]))
    mask = cv2.imread(str(args.mask), cv2.IMREAD_GRAYSCALE) if args.mask else None
    detector = PointDetector(DetectorSettings(max_candidates=args.candidates))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    hits = misses = false_alarms = 0
    errors: list[float] = []
    times: list[float] = []
    with open(args.out, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(["file", "time_s", "u", "v", "score", "snr", "track_id", "coasting"])
        for k, path in enumerate(files):
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            encoding = (
                "mono16"
                if image is not None and image.dtype.name == "uint16"
                else ("bgr8" if image is not None and image.ndim == 3 else "mono8")
            )
            if image is not None and image.ndim == 3 and image.shape[2] == 4:
                image = image[:, :, :3]
            result = detector.process(
                image if image is not None else np.empty(0), encoding, k / args.fps, mask=mask
            )
            times.append(result.processing_time_s)
            for d in result.detections:
                writer.writerow(
                    [
                        path.name,
                        f"{d.time_s:.4f}",
                        f"{d.u:.3f}",
                        f"{d.v:.3f}",
                        f"{d.score:.2f}",
                        f"{d.snr:.2f}",
                        d.track_id,
                        d.coasting,
                    ]
                )
            truth = labels.get(path.name)
            if truth is not None:
                near = [math.hypot(d.u - truth[0], d.v - truth[1]) for d in result.detections]
                good = [e for e in near if e <= 2.0]
                hits += bool(good)
                misses += not good
                errors += good[:1]
                false_alarms += sum(e > 3.0 for e in near)
    print(
        f"{len(files)} frames, {detector.counters.rejected} rejected, median "
        f"{1e3 * float(np.median(times)):.2f} ms/frame; detections: {args.out}"
    )
    if labels:
        rms = math.sqrt(float(np.mean(np.square(errors)))) if errors else math.nan
        print(
            f"labelled frames: Pd = {hits / max(1, hits + misses):.3f}, localisation RMS = "
            f"{rms:.2f} px, false alarms per frame = {false_alarms / len(files):.4f}"
        )
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """An encounter-model campaign (serial, LocalCluster or a Dask scheduler)."""
    import time

    from spherical_vpc_ros.sim.encounters import EncounterModel
    from spherical_vpc_ros.sim.montecarlo import run_campaign
    from spherical_vpc_ros.sim.montecarlo_report import ENVELOPE_WARNING_S, write_report
    from spherical_vpc_ros.sim.scenario import load_scenario

    model_path = args.model or default_encounter_model()
    model = EncounterModel.from_yaml(model_path)
    base = load_scenario(args.base) if args.base else None
    start = time.perf_counter()
    rows = run_campaign(
        model,
        args.runs,
        args.out,
        campaign_seed=args.seed,
        scheduler=args.scheduler,
        workers=args.workers,
        batch_size=args.batch_size,
        base=base,
        progress=not args.no_progress,
    )
    epsilon = (base.vpc if base else Scenario().vpc).avoidance.stop_threshold
    stats = write_report(rows, args.out, epsilon=epsilon, title=f"Campaign {model_path}")
    overall = stats["overall"]
    low, high = overall["violation_rate_95ci"]
    print(
        f"{overall['runs']} encounters in {time.perf_counter() - start:.0f} s: "
        f"{overall['violations']} violations (95 % CI {low:.3f}–{high:.3f}), "
        f"{overall['errors']} errors, {overall['solver_failures']} solver failures; "
        f"{overall['unavoidable']} unavoidable ({overall['unavoidable_violations']} violated); "
        f"warned ≥ {ENVELOPE_WARNING_S:g} s: {overall['warned_violations']} violations in "
        f"{overall['warned_runs']}"
    )
    for name, group in stats["by_class"].items():
        miss = group["miss_distance_m"] or {}
        print(
            f"  {name:16s} {group['violations']:4d}/{group['runs']:<5d} "
            f"min miss {miss.get('min', float('nan')):.2f} m, "
            f"{group['unavoidable']} unavoidable"
        )
    print(f"written to {args.out}/ (encounters.parquet, stats.json, report.md)")
    return 0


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
    mc = sub.add_parser("montecarlo", help="encounter-model campaign (Dask), statistics, report")
    mc.add_argument("--model", type=Path, default=None, help="encounter model YAML")
    mc.add_argument("--runs", type=int, default=100)
    mc.add_argument("--seed", type=int, default=0, help="campaign seed")
    mc.add_argument(
        "--scheduler",
        default=None,
        help="'serial', or a Dask scheduler address tcp://host:8786 (default: LocalCluster)",
    )
    mc.add_argument("--workers", type=int, default=None, help="LocalCluster processes (all cores)")
    mc.add_argument("--batch-size", type=int, default=10, help="encounters per task")
    mc.add_argument("--base", type=Path, default=None, help="scenario YAML for vpc/mocap/wind")
    mc.add_argument("--no-progress", action="store_true")
    mc.add_argument("--out", type=Path, default=Path("runs/montecarlo"))
    mc.set_defaults(func=cmd_montecarlo)
    detect = sub.add_parser("detect", help="run the point detector over your own images")
    detect.add_argument("images", nargs="+", help="image files or directories (sorted order)")
    detect.add_argument("--labels", type=Path, help="CSV with columns file,u,v (truth, px)")
    detect.add_argument("--mask", type=Path, help="sky mask image (nonzero = sky)")
    detect.add_argument("--fps", type=float, default=30.0, help="frame rate for time stamps")
    detect.add_argument("--candidates", type=int, default=1, help="ranked candidates per frame")
    detect.add_argument("--out", type=Path, default=Path("runs/detections.csv"))
    detect.set_defaults(func=cmd_detect)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``svpc_sim``."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ConfigError as error:  # a bad scenario or setting: say what and where, no traceback
        print(f"svpc_sim: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

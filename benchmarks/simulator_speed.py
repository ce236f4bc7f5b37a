"""Simulator speed on the fig. 5 encounter, and whether a change altered its trajectory.

Runs one scenario (default fig. 5: 22 s, 550 control steps, 2200 mocap samples) ``--runs``
times in this process after one warm-up run, and prints each run's ``realtime_factor``
(simulated time / wall time of the loop, as in ``metrics.json``) and their median, minimum
and maximum. This machine is a shared virtual machine: single runs vary by ±20 %, so the
median is the figure to quote.

``--save-reference FILE`` stores the trajectory (every numeric ``series.csv`` column but
the solve time); ``--reference FILE`` compares this run's trajectory with a stored one and
prints the largest absolute difference (a speed-up must leave it below 1e-6). To check a
change: save a reference on the old commit, then compare on the new one.

    .venv/bin/python benchmarks/simulator_speed.py [--runs 9] [--reference old.npz]

Last line: ``realtime_factor_median=<f> realtime_factor_min=<f> max_trajectory_diff=<f|none>``.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np

from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "fig5.yaml"
#: Timing, not trajectory: excluded from the comparison.
TIMING_COLUMNS = ("solve_time_ms",)


def trajectory(series: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The series columns a speed-up must not change."""
    return {name: values for name, values in series.items() if name not in TIMING_COLUMNS}


def largest_difference(now: dict[str, np.ndarray], reference: dict[str, np.ndarray]) -> float:
    """Largest |now − reference| over shared columns (NaN where both are NaN counts as 0);
    inf if the columns or lengths differ."""
    if set(now) != set(reference):
        return float("inf")
    worst = 0.0
    for name, values in now.items():
        old = reference[name]
        if old.shape != values.shape:
            return float("inf")
        both_nan = np.isnan(values) & np.isnan(old)
        if np.any(np.isnan(values) != np.isnan(old)):
            return float("inf")
        diff = np.abs(values[~both_nan] - old[~both_nan])
        worst = max(worst, float(diff.max()) if diff.size else 0.0)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", type=Path, default=SCENARIO)
    parser.add_argument("--runs", type=int, default=9, help="timed runs after one warm-up")
    parser.add_argument("--save-reference", type=Path, help="write this run's trajectory here")
    parser.add_argument("--reference", type=Path, help="compare with this stored trajectory")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    result = run_scenario(scenario)  # warm-up: compiled kernels and solver loaded
    factors = []
    for run in range(args.runs):
        result = run_scenario(scenario)
        factors.append(float(result.metrics["realtime_factor"]))
        print(
            f"run {run + 1}: realtime_factor={factors[-1]:.1f} "
            f"wall_ms={1e3 * result.metrics['wall_time_s']:.1f}"
        )
    now = trajectory(result.series)
    if args.save_reference:
        np.savez_compressed(args.save_reference, **now)
        print(f"trajectory saved to {args.save_reference}")
    diff = "none"
    if args.reference:
        with np.load(args.reference) as stored:
            diff = f"{largest_difference(now, {k: stored[k] for k in stored.files}):.3g}"
    print(
        f"scenario={scenario.name} duration_s={result.metrics['duration_s']:.2f} "
        f"runs={args.runs} realtime_factor_max={max(factors):.1f}"
    )
    print(
        f"realtime_factor_median={statistics.median(factors):.1f} "
        f"realtime_factor_min={min(factors):.1f} max_trajectory_diff={diff}"
    )


if __name__ == "__main__":
    main()

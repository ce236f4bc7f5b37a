"""Monte Carlo statistics of miss distance over many randomised encounters.

Each run perturbs a base scenario: the object's start position (uniform in a box around the
nominal), its velocity (random direction, speed up to ``max_object_speed``), the aircraft's
initial heading, and the noise seed. Figures: miss distance (minimum range) distribution and
percentiles, safety-sphere violation rate with a 95 % Wilson interval, stop rate and stop
times, solver failures.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from spherical_vpc_ros.core.vpc.solver import VpcSolver
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.scenario import Scenario


def randomised(
    base: Scenario,
    rng: np.random.Generator,
    *,
    position_spread_m: float,
    max_object_speed: float,
    heading_spread: float,
    seed: int,
) -> Scenario:
    """One perturbed copy of ``base``."""
    position = np.array(base.object.position_ned) + rng.uniform(-1, 1, 3) * position_spread_m
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    velocity = direction * rng.uniform(0.0, max_object_speed)
    aircraft = replace(
        base.aircraft, yaw=base.aircraft.yaw + rng.uniform(-heading_spread, heading_spread)
    )
    px, py, pz = (float(v) for v in position)
    vx, vy, vz = (float(v) for v in velocity)
    obj = replace(base.object, position_ned=(px, py, pz), velocity_ned=(vx, vy, vz))
    return replace(base, aircraft=aircraft, object=obj, seed=seed, name=f"{base.name}_mc{seed}")


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def monte_carlo(
    base: Scenario,
    runs: int,
    *,
    seed: int = 0,
    position_spread_m: float = 0.3,
    max_object_speed: float = 0.1,
    heading_spread: float = math.radians(10.0),
) -> dict[str, Any]:
    """Run ``runs`` perturbed encounters; return the statistics and per-run rows."""
    rng = np.random.default_rng(seed)
    solver = VpcSolver(base.vpc)
    rows = []
    for k in range(runs):
        scenario = randomised(
            base,
            rng,
            position_spread_m=position_spread_m,
            max_object_speed=max_object_speed,
            heading_spread=heading_spread,
            seed=seed * 100_000 + k,
        )
        solver.reset()
        solver.reset_counters()  # per-run failure counts, not cumulative ones
        m = run_scenario(scenario, solver=solver).metrics
        rows.append(
            {
                "run": k,
                "min_range_m": m["min_range_m"],
                "violated_safety": m["violated_safety"],
                "stop_time_s": m["stop_time_s"],
                "solver_failures": m["solver_failures"],
                "object_position_ned": list(scenario.object.position_ned),
                "object_velocity_ned": list(scenario.object.velocity_ned),
            }
        )
    ranges = np.array([r["min_range_m"] for r in rows])
    violations = sum(r["violated_safety"] for r in rows)
    stops = [r["stop_time_s"] for r in rows if r["stop_time_s"] is not None]
    low, high = wilson_interval(violations, runs)
    return {
        "scenario": base.name,
        "runs": runs,
        "seed": seed,
        "position_spread_m": position_spread_m,
        "max_object_speed_mps": max_object_speed,
        "heading_spread_deg": math.degrees(heading_spread),
        "miss_distance_m": {
            "min": float(ranges.min()),
            "p5": float(np.percentile(ranges, 5)),
            "median": float(np.median(ranges)),
            "mean": float(ranges.mean()),
            "max": float(ranges.max()),
        },
        "safety_violations": int(violations),
        "violation_rate_95ci": [low, high],
        "stop_rate": len(stops) / runs,
        "stop_time_s_median": float(np.median(stops)) if stops else None,
        "solver_failures": int(sum(r["solver_failures"] for r in rows)),
        "rows": rows,
    }


def write_monte_carlo(result: dict[str, Any], out: Path, safety_radius_m: float) -> Path:
    """``stats.json`` and a miss-distance histogram ``miss_distance.png`` in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(result, indent=2) + "\n")
    ranges = [r["min_range_m"] for r in result["rows"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(ranges, bins=20, color="0.4")
    ax.axvline(safety_radius_m, color="r", ls="--", label="safety sphere")
    ax.set(
        xlabel="miss distance (m)",
        ylabel="encounters",
        title=f"{result['scenario']}: {result['runs']} randomised encounters",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "miss_distance.png", dpi=90)
    plt.close(fig)
    return out

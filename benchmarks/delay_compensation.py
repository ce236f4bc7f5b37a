"""Image-delay compensation on the fig. 4 camera encounter: tracking with it off and on.

The fig. 4 camera encounter (spiral tracking of the paper's s*, a real camera section) is
flown with ``sensor.delay_s`` of 0.04, 0.1, 0.15, 0.25 and 0.3 s, with
``avoidance.delay_compensation`` off and on. For each run it prints the total variation
of the yaw-rate command (Σ|Δu_ω|, rad/s: how much the command chatters), the RMS error of
the *true* feature from s* (σ and γ, over AVOID: how well the spiral is tracked) and the
minimum range.

    .venv/bin/python benchmarks/delay_compensation.py [--seeds 3]

Each delay's row pair ends with the off/on ratios of both figures. At 0.15 s and less the
run is noise-limited, not delay-limited: the chatter comes from the mocap and pixel noise
(noise-free, the TV is ≈ 2.4 off and 1.0 on at 0.15 s), and compensation halves it at every
delay mostly by starting the VPC from the compensator's ω_z, not the noisy estimate
(``avoidance.yaw_rate_observer_s``); the RMS error there is mostly the σ offset the cost
(22) leaves in both runs (docs/math.md). The uncompensated loop starts to oscillate between
0.2 and 0.3 s.

Last line (at 0.15 s, the issue's figure): ``tv_ratio=<off/on> error_ratio=<off/on>``
(targets ≥ 1.4 both), and ``sphere_kept=<true|false>`` for both runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from spherical_vpc_ros.core.angles import wrap_to_pi
from spherical_vpc_ros.core.vpc.avoider import Mode
from spherical_vpc_ros.sim.closed_loop import MODE_CODES, run_scenario
from spherical_vpc_ros.sim.scenario import scenario_from_dict

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "fig4_camera.yaml"
DELAYS_S = (0.04, 0.1, 0.15, 0.25, 0.3)
REPORTED_DELAY_S = 0.15


def tracking(delay_s: float, compensate: bool, seed: int) -> dict[str, float]:
    """One run's figures."""
    data: dict[str, Any] = yaml.safe_load(SCENARIO.read_text())
    data["name"] = "fig4_camera"
    data["seed"] = seed
    data["sensor"]["delay_s"] = delay_s
    data["vpc"]["avoidance"]["delay_compensation"] = compensate
    result = run_scenario(scenario_from_dict(data))
    s = result.series
    avoiding = s["mode"] == MODE_CODES[Mode.AVOID]
    error = np.concatenate(
        [
            (s["sigma_true"] - s["sigma_ref"])[avoiding],
            wrap_to_pi(s["gamma_true"] - s["gamma_ref"])[avoiding],
        ]
    )
    command = s["yaw_rate_cmd"][avoiding]
    return {
        "tv": float(np.abs(np.diff(command)).sum()),
        "rms": float(np.sqrt(np.mean(error**2))),
        "min_range_m": float(result.metrics["min_range_m"]),
        "violated": bool(result.metrics["violated_safety"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="noise seeds averaged per run")
    args = parser.parse_args()
    seeds = range(1, args.seeds + 1)
    print(f"fig. 4 camera encounter, {args.seeds} seed(s) each; AVOID only")
    print(
        "| delay (s) | compensation | yaw-rate cmd TV (rad/s) | RMS feature error (deg) "
        "| min range (m) | TV off/on | error off/on |"
    )
    print("|---|---|---|---|---|---|---|")
    reported: dict[bool, dict[str, float]] = {}
    for delay in DELAYS_S:
        pair: dict[bool, dict[str, float]] = {}
        for compensate in (False, True):
            runs = [tracking(delay, compensate, seed) for seed in seeds]
            figures = {
                "tv": float(np.mean([r["tv"] for r in runs])),
                "rms": float(np.mean([r["rms"] for r in runs])),
                "min_range_m": float(min(r["min_range_m"] for r in runs)),
                "violated": any(r["violated"] for r in runs),
            }
            pair[compensate] = figures
            ratios = (
                f"{pair[False]['tv'] / figures['tv']:.2f} | "
                f"{pair[False]['rms'] / figures['rms']:.2f} |"
                if compensate
                else " | |"
            )
            print(
                f"| {delay:.2f} | {'on' if compensate else 'off'} | {figures['tv']:.2f} | "
                f"{np.degrees(figures['rms']):.2f} | {figures['min_range_m']:.2f} | {ratios}"
            )
        if delay == REPORTED_DELAY_S:
            reported = pair
    off, on = reported[False], reported[True]
    kept = not off["violated"] and not on["violated"]
    print(
        f"tv_ratio={off['tv'] / on['tv']:.2f} error_ratio={off['rms'] / on['rms']:.2f} "
        f"sphere_kept={'true' if kept else 'false'}"
    )


if __name__ == "__main__":
    main()

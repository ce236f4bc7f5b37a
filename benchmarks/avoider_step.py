"""The avoider's share of the image-to-command latency: time per control step, in flight.

Flies an encounter in the simulator (default: the fig. 4 camera encounter, 30 s, 750 steps)
and times, at every control step, ``VpcAvoider.step`` — the mode logic, the delay
compensation and the solve, everything the command waits for — and ``finish_step``, the
work the node does after publishing the command (the evasion guard's motion fit, 1–3 ms
every 0.2 s while engaged). "Inline" is their sum: the step as it was when the fit ran
before the command. Prints median, p95 and the worst of each (ms), then a
machine-readable last line: ``command_path_p95_ms=<f> inline_p95_ms=<f> ratio=<inline/command>``.

The graph benchmark (benchmarks/graph_latency.py) does not show this: its object sits still
in the image while the aircraft flies straight, so the fit has nothing to fit and returns
at once.

    .venv/bin/python benchmarks/avoider_step.py [--scenario config/scenarios/fig5.yaml]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from spherical_vpc_ros.core.vpc.avoider import VpcAvoider
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "fig4_camera.yaml"


def timed_flight(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Seconds spent in ``step`` and in ``finish_step`` at every control step of one run."""
    command_path: list[float] = []
    deferred: list[float] = []
    step = VpcAvoider.step

    def timed_step(self: VpcAvoider, state: Any, feature: Any) -> Any:
        self.finish_step()  # (normally already done after the last command)
        began = time.perf_counter()
        output = step(self, state, feature)
        commanded = time.perf_counter()
        self.finish_step()
        command_path.append(commanded - began)
        deferred.append(time.perf_counter() - commanded)
        return output

    VpcAvoider.step = timed_step  # type: ignore[method-assign]
    try:
        run_scenario(load_scenario(path))
    finally:
        VpcAvoider.step = step  # type: ignore[method-assign]
    return np.array(command_path), np.array(deferred)


def summary(name: str, seconds: np.ndarray) -> str:
    ms = seconds * 1e3
    return (
        f"{name:<34} median {np.median(ms):6.3f}  p95 {np.percentile(ms, 95):6.3f}  "
        f"max {ms.max():6.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    args = parser.parse_args()
    timed_flight(args.scenario)  # warm-up: caches, the solver's first calls
    command_path, deferred = timed_flight(args.scenario)
    inline = command_path + deferred
    print(f"{args.scenario.name}: {len(command_path)} control steps")
    print(summary("step (the command waits for it)", command_path))
    print(summary("finish_step (after the command)", deferred))
    print(summary("inline (both before the command)", inline))
    p95, inline_p95 = np.percentile(command_path, 95) * 1e3, np.percentile(inline, 95) * 1e3
    print(
        f"command_path_p95_ms={p95:.3f} inline_p95_ms={inline_p95:.3f} "
        f"ratio={inline_p95 / p95:.2f}"
    )


if __name__ == "__main__":
    main()

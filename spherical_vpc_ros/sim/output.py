"""Writing a run to disk: metrics.json, series.csv and the figure."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from spherical_vpc_ros.sim.closed_loop import COLUMNS, SimulationResult
from spherical_vpc_ros.sim.plots import plot_run


def write_result(result: SimulationResult, directory: Path, *, plot: bool = True) -> Path:
    """Write one run into ``directory`` (created) and return it."""
    directory.mkdir(parents=True, exist_ok=True)
    metrics = dict(result.metrics)
    metrics["events"] = [{"time_s": t, "event": name} for t, name in result.events]
    (directory / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    with open(directory / "series.csv", "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        columns = [result.series[name] for name in COLUMNS]
        for row in zip(*columns, strict=True):
            writer.writerow([f"{value:.6g}" for value in row])
    if plot:
        plot_run(
            result.series,
            result.metrics,
            directory / "figure.png",
            title=result.scenario.description or result.scenario.name,
        )
    return directory

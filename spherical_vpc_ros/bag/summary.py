"""Summary and paper-style plot of an encounter recorded in a bag."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from spherical_vpc_ros.bag.reader import encounter_series, messages, topic_counts


def _object_along_truth(truth: np.ndarray, obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Object position interpolated at the truth stamps (ENU), and the range there."""
    object_at = np.column_stack([np.interp(truth[:, 0], obj[:, 0], obj[:, k]) for k in (1, 2, 3)])
    return object_at, np.linalg.norm(truth[:, 1:] - object_at, axis=1)


def _safety_circle(ax: plt.Axes, x: float, y: float, radius: float) -> None:
    theta = np.linspace(0, 2 * np.pi, 100)
    ax.plot(x + radius * np.cos(theta), y + radius * np.sin(theta), "r-", lw=0.8)


def summarise(path: str | Path, *, safety_radius_m: float = 0.5) -> dict[str, Any]:
    """Minimum range, safety, engage/stop times, solve times and counts from a bag."""
    series = encounter_series(path)
    truth, obj = series["truth"], series["object"]
    out: dict[str, Any] = {"bag": str(path), "safety_radius_m": safety_radius_m}
    # Scenario time starts with the first mocap sample (the sim holds the world until the
    # graph is up); bag times are the recorder's clock (sim time).
    start = next((t_ns * 1e-9 for _, t_ns, _ in messages(path, ["/mocap/pose"])), 0.0)
    out["scenario_start_s"] = start
    if len(truth) and len(obj):
        _, ranges = _object_along_truth(truth, obj)
        i = int(np.argmin(ranges))
        out.update(
            min_range_m=float(ranges[i]),
            min_range_time_s=float(truth[i, 0]) - start,
            violated_safety=bool(ranges[i] < safety_radius_m),
        )
    modes, times = list(series["modes"]), series["mode_times"] - start
    out["modes"] = modes
    out["engaged_time_s"] = next(
        (float(t) for t, m in zip(times, modes, strict=True) if m == "avoid"), None
    )
    out["stop_time_s"] = next(
        (float(t) for t, m in zip(times, modes, strict=True) if m == "resume"), None
    )
    solve = [msg.data for _, _, msg in messages(path, ["/vpc/solve_time_ms"])]
    solve = [s for s in solve if np.isfinite(s)]
    out["solver_ms_median"] = float(np.median(solve)) if solve else None
    out["solver_ms_max"] = float(np.max(solve)) if solve else None
    out["messages"] = {topic: count for topic, (_, count) in sorted(topic_counts(path).items())}
    return out


def plot_bag(path: str | Path, output: Path, *, safety_radius_m: float = 0.5) -> Path:
    """Top view, side view, range and J_OPT of the recorded encounter."""
    s = encounter_series(path)
    truth, obj, cost = s["truth"], s["object"], s["cost"]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    if len(truth) and len(obj):
        object_at, ranges = _object_along_truth(truth, obj)
        i = int(np.argmin(ranges))
        axes[0].plot(truth[:, 1], truth[:, 2], "k-", label="aircraft")
        axes[0].plot(obj[:, 1], obj[:, 2], "r--", label="object")
        _safety_circle(axes[0], object_at[i, 0], object_at[i, 1], safety_radius_m)
        axes[0].set(xlabel="east (m)", ylabel="north (m)", title="top view", aspect="equal")
        axes[0].legend(fontsize=7)
        axes[1].plot(truth[:, 2], truth[:, 3], "k-")
        _safety_circle(axes[1], object_at[i, 1], object_at[i, 2], safety_radius_m)
        axes[1].set(xlabel="north (m)", ylabel="up (m)", title="side view", aspect="equal")
        axes[2].plot(truth[:, 0], ranges, "m-")
        axes[2].axhline(safety_radius_m, color="r", ls=":")
        axes[2].set(xlabel="t (s)", ylabel="range (m)", title="range to the object")
    if len(cost):
        finite = np.isfinite(cost[:, 1]) & (cost[:, 1] > 0)
        axes[3].semilogy(cost[finite, 0], cost[finite, 1], "k-")
    for t, m in zip(s["mode_times"], s["modes"], strict=True):
        axes[3].axvline(t, color="g" if m == "resume" else "b", ls=":", lw=0.8)
    axes[3].set(xlabel="t (s)", ylabel="J_OPT", title="objective (green: stop)")
    fig.suptitle(f"recorded encounter: {Path(path).name}")
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=90)
    plt.close(fig)
    return output

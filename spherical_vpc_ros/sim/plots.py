"""Paper-style figures of one run (figs. 2, 4–8): paths, feature error, yaw, J_OPT, controls."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from spherical_vpc_ros.core.angles import angle_diff


def _circle(ax: plt.Axes, x: float, y: float, radius: float) -> None:
    theta = np.linspace(0, 2 * math.pi, 100)
    ax.plot(x + radius * np.cos(theta), y + radius * np.sin(theta), "r-", lw=0.8)
    ax.plot([x], [y], "ro", ms=4)


def plot_run(
    series: dict[str, np.ndarray],
    metrics: dict,
    path: Path,
    *,
    title: str = "",
) -> Path:
    """Write a 2×3 panel PNG of one run and return its path."""
    t = series["t"]
    stop = metrics.get("stop_time_s")
    stop_index = int(np.searchsorted(t, stop)) if stop is not None else None
    radius = metrics.get("safety_radius_m", 0.5)
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    # Paths: x = east, y = north (top view); altitude = −down (side view).
    ax = axes[0, 0]
    ax.plot(series["east"], series["north"], "k-", lw=1.2, label="aircraft")
    ax.plot(series["object_east"], series["object_north"], "r--", lw=0.8, label="object")
    closest = int(np.argmin(series["range"]))
    _circle(ax, series["object_east"][closest], series["object_north"][closest], radius)
    if stop_index is not None and stop_index < len(t):
        ax.plot(
            series["east"][stop_index], series["north"][stop_index], "go", ms=7, label="J_OPT ≤ ε"
        )
    ax.set(xlabel="east (m)", ylabel="north (m)", title="top view", aspect="equal")
    ax.legend(fontsize=7)
    ax = axes[1, 0]
    ax.plot(series["north"], -series["down"], "k-", lw=1.2)
    ax.plot(series["object_north"], -series["object_down"], "r--", lw=0.8)
    _circle(ax, series["object_north"][closest], -series["object_down"][closest], radius)
    if stop_index is not None and stop_index < len(t):
        ax.plot(series["north"][stop_index], -series["down"][stop_index], "go", ms=7)
    ax.set(xlabel="north (m)", ylabel="altitude (m)", title="side view", aspect="equal")
    # Feature error.
    ax = axes[0, 1]
    d_sigma = np.degrees(series["sigma_true"] - series["sigma_ref"])
    d_gamma = np.degrees(angle_diff(series["gamma_true"], series["gamma_ref"]))
    ax.plot(t, d_sigma, label="σ − σ*")
    ax.plot(t, d_gamma, label="γ ⊖ γ*")
    ax.set(xlabel="t (s)", ylabel="feature error (deg)", title="feature error")
    ax.legend(fontsize=7)
    # Yaw and range.
    ax = axes[1, 1]
    ax.plot(t, np.degrees(series["yaw"]), "b-", label="ψ (deg)")
    ax.set(xlabel="t (s)", ylabel="yaw (deg)", title="yaw and range")
    ax2 = ax.twinx()
    ax2.plot(t, series["range"], "m-", lw=0.8, label="range (m)")
    ax2.axhline(radius, color="r", lw=0.6, ls=":")
    ax2.set_ylabel("range (m)")
    # Objective.
    ax = axes[0, 2]
    cost = series["cost"]
    ax.semilogy(t, np.where(np.isfinite(cost) & (cost > 0), cost, np.nan), "k-")
    if stop_index is not None and stop_index < len(t):
        ax.semilogy(t[stop_index], cost[stop_index], "go", ms=7)
    ax.set(xlabel="t (s)", ylabel="J_OPT", title="objective")
    # Controls.
    ax = axes[1, 2]
    ax.plot(t, series["thrust_cmd"], "k-", lw=0.8, label="u_T (N)")
    ax.set(xlabel="t (s)", ylabel="thrust (N)", title="controls")
    ax2 = ax.twinx()
    ax2.plot(t, series["yaw_rate_cmd"], "r-", lw=0.8, label="u_ω (rad/s)")
    ax2.set_ylabel("yaw-rate command (rad/s)")
    fig.suptitle(title or metrics.get("scenario", ""))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

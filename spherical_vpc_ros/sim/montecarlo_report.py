"""Statistics and the report of a Monte Carlo campaign (``stats.json``, ``report.md``).

Violation rates carry exact (Clopper–Pearson) 95 % intervals from
``scipy.stats.binomtest(k, n).proportion_ci()``: with 0 violations in n encounters the
upper bound is ≈ 3.7/n, the figure a safety case can quote.

The stop-decision ROC treats "J_OPT ≤ ε" as a detector of "safe to stop now" (see
:func:`.montecarlo._stop_decision_samples`): a true positive stops when resuming the course
would keep the sphere, a false positive stops when the object would then come inside it.
Sweeping ε traces the curve; the configured ε is marked.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import trapezoid
from scipy.stats import binomtest

#: Object-speed bands (multiples of the aircraft's speed) of the violation-rate plot.
SPEED_BANDS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0)

#: The warning (s) of the stated envelope's detection bound: the avoider's first detection
#: at least this long before the object, both flying straight on, would enter the sphere
#: (row ``warning_s``, sim.encounters.warning_time). Less is a detection at the sphere.
ENVELOPE_WARNING_S = 0.2


def violation_interval(violations: int, runs: int) -> tuple[float, float]:
    """Exact 95 % interval of the violation probability."""
    if runs == 0:
        return 0.0, 1.0
    ci = binomtest(violations, runs).proportion_ci(confidence_level=0.95)
    return float(ci.low), float(ci.high)


def _no_escape_found(row: dict[str, Any]) -> bool:
    """Did the escape oracle's best escape break the sphere too? (False where it was not
    run: rows of older campaigns count as escapable.)"""
    best = row.get("best_escape_m")
    return best is not None and math.isfinite(best) and best < row["safety_radius_m"]


def _warned(row: dict[str, Any]) -> bool:
    """Was the object first detected at least ENVELOPE_WARNING_S before it would enter the
    sphere? (False where unknown: rows of older campaigns.)"""
    warning = row.get("warning_s")
    return warning is not None and warning >= ENVELOPE_WARNING_S  # nan compares False


def _group_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if not r["error"]]
    n = len(ok)
    violations = sum(bool(r["violated_safety"]) for r in ok)
    miss = np.array([r["min_range_m"] for r in ok], dtype=float)
    reasons = [r.get("stop_reason") or "" for r in ok]  # absent in older batch files
    low, high = violation_interval(violations, n)
    avoidable = [r for r in ok if not r.get("unavoidable", False)]
    avoidable_violations = sum(bool(r["violated_safety"]) for r in avoidable)
    at_the_limit = sum(bool(r["violated_safety"]) and _no_escape_found(r) for r in avoidable)
    warned = [r for r in avoidable if _warned(r)]
    warned_violations = sum(bool(r["violated_safety"]) for r in warned)

    def quantiles(values: np.ndarray) -> dict[str, float] | None:
        if len(values) == 0:
            return None
        q = np.quantile(values, [0.0, 0.01, 0.05, 0.5, 0.95, 1.0])
        return dict(zip(("min", "p1", "p5", "median", "p95", "max"), map(float, q), strict=True))

    def column(name: str) -> np.ndarray:
        return np.array([r[name] for r in ok], dtype=float)

    return {
        "runs": len(rows),
        "errors": len(rows) - n,
        "violations": violations,
        "violation_rate": violations / n if n else None,
        "violation_rate_95ci": [low, high],
        # Unavoidable encounters (sim.encounters.is_unavoidable) apart: still in the totals.
        "unavoidable": n - len(avoidable),
        "unavoidable_violations": violations - avoidable_violations,
        "avoidable_violations": avoidable_violations,
        "avoidable_violation_rate_95ci": list(
            violation_interval(avoidable_violations, len(avoidable))
        ),
        # ... of which no constant full-effort escape kept the sphere (sim.escape_oracle)
        "avoidable_violations_no_escape_found": at_the_limit,
        # ... inside the envelope's detection bound (first detected ≥ ENVELOPE_WARNING_S
        # before the straight-line sphere entry)
        "warned_runs": len(warned),
        "warned_violations": warned_violations,
        "warned_violation_rate_95ci": list(violation_interval(warned_violations, len(warned))),
        "miss_distance_m": quantiles(miss),
        "cpa_no_avoid_m_max": float(column("cpa_no_avoid_m").max()) if n else None,
        "stop_rate": reasons.count("stopped") / n if n else None,  # J_OPT ≤ ε
        "timeout_rate": reasons.count("stopped_timeout") / n if n else None,
        "resumed_rate": sum(bool(r["resumed"]) for r in ok) / n if n else None,
        "time_in_avoidance_s": quantiles(column("time_in_avoidance_s")),
        "altitude_excursion_m": quantiles(column("altitude_excursion_m")),
        "extra_path_m": quantiles(column("extra_path_m")),
        "solver_failures": int(sum(r["solver_failures"] for r in ok)),
        "runs_with_solver_failures": sum(r["solver_failures"] > 0 for r in ok),
        "wall_time_s": float(sum(r["wall_time_s"] for r in rows)),
    }


def campaign_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Overall and per-class figures, per speed band, and the stop-decision ROC."""
    classes = sorted({r["class"] for r in rows})
    return {
        "overall": _group_stats(rows),
        "by_class": {c: _group_stats([r for r in rows if r["class"] == c]) for c in classes},
        "by_speed_ratio": speed_bands(rows),
        "stop_roc": stop_roc(rows),
    }


def speed_bands(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Violation rate and interval per object-speed band."""
    bands = []
    for lo, hi in itertools.pairwise(SPEED_BANDS):
        inside = [
            r
            for r in rows
            if not r["error"]
            and lo <= r["speed_ratio"] < hi + (1e-9 if hi == SPEED_BANDS[-1] else 0)
        ]
        k = sum(bool(r["violated_safety"]) for r in inside)
        low, high = violation_interval(k, len(inside))
        bands.append(
            {
                "speed_ratio": [lo, hi],
                "runs": len(inside),
                "violations": k,
                "rate": k / len(inside) if inside else None,
                "rate_95ci": [low, high],
            }
        )
    return bands


def stop_roc(rows: list[dict[str, Any]], points: int = 60) -> dict[str, Any] | None:
    """ROC of "stop when J_OPT ≤ ε" against "safe to stop", ε swept over the observed J."""
    cost = np.array([c for r in rows for c in (r["roc_cost"] or [])], dtype=float)
    safe = np.array([s for r in rows for s in (r["roc_safe"] or [])], dtype=bool)
    if len(cost) == 0 or safe.all() or not safe.any():
        return None
    thresholds = np.unique(np.quantile(cost, np.linspace(0, 1, points)))
    tpr = [float(np.mean(cost[safe] <= e)) for e in thresholds]
    fpr = [float(np.mean(cost[~safe] <= e)) for e in thresholds]
    order = np.argsort(fpr, kind="stable")
    f = np.concatenate([[0.0], np.array(fpr)[order], [1.0]])
    t = np.concatenate([[0.0], np.array(tpr)[order], [1.0]])
    return {
        "samples": len(cost),
        "safe_fraction": float(safe.mean()),
        "epsilon": [float(e) for e in thresholds],
        "true_positive_rate": tpr,
        "false_positive_rate": fpr,
        "auc": float(trapezoid(t, f)),
    }


def _operating_point(roc: dict[str, Any], epsilon: float) -> tuple[float, float]:
    k = int(np.searchsorted(roc["epsilon"], epsilon, side="right")) - 1
    k = min(max(k, 0), len(roc["epsilon"]) - 1)
    return roc["false_positive_rate"][k], roc["true_positive_rate"][k]


def write_report(
    rows: list[dict[str, Any]], out: Path, *, epsilon: float, title: str = "Monte Carlo campaign"
) -> dict[str, Any]:
    """``stats.json``, three plots and ``report.md`` in ``out``; returns the statistics."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = campaign_stats(rows)
    stats["stop_threshold_epsilon"] = epsilon
    (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    radius = _radius(rows)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name in sorted(stats["by_class"]):
        miss = np.sort([r["min_range_m"] for r in rows if r["class"] == name and not r["error"]])
        ax.step(miss, np.arange(1, len(miss) + 1) / max(1, len(miss)), where="post", label=name)
    ax.axvline(radius, color="r", ls="--", label="safety sphere")
    ax.set(xlabel="miss distance (m)", ylabel="fraction of encounters ≤ x", xlim=(0, None))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "miss_distance_cdf.png", dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    bands = [b for b in stats["by_speed_ratio"] if b["runs"]]
    centres = [sum(b["speed_ratio"]) / 2 for b in bands]
    ax.plot(centres, [b["rate"] for b in bands], "o-", color="k", label="violation rate")
    ax.fill_between(
        centres,
        [b["rate_95ci"][0] for b in bands],
        [b["rate_95ci"][1] for b in bands],
        color="0.8",
        label="95 % interval",
    )
    ax.set(xlabel="object speed / aircraft speed", ylabel="P(violation)", ylim=(0, 1))
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "violation_vs_speed.png", dpi=90)
    plt.close(fig)

    roc = stats["stop_roc"]
    if roc is not None:
        fig, ax = plt.subplots(figsize=(4.5, 4.5))
        order = np.argsort(roc["false_positive_rate"], kind="stable")
        fpr, tpr = np.array(roc["false_positive_rate"]), np.array(roc["true_positive_rate"])
        ax.plot(fpr[order], tpr[order], "k-")
        ax.plot(*_operating_point(roc, epsilon), "ro", label=f"ε = {epsilon:g}")
        ax.plot([0, 1], [0, 1], ":", color="0.6")
        ax.set(
            xlabel="P(J ≤ ε | not safe to stop)",
            ylabel="P(J ≤ ε | safe to stop)",
            title=f"stop decision, AUC {roc['auc']:.2f}",
        )
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "stop_roc.png", dpi=90)
        plt.close(fig)

    (out / "report.md").write_text(_markdown(stats, title, roc is not None), encoding="utf-8")
    return stats


def _radius(rows: list[dict[str, Any]]) -> float:
    values = {r["safety_radius_m"] for r in rows if r.get("safety_radius_m") is not None}
    return float(values.pop()) if len(values) == 1 else math.nan


def _no_escape_note(group: dict[str, Any]) -> str:
    """'(k no escape found) ' for a group with such violations, else nothing."""
    k = group.get("avoidable_violations_no_escape_found", 0)
    return f"({k} no escape found) " if k else ""


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _markdown(stats: dict[str, Any], title: str, with_roc: bool) -> str:
    lines = [
        f"# {title}",
        "",
        "Violations: minimum range inside the safety sphere; interval: exact 95 % "
        "(Clopper–Pearson). Miss distance = minimum range over the run. Unavoidable: no "
        "detection, the sphere broken before the first, or from the run's state then the "
        "object, both flying straight on, at some instant inside R wherever the aircraft "
        "could be by then inside the avoider's envelope and acceleration limits (its reach "
        "across and up or down bounded apart; sim.encounters.is_unavoidable); counted in the "
        "violations, and apart. Of the avoidable violations, those marked 'no escape "
        "found' broke the sphere under every constant full-effort command flown from the "
        "true state at the first detection with the object's motion known "
        "(sim.escape_oracle): at the physical limit as far as that search tells. "
        f"Warned ≥ {ENVELOPE_WARNING_S:g} s: the avoidable encounters first detected at "
        f"least {ENVELOPE_WARNING_S:g} s before the object, both flying straight on from "
        "then, would enter the sphere (the envelope's detection bound), and their "
        "violations.",
        "",
        "| class | runs | violations | rate [95 % CI] | unavoidable (violated) | "
        "avoidable violations [95 % CI] | "
        f"warned ≥ {ENVELOPE_WARNING_S:g} s: violations / runs [95 % CI] | "
        "miss min / p5 / median (m) | stopped (J ≤ ε) | timed out | "
        "resumed | avoiding median (s) | alt. excursion p95 (m) | extra path median (m) | "
        "solver failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = [*stats["by_class"].items(), ("**all**", stats["overall"])]
    for name, g in groups:
        miss = g["miss_distance_m"] or {}
        lines.append(
            f"| {name} | {g['runs']} | {g['violations']} | {_fmt(g['violation_rate'])} "
            f"[{g['violation_rate_95ci'][0]:.3f}, {g['violation_rate_95ci'][1]:.3f}] | "
            f"{g['unavoidable']} ({g['unavoidable_violations']}) | {g['avoidable_violations']} "
            f"{_no_escape_note(g)}[{g['avoidable_violation_rate_95ci'][0]:.3f}, "
            f"{g['avoidable_violation_rate_95ci'][1]:.3f}] | "
            f"{g['warned_violations']} / {g['warned_runs']} "
            f"[{g['warned_violation_rate_95ci'][0]:.3f}, "
            f"{g['warned_violation_rate_95ci'][1]:.3f}] | "
            f"{_fmt(miss.get('min'))} / {_fmt(miss.get('p5'))} / {_fmt(miss.get('median'))} | "
            f"{_fmt(g['stop_rate'])} | {_fmt(g['timeout_rate'])} | {_fmt(g['resumed_rate'])} | "
            f"{_fmt((g['time_in_avoidance_s'] or {}).get('median'), 1)} | "
            f"{_fmt((g['altitude_excursion_m'] or {}).get('p95'))} | "
            f"{_fmt((g['extra_path_m'] or {}).get('median'))} | {g['solver_failures']} |"
        )
    lines += ["", "![miss-distance CDF per class](miss_distance_cdf.png)", ""]
    lines += ["| object speed / aircraft speed | runs | violations | rate [95 % CI] |"]
    lines += ["|---|---|---|---|"]
    for b in stats["by_speed_ratio"]:
        lo, hi = b["speed_ratio"]
        lines.append(
            f"| {lo:g}–{hi:g} | {b['runs']} | {b['violations']} | {_fmt(b['rate'])} "
            f"[{b['rate_95ci'][0]:.3f}, {b['rate_95ci'][1]:.3f}] |"
        )
    lines += ["", "![violation rate vs object speed](violation_vs_speed.png)", ""]
    if with_roc:
        roc = stats["stop_roc"]
        fpr, tpr = _operating_point(roc, stats["stop_threshold_epsilon"])
        lines += [
            f"Stop decision (J_OPT ≤ ε as a detector of 'safe to stop'): AUC {roc['auc']:.2f} "
            f"over {roc['samples']} avoidance steps ({roc['safe_fraction']:.0%} safe); at the "
            f"configured ε = {stats['stop_threshold_epsilon']:g}: P(stop | safe) = {tpr:.2f}, "
            f"P(stop | not safe) = {fpr:.2f}.",
            "",
            "![ROC of the stop decision](stop_roc.png)",
            "",
        ]
    return "\n".join(lines)

"""Monte Carlo campaigns over the encounter model, serially or on a Dask cluster.

Encounter ``k`` of a campaign is class ``classes[k mod C]`` drawn with seed
``1_000_003 · campaign_seed + k`` (:func:`.encounters.draw_encounter`), so a campaign of N
encounters is the first N of an endless, reproducible plan: a rerun with more runs, or after
an interruption, only adds what is missing. Work goes out in batches; each finished batch is
written at once to ``<out>/batches/`` (Parquet), and ``<out>/encounters.parquet`` is the
union, sorted by id, rewritten at the end.

Each worker process builds (loads from the compiled cache) one solver per settings
structure and reuses it for every encounter, resetting its warm start and counters per run,
exactly as the serial path does: the rows are identical whichever scheduler ran them, apart
from ``wall_time_s``.
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spherical_vpc_ros.core.vpc.avoider import Mode
from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.core.vpc.solver import VpcSolver
from spherical_vpc_ros.sim.closed_loop import (
    MODE_CODES,
    SimulationResult,
    first_detection_row,
    object_offsets,
    run_scenario,
    true_state_at,
)
from spherical_vpc_ros.sim.encounters import (
    DetectionState,
    EncounterModel,
    as_triple,
    draw_encounter,
    is_unavoidable,
    warning_time,
)
from spherical_vpc_ros.sim.escape_oracle import escape_from_first_detection
from spherical_vpc_ros.sim.scenario import Scenario

#: Columns that measure this machine, not the encounter: excluded when comparing runs.
TIMING_COLUMNS = ("wall_time_s", "solver_ms_median")
#: Every ROC_STRIDE-th control step in avoidance is kept for the stop-decision ROC.
ROC_STRIDE = 5
_SEED_STRIDE = 1_000_003


@dataclass(frozen=True)
class EncounterTask:
    """What a worker needs to run encounter ``encounter_id`` (picklable)."""

    encounter_id: int
    class_name: str
    seed: int


def plan(model: EncounterModel, runs: int, campaign_seed: int = 0) -> list[EncounterTask]:
    """The first ``runs`` encounters of the campaign (classes in turn)."""
    names = sorted(model.classes)
    return [
        EncounterTask(k, names[k % len(names)], _SEED_STRIDE * campaign_seed + k)
        for k in range(runs)
    ]


@functools.lru_cache(maxsize=4)
def _solver(settings: VpcSettings) -> VpcSolver:
    """One solver per process and settings: loaded from the compiled cache once."""
    return VpcSolver(settings)


def run_encounter(
    model: EncounterModel, task: EncounterTask, base: Scenario | None = None
) -> dict[str, Any]:
    """Simulate one encounter; its row of ``encounters.parquet``."""
    start = time.perf_counter()
    scenario, params = draw_encounter(model, task.class_name, task.seed, base=base)
    solver = _solver(scenario.vpc)
    solver.reset()
    solver.reset_counters()  # per-run failure counts, not cumulative ones
    row: dict[str, Any] = {"id": task.encounter_id, **params}
    try:
        result = run_scenario(scenario, solver=solver)
        detection = run_detection_state(result)
        row.update(encounter_outcome(result, detection))
        # Physics' verdict from the run's first detection (sim.encounters.is_unavoidable):
        # whether the rig saw the object, when, and where the aircraft then was, is known
        # exactly only from the run.
        detected = row["first_detection_s"]
        row["outside_coverage"] = not detected < params["cpa_no_avoid_time_s"]
        row["unavoidable"] = is_unavoidable(scenario, detection)
        row["warning_s"] = warning_time(scenario, detection)
        # A violation the verdict leaves avoidable: did any escape exist (sim.escape_oracle)?
        escape = None
        if row["violated_safety"] and not row["unavoidable"]:
            escape = escape_from_first_detection(result)
        row["best_escape_m"] = escape.min_range_m if escape is not None else math.nan
        row["error"] = ""
    except Exception as error:  # one broken encounter must not end a campaign: record it
        row.update(_failed_outcome())
        row["error"] = f"{type(error).__name__}: {error}"[:500]
    row["wall_time_s"] = time.perf_counter() - start
    return row


def run_detection_state(result: SimulationResult) -> DetectionState | None:
    """The run's true state at its first detection (None: the avoider had none)."""
    s = result.series
    k = first_detection_row(s)
    if k is None:
        return None
    aircraft = true_state_at(s, k)
    obj = np.array([s["object_north"][k], s["object_east"][k], s["object_down"][k]])
    relative_velocity = np.array(result.scenario.object.velocity_ned) - aircraft.velocity
    return DetectionState(
        float(s["t"][k]),
        as_triple(obj - aircraft.position),
        as_triple(relative_velocity),
        float(np.min(s["range"][: k + 1])),
        max(abs(aircraft.roll), abs(aircraft.pitch)),
    )


def run_batch(
    model: EncounterModel, tasks: list[EncounterTask], base: Scenario | None = None
) -> list[dict[str, Any]]:
    """A worker's unit of work: several encounters, in order."""
    return [run_encounter(model, task, base) for task in tasks]


def encounter_outcome(
    result: SimulationResult, detection: DetectionState | None
) -> dict[str, Any]:
    """The figures of one finished encounter (see the README's column table);
    ``detection``: its :func:`run_detection_state`."""
    s, m, scenario = result.series, result.metrics, result.scenario
    Ts = scenario.vpc.solver.sample_time_s
    position = np.column_stack([s["north"], s["east"], s["down"]])
    heading = scenario.aircraft.yaw
    course = np.array([math.cos(heading), math.sin(heading), 0.0])
    path = float(np.sum(np.linalg.norm(np.diff(position, axis=0), axis=1)))
    along_track = float((position[-1] - position[0]) @ course)
    avoiding = np.isin(s["mode"], [MODE_CODES[Mode.AVOID], MODE_CODES[Mode.HOLD]])
    events = [name for _, name in result.events]
    cost, safe = _stop_decision_samples(result)
    return {
        # run time (s) the avoider had its first detection; inf: none
        "first_detection_s": math.inf if detection is None else detection.time_s,
        "min_range_m": m["min_range_m"],
        "min_range_time_s": m["min_range_time_s"],
        "safety_radius_m": m["safety_radius_m"],
        "violated_safety": m["violated_safety"],
        "engaged_time_s": m["engaged_time_s"],
        "stop_time_s": m["stop_time_s"],
        "stop_reason": m["stop_reason"] or "",
        "resumed": bool(np.any(s["mode"] == MODE_CODES[Mode.RESUME])),
        "engagements": events.count("engaged"),
        "feature_losses": events.count("feature_lost"),
        "evasions": events.count("evasion"),
        "time_in_avoidance_s": float(np.count_nonzero(avoiding) * Ts),
        "altitude_excursion_m": float(np.max(np.abs(s["down"] - s["down"][0]))),
        "min_altitude_m": float(-np.max(s["down"])),
        "extra_path_m": path - along_track,
        "solver_failures": m["solver_failures"],
        "solver_ms_median": m["solver_ms_median"],
        "duration_s": m["duration_s"],
        "roc_cost": cost,
        "roc_safe": safe,
    }


def _failed_outcome() -> dict[str, Any]:
    nan = math.nan
    return {
        "first_detection_s": nan,
        "min_range_m": nan, "min_range_time_s": nan, "safety_radius_m": nan,
        "violated_safety": False, "engaged_time_s": None, "stop_time_s": None,
        "stop_reason": "", "resumed": False, "engagements": 0, "feature_losses": 0,
        "evasions": 0, "time_in_avoidance_s": nan, "altitude_excursion_m": nan,
        "min_altitude_m": nan, "extra_path_m": nan, "solver_failures": 0,
        "solver_ms_median": None, "duration_s": nan, "roc_cost": [], "roc_safe": [],
        "best_escape_m": nan, "warning_s": nan,
    }  # fmt: skip


def _stop_decision_samples(result: SimulationResult) -> tuple[list[float], list[bool]]:
    """(J_OPT, was it safe to stop) at every ROC_STRIDE-th step in AVOID.

    "Safe to stop" at t: if the aircraft resumed its original course and speed from where it
    is, and the object kept its straight line, the two would stay outside the safety sphere
    (closest approach of the two straight lines from t on).
    """
    s, scenario = result.series, result.scenario
    in_avoid = s["mode"] == MODE_CODES[Mode.AVOID]
    rows = np.flatnonzero(in_avoid & np.isfinite(s["cost"]))[::ROC_STRIDE]
    if len(rows) == 0:
        return [], []
    a = scenario.aircraft
    v_air = a.forward_speed_mps * np.array([math.cos(a.yaw), math.sin(a.yaw), 0.0])
    v_rel = np.asarray(scenario.object.velocity_ned, dtype=float) - v_air
    r0 = object_offsets(s, rows)
    speed2 = float(v_rel @ v_rel)
    t_cpa = np.zeros(len(rows)) if speed2 == 0 else np.clip(-(r0 @ v_rel) / speed2, 0, None)
    cpa = np.linalg.norm(r0 + t_cpa[:, None] * v_rel, axis=1)
    safe = cpa >= scenario.object.safety_radius_m
    return [float(c) for c in s["cost"][rows]], [bool(v) for v in safe]


def same_outcomes(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> bool:
    """True if two campaigns' rows agree in everything but :data:`TIMING_COLUMNS`, floats
    to :data:`OUTCOME_REL_TOL` (the last bits a BLAS or SIMD kernel may round otherwise
    when an array lands at another alignment; any change of behaviour is far above)."""

    def agree(x: dict[str, Any], y: dict[str, Any]) -> bool:
        keys = x.keys() - TIMING_COLUMNS
        return keys == y.keys() - TIMING_COLUMNS and all(_same_value(x[k], y[k]) for k in keys)

    return len(a) == len(b) and all(agree(x, y) for x, y in zip(a, b, strict=True))


#: Relative tolerance of :func:`same_outcomes` on floats.
OUTCOME_REL_TOL = 1e-9


def _same_value(x: Any, y: Any) -> bool:
    if isinstance(x, float) and isinstance(y, float):
        if math.isnan(x) or math.isnan(y):
            return math.isnan(x) and math.isnan(y)  # two NaN results are the same result
        return math.isclose(x, y, rel_tol=OUTCOME_REL_TOL, abs_tol=1e-12)
    if isinstance(x, list | tuple) and isinstance(y, list | tuple):
        return len(x) == len(y) and all(_same_value(u, v) for u, v in zip(x, y, strict=True))
    return bool(x == y)


# ------------------------------------------------------------------ storage


def _batches_dir(out: Path) -> Path:
    return out / "batches"


def completed(out: Path) -> dict[int, bool]:
    """{id: violated_safety} of the encounters already written under ``out`` (resuming)."""
    import pyarrow.parquet as pq

    done: dict[int, bool] = {}
    for path in sorted(_batches_dir(out).glob("batch-*.parquet")):
        try:
            table = pq.read_table(path, columns=["id", "violated_safety"])
        except Exception:  # a batch cut short by a crash: redo its encounters
            path.unlink()
            continue
        ids, violated = table.column("id").to_pylist(), table.column("violated_safety")
        done.update(zip(ids, violated.to_pylist(), strict=True))
    return done


def write_batch(out: Path, rows: list[dict[str, Any]]) -> Path:
    """Write one finished batch atomically (a crash leaves no half file)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    directory = _batches_dir(out)
    directory.mkdir(parents=True, exist_ok=True)
    first = min(r["id"] for r in rows)
    path = directory / f"batch-{first:09d}-{len(rows)}.parquet"
    partial = path.with_suffix(f".{os.getpid()}.tmp")
    pq.write_table(pa.Table.from_pylist(rows), partial)
    os.replace(partial, path)
    return path


def read_rows(out: Path, ids: set[int] | None = None) -> list[dict[str, Any]]:
    """All rows written under ``out`` (only ``ids`` if given), sorted by id, one per id."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in sorted(_batches_dir(out).glob("batch-*.parquet"))]
    if not tables:
        return []
    rows = pa.concat_tables(tables, promote_options="default").to_pylist()
    unique = {r["id"]: r for r in rows if ids is None or r["id"] in ids}
    return [unique[k] for k in sorted(unique)]


def write_encounters(out: Path, rows: list[dict[str, Any]]) -> Path:
    """``<out>/encounters.parquet``: one row per encounter, sorted by id."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = out / "encounters.parquet"
    partial = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), partial)
    os.replace(partial, path)
    return path


# ------------------------------------------------------------------ scheduling


def _chunks(tasks: list[EncounterTask], size: int) -> Iterator[list[EncounterTask]]:
    for i in range(0, len(tasks), size):
        yield tasks[i : i + size]


def _single_threaded_numerics() -> None:
    """One BLAS/OpenMP thread per process: the parallelism is across encounters."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


def _serial(
    model: EncounterModel, batches: list[list[EncounterTask]], base: Scenario | None
) -> Iterator[list[dict[str, Any]]]:
    for batch in batches:
        yield run_batch(model, batch, base)


def _dask(
    model: EncounterModel,
    batches: list[list[EncounterTask]],
    base: Scenario | None,
    scheduler: str | None,
    workers: int | None,
) -> Iterator[list[dict[str, Any]]]:
    """Batches on a LocalCluster (``scheduler`` None) or an existing scheduler address."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        _single_threaded_numerics()
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
    client = Client(cluster if cluster is not None else scheduler)
    try:
        model_future, base_future = client.scatter([model, base], broadcast=True)
        futures = [
            client.submit(run_batch, model_future, batch, base_future, pure=False)
            for batch in batches
        ]
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_campaign(
    model: EncounterModel,
    runs: int,
    out: Path,
    *,
    campaign_seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    batch_size: int = 10,
    base: Scenario | None = None,
    progress: bool = True,
    on_batch: Callable[[list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run (or finish) a campaign of ``runs`` encounters into ``out``; all its rows.

    ``scheduler``: None = a LocalCluster on every core (``workers`` processes), "serial" =
    in this process, else the address of a running Dask scheduler (``tcp://host:8786``).
    """
    out.mkdir(parents=True, exist_ok=True)
    tasks = plan(model, runs, campaign_seed)
    wanted = {t.encounter_id for t in tasks}
    done = {k: v for k, v in completed(out).items() if k in wanted}
    todo = [t for t in tasks if t.encounter_id not in done]
    batches = list(_chunks(todo, max(1, batch_size)))
    violations = sum(done.values())
    bar = _progress_bar(len(tasks), len(done), violations, progress)
    try:
        stream = (  # nothing left to run: no cluster either
            _serial(model, batches, base)
            if scheduler == "serial" or not batches
            else _dask(model, batches, base, scheduler, workers)
        )
        for rows in stream:
            write_batch(out, rows)
            violations += sum(bool(r["violated_safety"]) for r in rows)
            if bar is not None:
                bar.update(len(rows))
                bar.set_postfix(violations=violations)
            if on_batch is not None:
                on_batch(rows)
    finally:
        if bar is not None:
            bar.close()
    rows = read_rows(out, wanted)
    write_encounters(out, rows)
    return rows


def _progress_bar(total: int, initial: int, violations: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="enc", desc="encounters", smoothing=0.1)
    bar.set_postfix(violations=violations)
    return bar

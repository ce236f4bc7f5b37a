"""Monte Carlo campaigns: serial vs a real Dask LocalCluster, resume, per-run counts, stats."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.stats import beta

from spherical_vpc_ros.sim import cli, montecarlo, montecarlo_report
from spherical_vpc_ros.sim.encounters import EncounterModel
from spherical_vpc_ros.sim.montecarlo import (
    EncounterTask,
    plan,
    run_campaign,
    run_encounter,
    same_outcomes,
)
from spherical_vpc_ros.sim.montecarlo_report import campaign_stats, stop_roc, violation_interval

#: Short encounters so that a campaign takes seconds.
FAST = {
    "duration_s": 8.0,
    "time_to_collision_s": [4.0, 6.0],
    "classes": {
        "head_on": {"speed_ratio": [0.5, 1.5], "bearing_deg": [170, 190]},
        "crossing_left": {"speed_ratio": [0.5, 2.0], "bearing_deg": [80, 100]},
        "static": {},
    },
}
COLUMNS = {
    "id", "class", "seed", "heading_deg", "time_to_collision_s", "object_speed_mps",
    "speed_ratio", "bearing_deg", "climb_deg", "detection_range_m", "miss_target_m",
    "sensor_mode", "delay_s", "miss_probability", "cpa_no_avoid_m", "min_range_m",
    "violated_safety", "stop_time_s", "resumed", "time_in_avoidance_s",
    "altitude_excursion_m", "extra_path_m", "solver_failures", "wall_time_s", "warning_s",
}  # fmt: skip


@pytest.fixture(scope="module")
def model() -> EncounterModel:
    return EncounterModel.from_dict(FAST)


def test_plan_cycles_the_classes_and_a_longer_campaign_extends_a_shorter(model):
    short, long = plan(model, 5, campaign_seed=2), plan(model, 11, campaign_seed=2)
    assert long[:5] == short
    assert [t.class_name for t in long[:3]] == sorted(FAST["classes"])
    assert len({t.seed for t in long}) == 11
    assert {t.seed for t in plan(model, 5, campaign_seed=3)}.isdisjoint(t.seed for t in short)


def test_serial_and_dask_localcluster_give_identical_rows(model, tmp_path):
    serial = run_campaign(model, 6, tmp_path / "serial", scheduler="serial", progress=False)
    parallel = run_campaign(
        model, 6, tmp_path / "dask", workers=2, batch_size=2, progress=False
    )  # a real LocalCluster: two worker processes
    assert same_outcomes(serial, parallel)
    assert [r["id"] for r in parallel] == list(range(6))
    assert len({r["wall_time_s"] for r in parallel}) > 1  # really ran, not copied
    table = pq.read_table(tmp_path / "dask" / "encounters.parquet")
    assert table.num_rows == 6 and set(table.column_names) >= COLUMNS
    # every class is on a collision course by construction
    assert all(r["cpa_no_avoid_m"] < r["safety_radius_m"] for r in parallel)


def test_same_outcomes_notices_a_changed_result(model, tmp_path):
    rows = run_campaign(model, 2, tmp_path, scheduler="serial", progress=False)
    changed = [dict(rows[0]), rows[1]]
    changed[0]["min_range_m"] += 1e-6
    assert same_outcomes(rows, rows) and not same_outcomes(rows, changed)
    # the last bits of a float (another rounding order) are the same outcome, NaN is NaN,
    # and a list of floats (the ROC samples) is compared the same way
    rounded = [dict(rows[0]), rows[1]]
    rounded[0]["min_range_m"] *= 1 + 4e-16
    rounded[0]["roc_cost"] = [c * (1 + 4e-16) for c in rows[0]["roc_cost"]]
    assert same_outcomes(rows, rounded)
    other_roc = [dict(rows[0]), rows[1]]
    other_roc[0]["roc_cost"] = [*rows[0]["roc_cost"][:-1], rows[0]["roc_cost"][-1] + 1e-3]
    assert rows[0]["roc_cost"] and not same_outcomes(rows, other_roc)
    nan_row = [dict(rows[0], best_escape_m=math.nan), rows[1]]
    assert same_outcomes(nan_row, [dict(nan_row[0]), rows[1]])
    assert not same_outcomes(nan_row, [dict(rows[0], best_escape_m=0.3), rows[1]])


def test_an_interrupted_campaign_resumes_without_redoing_encounters(model, tmp_path):
    out = tmp_path / "mc"

    def interrupt(_rows):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(
            model, 6, out, scheduler="serial", batch_size=2, progress=False, on_batch=interrupt
        )
    assert set(montecarlo.completed(out)) == {0, 1}
    (out / "batches" / "batch-000000099-1.parquet").write_bytes(b"cut short")  # a torn write
    redone: list[int] = []
    rows = run_campaign(
        model,
        6,
        out,
        scheduler="serial",
        batch_size=2,
        progress=False,
        on_batch=lambda batch: redone.extend(r["id"] for r in batch),
    )
    assert sorted(redone) == [2, 3, 4, 5]
    assert [r["id"] for r in rows] == list(range(6))
    assert not (out / "batches" / "batch-000000099-1.parquet").exists()
    reference = run_campaign(model, 6, tmp_path / "ref", scheduler="serial", progress=False)
    assert same_outcomes(rows, reference)


def test_solver_failures_are_counted_per_run_not_cumulatively(model, monkeypatch):
    task = EncounterTask(0, "head_on", 7)
    assert run_encounter(model, task)["solver_failures"] == 0
    solver = montecarlo._solver(montecarlo.draw_encounter(model, "head_on", 7)[0].vpc)
    healthy = solver._iterate
    failures_left = [3]

    def failing():  # the compiled QP reports failure on the first three solves
        if failures_left[0] > 0:
            failures_left[0] -= 1
            return None
        return healthy()

    monkeypatch.setattr(solver, "_iterate", failing)
    assert run_encounter(model, task)["solver_failures"] == 3
    assert run_encounter(model, task)["solver_failures"] == 0


def test_an_encounter_that_raises_is_recorded_and_the_campaign_goes_on(model, monkeypatch):
    real = montecarlo.run_scenario

    def sometimes_broken(scenario, **kwargs):
        if scenario.seed == 1:
            raise FloatingPointError("boom")
        return real(scenario, **kwargs)

    monkeypatch.setattr(montecarlo, "run_scenario", sometimes_broken)
    rows = montecarlo.run_batch(model, plan(model, 3))
    assert [bool(r["error"]) for r in rows] == [False, True, False]
    assert "FloatingPointError: boom" in rows[1]["error"]
    assert rows[1].keys() == rows[0].keys()  # a failed row has every column of a good one
    stats = campaign_stats(rows)
    assert stats["overall"]["errors"] == 1 and stats["overall"]["runs"] == 3


def test_violation_interval_is_the_exact_clopper_pearson_interval():
    for k, n in ((0, 100), (3, 50), (50, 100), (100, 100)):
        low, high = violation_interval(k, n)
        expected_low = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
        expected_high = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
        assert low == pytest.approx(expected_low, abs=1e-9)
        assert high == pytest.approx(expected_high, abs=1e-9)
    assert violation_interval(0, 100)[1] == pytest.approx(1 - 0.025 ** (1 / 100))


def test_stop_roc_separates_a_perfect_detector_from_a_random_one():
    rng = np.random.default_rng(0)
    safe = rng.random(400) < 0.5
    perfect = np.where(safe, rng.uniform(0, 1, 400), rng.uniform(2, 3, 400))
    random = rng.uniform(0, 3, 400)

    def rows(cost):
        return [{"roc_cost": list(cost), "roc_safe": list(safe)}]

    assert stop_roc(rows(perfect))["auc"] == pytest.approx(1.0)
    assert abs(stop_roc(rows(random))["auc"] - 0.5) < 0.08
    assert stop_roc([{"roc_cost": [1.0], "roc_safe": [True]}]) is None  # one class only


def test_cli_campaign_writes_parquet_stats_and_report(model, tmp_path):
    model_file = tmp_path / "model.yaml"
    import yaml

    model_file.write_text(yaml.safe_dump(FAST))
    out = tmp_path / "cli"
    code = cli.main(
        ["montecarlo", "--model", str(model_file), "--runs", "3", "--scheduler", "serial",
         "--no-progress", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    assert pq.read_table(out / "encounters.parquet").num_rows == 3
    stats = (out / "stats.json").read_text()
    assert '"by_class"' in stats and '"violation_rate_95ci"' in stats
    report = (out / "report.md").read_text()
    assert (
        "miss_distance_cdf.png" in report and (out / "miss_distance_cdf.png").stat().st_size > 5000
    )
    assert (out / "violation_vs_speed.png").exists()
    assert not math.isnan(
        float(pq.read_table(out / "encounters.parquet")["min_range_m"][0].as_py())
    )


def test_stop_rate_counts_only_j_below_epsilon_stops_not_timeouts(model):
    rows = montecarlo.run_batch(model, plan(model, 2))
    rows[0]["stop_reason"], rows[1]["stop_reason"] = "stopped", "stopped_timeout"
    group = campaign_stats(rows)["overall"]
    assert group["stop_rate"] == 0.5 and group["timeout_rate"] == 0.5


def test_unavoidable_encounters_are_counted_apart_from_the_avoidable_violations(model):
    rows = montecarlo.run_batch(model, plan(model, 3))
    for row, (violated, unavoidable) in zip(
        rows, [(True, True), (True, False), (False, False)], strict=True
    ):
        row["violated_safety"], row["unavoidable"] = violated, unavoidable
    group = campaign_stats(rows)["overall"]
    assert group["violations"] == 2  # the totals keep every violation
    assert group["unavoidable"] == 1 and group["unavoidable_violations"] == 1
    assert group["avoidable_violations"] == 1
    assert group["avoidable_violation_rate_95ci"] == list(violation_interval(1, 2))


def test_avoidable_violations_without_an_escape_are_counted_apart_in_stats_and_report(model):
    """Of the avoidable violations, those whose best constant escape broke the sphere
    too are 'no escape found'; a row without the oracle's figure (an older campaign's,
    or NaN) counts as escapable."""
    rows = montecarlo.run_batch(model, plan(model, 5))
    radius = rows[0]["safety_radius_m"]
    bests = [radius - 0.01, radius - 0.3, radius + 0.2, math.nan, None]
    for row, best in zip(rows, bests, strict=True):
        row["violated_safety"], row["unavoidable"], row["best_escape_m"] = True, False, best
    del rows[4]["best_escape_m"]
    stats = campaign_stats(rows)
    group = stats["overall"]
    assert group["avoidable_violations"] == 5
    assert group["avoidable_violations_no_escape_found"] == 2
    assert "5 (2 no escape found) [" in montecarlo_report._markdown(stats, "t", False)
    rows[0]["unavoidable"] = True  # an unavoidable violation is not among them
    assert campaign_stats(rows)["overall"]["avoidable_violations_no_escape_found"] == 1


def test_the_escape_oracle_runs_for_the_violations_the_verdict_leaves_avoidable(
    model, monkeypatch
):
    """A 20 m sphere: every run is violated. Left avoidable, each row carries its best
    escape's least range (inside that sphere); called unavoidable, none (NaN)."""
    wide = dataclasses.replace(model, safety_radius_m=20.0)
    monkeypatch.setattr(montecarlo, "is_unavoidable", lambda *_: False)
    rows = montecarlo.run_batch(wide, plan(wide, 2))
    assert all(r["violated_safety"] and r["error"] == "" for r in rows)
    assert all(0.0 < r["best_escape_m"] < 20.0 for r in rows)
    monkeypatch.setattr(montecarlo, "is_unavoidable", lambda *_: True)
    assert math.isnan(montecarlo.run_batch(wide, plan(wide, 1))[0]["best_escape_m"])


def test_the_unavoidable_verdict_is_taken_from_the_runs_first_detection(model):
    """The row's first detection is the run's first measured feature, and the verdict is
    is_unavoidable's on the run's state then: the relative position the series' one, the
    relative velocity its finite difference; a rig that never sees the object is outside
    coverage."""
    from spherical_vpc_ros.sim.closed_loop import run_scenario
    from spherical_vpc_ros.sim.encounters import draw_encounter, is_unavoidable

    forward = EncounterModel.from_dict(
        {**FAST, "sensor": {"mode": ["forward_camera"], "rigs": {"forward_camera": [
            {"name": "front", "width": 640, "height": 480, "horizontal_fov_deg": 90.0}
        ]}}}
    )  # fmt: skip
    for class_name, seed in (("head_on", 0), ("crossing_left", 1)):
        row = run_encounter(forward, EncounterTask(seed, class_name, seed))
        scenario, params = draw_encounter(forward, class_name, seed)
        result = run_scenario(scenario)
        series = result.series
        seen = np.flatnonzero(np.isfinite(series["sigma_meas"]))
        first = float(series["t"][seen[0]]) if len(seen) else math.inf
        assert row["first_detection_s"] == pytest.approx(first)
        detection = montecarlo.run_detection_state(result)
        assert detection is not None and detection.time_s == pytest.approx(first)
        k = int(seen[0])
        relative = np.column_stack(
            [series[f"object_{axis}"] - series[axis] for axis in ("north", "east", "down")]
        )
        assert np.linalg.norm(detection.relative_position) == pytest.approx(series["range"][k])
        before = max(k - 1, 0)  # (a detection in the first sample: a forward difference)
        dt = series["t"][k + 1] - series["t"][before]
        finite_difference = (relative[k + 1] - relative[before]) / dt
        assert np.allclose(detection.relative_velocity, finite_difference, atol=0.02)
        assert detection.closest_before_m == pytest.approx(float(series["range"][: k + 1].min()))
        # the attitude the bound's lag starts from: the true one then (at most a trim tilt)
        tilt = max(abs(series["roll"][k]), abs(series["pitch"][k]))
        assert detection.tilt_rad == pytest.approx(tilt) and tilt < math.radians(10)
        assert row["unavoidable"] is is_unavoidable(scenario, detection)
        assert row["outside_coverage"] is (not first < params["cpa_no_avoid_time_s"])


def test_a_run_without_a_detection_is_unavoidable_whatever_the_geometry_says(model, monkeypatch):
    """The verdict is the run's: the same encounter, its run made to report no detection
    (as a rig whose view the object only grazes), is unavoidable and outside coverage,
    though the straight-line geometry expected it in view from the start."""
    from spherical_vpc_ros.sim.encounters import draw_encounter

    task = EncounterTask(0, "head_on", 0)
    seen = run_encounter(model, task)
    monkeypatch.setattr(montecarlo, "run_detection_state", lambda result: None)
    unseen = run_encounter(model, task)
    assert unseen["first_detection_s"] == math.inf
    _, params = draw_encounter(model, "head_on", 0)
    assert not params["unavoidable"] and not seen["unavoidable"]
    assert unseen["unavoidable"] and unseen["outside_coverage"]


def test_violations_inside_the_envelopes_detection_bound_are_counted_in_stats_and_report(model):
    """Warned: avoidable and first detected ≥ ENVELOPE_WARNING_S before the sphere. An
    unavoidable row, a late detection, a missing or NaN warning are not among them; each
    run with a detection carries a warning ≥ 0 (inf: the straight line never brings it in)."""
    rows = montecarlo.run_batch(model, plan(model, 6))
    assert all(r["warning_s"] >= 0.0 for r in rows if math.isfinite(r["first_detection_s"]))
    bound = montecarlo_report.ENVELOPE_WARNING_S
    cases = [  # (violated, unavoidable, warning)
        (True, False, bound),
        (True, False, bound - 0.01),
        (True, True, 5.0),
        (False, False, 3.0),
        (True, False, math.nan),
        (True, False, None),  # (no warning_s column: an older campaign's row)
    ]
    for row, (violated, unavoidable, warning) in zip(rows, cases, strict=True):
        row.update(violated_safety=violated, unavoidable=unavoidable, warning_s=warning)
        if warning is None:
            del row["warning_s"]
    stats = campaign_stats(rows)
    group = stats["overall"]
    assert (group["warned_runs"], group["warned_violations"]) == (2, 1)
    assert group["warned_violation_rate_95ci"] == list(violation_interval(1, 2))
    assert "| 1 / 2 [" in montecarlo_report._markdown(stats, "t", False)

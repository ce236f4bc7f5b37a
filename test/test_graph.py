"""The whole graph + simulated aircraft over DDS on a paper scenario, recorded to MCAP."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from ros_helpers import REPO, ros_env

from spherical_vpc_ros.bag.reader import messages, topic_counts
from spherical_vpc_ros.sim.closed_loop import run_scenario
from spherical_vpc_ros.sim.scenario import load_scenario

SCENARIO = REPO / "config" / "scenarios" / "fig5.yaml"
#: The ROS run differs from the ROS-free one by DDS timing (which control step sees which
#: mocap sample and feature), by the start-up (the first commands come before the first
#: state estimate: a brief hold at zero speed) and by noise draws in another order; seen
#: over runs: min range within ±0.15 m, stop time within ±0.5 s. Documented in the README.
MIN_RANGE_TOLERANCE_M = 0.20
STOP_TIME_TOLERANCE_S = 1.5


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("graph")
    env = ros_env()
    env["ROS_DOMAIN_ID"] = str((int(env["ROS_DOMAIN_ID"]) + 37) % 200 + 1)  # own domain
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "spherical_vpc_ros.nodes.launcher",
            "--scenario",
            str(SCENARIO),
            "--out",
            str(out),
            "--timeout",
            "150",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=out,
    )
    logs = "\n".join(f"== {p.name}\n{p.read_text()[-2000:]}" for p in (out / "logs").glob("*"))
    assert result.returncode == 0, result.stdout + result.stderr + logs
    return out, json.loads((out / "summary.json").read_text()), result.stdout


def test_graph_avoids_and_stops(demo_run):
    _, summary, stdout = demo_run
    assert summary["violated_safety"] is False
    assert summary["stop_time_s"] is not None and summary["engaged_time_s"] is not None
    # The node publishes the safe hold until the first state arrives; after it, exactly
    # one avoidance and one stop.
    modes = [m for m in summary["modes"] if m != "hold_no_state"]
    assert modes[:3] == ["cruise", "avoid", "resume"], summary["modes"]
    assert "messages recorded per topic" in stdout


def test_graph_agrees_with_the_ros_free_simulator(demo_run):
    _, summary, _ = demo_run
    reference = run_scenario(load_scenario(SCENARIO)).metrics
    assert abs(summary["min_range_m"] - reference["min_range_m"]) < MIN_RANGE_TOLERANCE_M
    assert abs(summary["stop_time_s"] - reference["stop_time_s"]) < STOP_TIME_TOLERANCE_S


def test_bag_opens_with_rosbags_and_counts_match(demo_run):
    out, summary, _ = demo_run
    bag = out / "bag"
    assert (bag / "metadata.yaml").exists() and list(bag.glob("*.mcap"))
    counts = topic_counts(bag)
    duration = summary["stop_time_s"] + 4.0  # stop_after_resume_s of the scenario
    expected = {  # topic → messages per simulated second
        "/mocap/pose": 100,
        "/imu": 100,
        "/sim/truth": 100,
        "/camera/image": 25,
        "/camera/camera_info": 25,
        "/sim/virtual_feature": 25,
        "/autopilot/command": 25,
        "/vpc/setpoint": 25,
        "/state": 100,
        "/sim/markers": 25,
        "/vpc/markers": 25,
    }
    for topic, rate in expected.items():
        _, n = counts[topic]
        assert n >= 0.9 * rate * duration, (topic, n, rate * duration)
    assert counts["/vpc/mode"][0] == "std_msgs/msg/String"
    assert counts["/sim/done"][1] == 1


def test_camera_pipeline_matches_the_virtual_point(demo_run):
    """Detector → projector (CameraInfo, mount, de-rotation) agrees with the truth-derived
    virtual point wherever the object is in the camera's view."""
    out, _, _ = demo_run
    camera, virtual = {}, {}
    for topic, _, msg in messages(out / "bag", ["/camera/feature", "/sim/virtual_feature"]):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec // 1_000_000)
        v = np.array([msg.vector.x, msg.vector.y, msg.vector.z])
        (camera if topic == "/camera/feature" else virtual)[key] = v
    common = sorted(set(camera) & set(virtual))
    assert len(common) > 100
    errors = np.degrees([math.acos(np.clip(camera[k] @ virtual[k], -1, 1)) for k in common])
    assert np.median(errors) < 0.5
    assert np.mean(errors < 1.5) > 0.9


def test_plot_and_summary_written(demo_run):
    out, summary, _ = demo_run
    assert (out / "encounter.png").stat().st_size > 10_000
    assert summary["solver_ms_median"] is not None and summary["solver_ms_median"] < 5.0


def test_replaying_the_bag_through_the_core_reproduces_the_commands(demo_run, tmp_path):
    """The bag replay regression check: the same settings reproduce the recorded commands;
    a changed weight does not."""
    import yaml

    from spherical_vpc_ros.bag.replay import replay, settings_from_files

    out, _, _ = demo_run
    files = [REPO / "config" / "vpc_avoider.yaml", out / "params" / "vpc_avoider.scenario.yaml"]
    same = replay(out / "bag", settings_from_files(files))
    assert same["steps"] > 300
    # Reception order only approximates what the node had at each step (exact replay is
    # issue 11): typically 0.78–0.80 agree, seen as low as 0.56 once; a changed weight
    # gives ≈ 0.34 and a median yaw-rate difference 15–30× larger.
    assert same["match_fraction"] >= 0.5 and same["yaw_rate_diff_median"] < 0.01
    changed = yaml.safe_load(files[1].read_text())
    changed["vpc_avoider"]["ros__parameters"]["cost"]["q_diag"][4] = 10.0  # Q_γ 40 → 10
    path = tmp_path / "changed.yaml"
    path.write_text(yaml.safe_dump(changed))
    other = replay(out / "bag", settings_from_files([files[0], path]))
    assert other["match_fraction"] < same["match_fraction"] - 0.15
    assert other["yaw_rate_diff_median"] > 3 * same["yaw_rate_diff_median"]


def test_a_rerun_never_deletes_or_overwrites_a_previous_bag(tmp_path):
    from spherical_vpc_ros.nodes.launcher import new_bag_dir

    first = new_bag_dir(tmp_path)
    assert first == tmp_path / "bag"
    first.mkdir()
    (first / "metadata.yaml").write_text("kept")
    second = new_bag_dir(tmp_path)
    assert second != first and second.name.startswith("bag-") and not second.exists()
    second.mkdir()
    third = new_bag_dir(tmp_path)
    assert third not in (first, second)
    assert (first / "metadata.yaml").read_text() == "kept"

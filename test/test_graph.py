"""The whole graph + simulated aircraft over DDS on a paper scenario, recorded to MCAP."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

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


def test_exact_replay_reproduces_every_recorded_command(demo_run):
    """The bag this test run recorded over DDS, replayed through a fresh core with the
    exact inputs each step used: every command, bit for bit."""
    from spherical_vpc_ros.bag.avoider_replay import replay_avoider

    out, _, _ = demo_run
    result = replay_avoider(out / "bag")
    assert result.steps > 300 and result.missing_inputs == 0
    assert result.match_fraction == 1.0 and result.max_abs_diff <= 1e-9
    assert result.first_mismatch_step is None and result.ok
    assert result.state_topic == "/state" and result.feature_topic == "/sim/virtual_feature"


def test_exact_replay_reports_a_changed_weight_at_its_first_step(demo_run, tmp_path):
    out, _, _ = demo_run
    changed = tmp_path / "q_gamma.yaml"
    changed.write_text(
        "vpc_avoider:\n  ros__parameters:\n    cost:\n"
        "      q_diag: [0.5, 2.0, 0.1, 40.0, 10.0]\n"  # Q_γ 40 → 10
    )
    command = [sys.executable, "-m", "spherical_vpc_ros.bag.replay", "avoider", str(out / "bag")]
    same = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert same.returncode == 0, same.stdout + same.stderr
    assert (
        same.stdout.strip()
        .splitlines()[-1]
        .startswith("match_fraction=1 max_abs_diff=0 first_mismatch_step=none")
    )
    other = subprocess.run(
        [*command, "--params", str(changed)], capture_output=True, text=True, timeout=120
    )
    assert other.returncode == 1, other.stdout + other.stderr
    last = dict(item.split("=") for item in other.stdout.strip().splitlines()[-1].split())
    assert float(last["match_fraction"]) < 1.0 and float(last["max_abs_diff"]) > 1e-6
    # The first differing step is the first step of avoidance (Q acts only in AVOID). The
    # step is taken from the replay (exact step stamps), not from when the recorder received
    # vpc/mode: under load that arrives steps late.
    from spherical_vpc_ros.bag.avoider_replay import overrides_from_files, replay_avoider

    unchanged = replay_avoider(out / "bag")
    assert int(last["first_mismatch_step"]) == unchanged.first_step_in_mode["avoid"]
    changed_run = replay_avoider(out / "bag", overrides_from_files([changed]))
    assert changed_run.first_mismatch["mode"] == "avoid"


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


def test_the_player_drives_a_live_avoider_like_the_recording(demo_run, tmp_path):
    """Play the recorded state and feature, with the bag's time on /clock, into a fresh
    vpc_avoider process: it flies the same encounter (same modes, nearly the same
    yaw-rate commands; DDS timing decides which sample each step sees)."""
    from ros_helpers import start_node, stop_node

    out, _, _ = demo_run
    # Played on the bag's log time, a state arrives as late as the recorder took it — on a
    # loaded 2-core machine 0.2–0.5 s after its stamp — and the 0.2 s default would call it
    # stale: the live avoider's timeout covers the recording's own lag.
    lag = max(
        t_ns * 1e-9 - stamp_key(m.header.stamp) for _, t_ns, m in messages(out / "bag", ["/state"])
    )
    log = tmp_path / "avoider.log"
    avoider = start_node(
        "spherical_vpc_ros.nodes.vpc_avoider",
        "--params-file",
        str(REPO / "config" / "vpc_avoider.yaml"),
        "--params-file",
        str(out / "params" / "vpc_avoider.scenario.yaml"),
        "-p",
        "use_sim_time:=true",
        "-p",
        f"state_timeout_s:={max(0.5, lag + 0.3):.3f}",
        "-r",
        "vpc/setpoint:=/live/setpoint",
        "-r",
        "vpc/mode:=/live/mode",
        log=log,
    )
    recorder_bag = tmp_path / "live"
    recorder = start_node(
        "spherical_vpc_ros.nodes.bag_recorder",
        "-p",
        f"output:={recorder_bag}",
        "-p",
        "topics:=['/live/setpoint', '/live/mode']",
        log=tmp_path / "recorder.log",
    )
    time.sleep(3.0)  # both processes up (the avoider loads its compiled solver)
    played = subprocess.run(
        [
            sys.executable,
            "-m",
            "spherical_vpc_ros.bag.play",
            str(out / "bag"),
            "--clock",
            "--delay",
            "2.0",
            "--topics",
            "/state",
            "/sim/virtual_feature",
            "--remap",
            "/sim/virtual_feature:=/feature",
        ],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert played.returncode == 0, played.stdout + played.stderr
    assert "played" in played.stdout
    assert stop_node(avoider) == 0, log.read_text()[-3000:]
    assert stop_node(recorder) == 0
    recorded = {
        stamp_key(m.header.stamp): -m.twist.angular.z
        for _, _, m in messages(out / "bag", ["/vpc/setpoint"])
    }
    live = {
        stamp_key(m.header.stamp): -m.twist.angular.z
        for _, _, m in messages(recorder_bag, ["/live/setpoint"])
    }
    times = np.array(sorted(recorded))
    pairs = []
    for t in sorted(live):
        nearest = times[np.argmin(np.abs(times - t))]
        if abs(nearest - t) <= 0.021:
            pairs.append((live[t], recorded[nearest]))
    assert len(pairs) > 300
    # Step by step the commands differ by the chatter of whichever sample DDS delivered
    # first (the spiral's own commands are 0.1–0.8 rad/s): 0.012–0.02 rad/s median here.
    live_cmd, recorded_cmd = np.array(pairs).T
    assert np.median(np.abs(live_cmd - recorded_cmd)) < 0.03
    modes = [m.data for _, _, m in messages(recorder_bag, ["/live/mode"])]
    recorded_modes = [m.data for _, _, m in messages(out / "bag", ["/vpc/mode"])]
    assert _mode_sequence(modes)[:3] == _mode_sequence(recorded_modes)[:3]


def _mode_sequence(modes: list[str]) -> list[str]:
    """The modes flown, in order: without the stale-state holds a late state can still
    cause (a hold between two AVOID steps is not a new engagement)."""
    flown = [m for m in modes if m != "hold_no_state"]
    return [m for i, m in enumerate(flown) if i == 0 or m != flown[i - 1]]


def stamp_key(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _pipeline(bag, out, *args):
    command = [sys.executable, "-m", "spherical_vpc_ros.bag.replay", "pipeline", str(bag)]
    result = subprocess.run(
        [*command, "--out", str(out), *args], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_pipeline_replay_reproduces_the_recorded_stages(demo_run, tmp_path):
    """Detector → projector → estimator over the recorded raw inputs, without DDS, agree
    with what the live nodes published (same cores; the estimator's command inputs arrive
    a little differently over DDS)."""
    out, _, _ = demo_run
    printed = _pipeline(
        out / "bag",
        tmp_path / "pipe",
        "--params",
        str(out / "params" / "sphere_projector.scenario.yaml"),
    )
    diffs = {
        line.split()[1].rstrip(":"): dict(item.split("=") for item in line.split()[2:])
        for line in printed.splitlines()
        if line.startswith("diff ")
    }
    assert float(diffs["detection"]["matched"]) >= 0.9 * float(diffs["detection"]["recorded"])
    assert float(diffs["detection"]["median_px"]) < 1e-6  # the same detector, bit for bit
    assert float(diffs["feature"]["median_deg"]) < 0.05
    assert float(diffs["state"]["median_m"]) < 0.002
    counts = topic_counts(tmp_path / "pipe")
    assert counts["/state"][1] == topic_counts(out / "bag")["/mocap/pose"][1]
    assert counts["/vpc/setpoint"][1] > 300 and counts["/autopilot/command"][1] > 300


def test_pipeline_replay_runs_a_foreign_bag_deterministically(demo_run, tmp_path):
    """A bag as an aircraft would record it: camera, IMU and pose only, under driver and
    MAVROS names, no simulator topics, no /clock."""
    from rosbags.rosbag2 import Reader

    from spherical_vpc_ros.bag.writer import BagWriter

    out, _, _ = demo_run
    names = {
        "/camera/image": "/cam0/image_raw",
        "/camera/camera_info": "/cam0/camera_info",
        "/imu": "/mavros/imu/data",
        "/mocap/pose": "/mavros/local_position/pose",
    }
    foreign = tmp_path / "flight"
    writer = BagWriter(foreign)
    with Reader(out / "bag") as reader:
        connections = [c for c in reader.connections if c.topic in names]
        for c in connections:
            writer.add_topic(names[c.topic], c.msgtype)
        for c, t, raw in reader.messages(connections=connections):
            writer.write(names[c.topic], t, raw)
    writer.close()
    remaps = [
        "--remap",
        "image:=/cam0/image_raw",
        "camera_info:=/cam0/camera_info",
        "imu:=/mavros/imu/data",
        "mocap/pose:=/mavros/local_position/pose",
    ]
    mount = ["--params", str(out / "params" / "sphere_projector.scenario.yaml")]
    _pipeline(foreign, tmp_path / "a", *remaps, *mount)
    _pipeline(foreign, tmp_path / "b", *remaps, *mount)
    first = {
        t: [m for _, _, m in messages(tmp_path / "a", [t])] for t in topic_counts(tmp_path / "a")
    }
    counts = {t: len(v) for t, v in first.items()}
    assert counts["/state"] == topic_counts(foreign)["/mavros/local_position/pose"][1]
    assert counts["/camera/detection"] > 10 and counts["/camera/feature"] > 10
    assert counts["/vpc/setpoint"] > 300
    for topic in ("/camera/feature", "/state", "/vpc/setpoint", "/autopilot/command"):
        again = [m for _, _, m in messages(tmp_path / "b", [topic])]
        assert repr(again) == repr(first[topic]), topic  # deterministic, field for field
    # Without the remaps it says what to map, instead of running on nothing.
    failed = subprocess.run(
        [sys.executable, "-m", "spherical_vpc_ros.bag.replay", "pipeline", str(foreign),
         "--out", str(tmp_path / "c")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert failed.returncode == 2 and "--remap image:=TOPIC" in failed.stdout
    assert "/cam0/image_raw" in failed.stdout


def test_the_recorded_bag_is_zstd_compressed_and_rosbag2_jazzy(demo_run):
    import yaml
    from mcap.reader import make_reader

    out, _, _ = demo_run
    meta = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy" and info["relative_file_paths"] == ["bag_0.mcap"]
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    assert qos["/vpc/mode"][0]["durability"] == "transient_local"  # from the publisher
    assert qos["/camera/image"][0]["durability"] == "volatile"
    assert all(profiles for profiles in qos.values())
    with open(out / "bag" / "bag_0.mcap", "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert {c.compression for c in chunks} == {"zstd"}
    ratio = sum(c.uncompressed_size for c in chunks) / sum(c.compressed_size for c in chunks)
    assert ratio > 1.3  # 1.6 measured (the rendered sky noise does not compress)


def test_diagnostics_clear_after_start_up_and_stay_ok_through_the_nominal_run(demo_run):
    """Levels come from current health: the start-up warnings (no /clock, no input yet)
    clear, and a nominal encounter — avoiding included — is OK in every node."""
    out, _, _ = demo_run
    levels: dict[str, list[int]] = {}
    for _, _, message in messages(out / "bag", ["/diagnostics"]):
        for status in message.status:
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            levels.setdefault(status.name.split(":")[0], []).append(level)
    for name in ("vpc_avoider", "lateral_controller", "state_estimator", "sphere_projector"):
        series = levels[name]
        assert series[0] > 0, f"{name}: no start-up warning (inputs cannot be there yet)"
        settled = series[len(series) // 2 :]
        assert settled and max(settled) == 0, f"{name}: {series}"

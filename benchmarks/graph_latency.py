"""End-to-end latency over DDS: image stamp → the command that used it.

Starts feature_detector, sphere_projector and vpc_avoider (``control_trigger: feature``)
as separate processes on a private DDS domain; a source process of its own publishes a
30 fps camera stream (a dim target on synthetic sky, stamped with the wall clock) with
CameraInfo, IMU attitude and a state, plus a 100 Hz mocap stream through state_estimator,
and this process listens to ``vpc/input_stamp`` (the stamp of the image whose feature each
command used), counting what is stamped inside a measuring window. Prints median, p95 and worst
latency per resolution and layout (the listener hears the commands' stamps only: listening
to the detections and features on the way would add readers and wake-ups to the path it
measures), then, under the combined load, message counts at every stage (published →
detected → projected → commanded, mocap → state) and where the time goes (image →
detection → feature), then a machine-readable last line:
``latency_p95_ms_640x480=<f> latency_p95_ms_1280x720=<f>``.

Run: ``.venv/bin/python benchmarks/graph_latency.py [--seconds 15] [--logs DIR]`` (``--logs``:
keep the node processes' logs, one file per process and run).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from spherical_vpc_ros.nodes.graph import local_dds_environment

# A private domain, shared with the source process this one starts (it inherits the env).
DOMAIN = os.environ.setdefault("SVPC_LATENCY_DOMAIN", str(150 + os.getpid() % 50))
os.environ["ROS_DOMAIN_ID"] = DOMAIN
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
local_dds_environment(os.environ)  # images travel whole (config/fastdds_profile.xml)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import ExternalShutdownException  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, Imu  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation  # noqa: E402
from spherical_vpc_ros.core.state import AircraftState  # noqa: E402
from spherical_vpc_ros.nodes.common import COMMAND_QOS, SENSOR_PUB_QOS  # noqa: E402
from spherical_vpc_ros.nodes.conversions import (  # noqa: E402
    array_to_image,
    camera_info_from_model,
    imu_from_attitude,
    mocap_to_pose,
    seconds_to_stamp,
    state_to_odometry,
)
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, Target  # noqa: E402

NODES = [
    ("spherical_vpc_ros.nodes.feature_detector", []),
    ("spherical_vpc_ros.nodes.sphere_projector", []),
    (
        "spherical_vpc_ros.nodes.vpc_avoider",
        ["-p", "control_trigger:=feature", "-p", "avoidance.engage_window_s:=0.0"],
    ),
    ("spherical_vpc_ros.nodes.state_estimator", []),
]


def node_commands(*, mocap: bool, composed: bool) -> list[list[str]]:
    """One command per process: each node alone, or the image path in one container."""
    nodes = NODES if mocap else NODES[:3]
    if not composed:
        return [[sys.executable, "-m", module, "--ros-args", *args] for module, args in nodes]
    chain, rest = nodes[:3], nodes[3:]
    names = [module.split(".")[-1] for module, _ in chain]
    args = [a for _, node_args in chain for a in node_args]
    return [
        [sys.executable, "-m", "spherical_vpc_ros.nodes.container", *names, "--ros-args", *args],
        *([sys.executable, "-m", module, "--ros-args", *a] for module, a in rest),
    ]


#: The projector's reasons for not passing a detection on (its diagnostics).
PROJECTOR_REJECTIONS = ("no_camera_info", "no_attitude", "stale_attitude", "invalid")
#: The detector node's per-stage medians (its diagnostics) printed beside the latency.
DETECTOR_STAGES = (
    "arrival_lag_ms_p50",
    "decode_ms_p50",
    "detect_ms_p50",
    "detect_ms_p95",
    "publish_ms_p50",
    "deferred_ms_p50",
)
#: Its counters since it started (warm-up included): where a gap in the commands began.
DETECTOR_COUNTS = ("frames", "published", "tracks_dropped")


def _back_and_forth(n: int, frames: int) -> int:
    """The index of the ``n``-th image published from ``frames`` rendered ones: 0, 1, …,
    frames − 1, frames − 2, …, 1, 0, 1, … — the target moves on and back, never jumps.
    (Played in a loop, 0 after frames − 1, the target jumped back 15 px once a second:
    beyond the track's gate, so the detector coasted, dropped the track and searched whole
    frames for a fifth of all frames — a re-acquisition a second, no steady track.)"""
    period = 2 * (frames - 1)
    k = n % period
    return k if k < frames else period - k


def run_source(width: int, height: int, mocap: bool) -> None:
    """The camera (and mocap) source: its own process, so that publishing 1 MB frames never
    delays the listener's receipt of a command. Prints a line when it begins publishing,
    publishes until SIGINT and then prints the stamps of every image and mocap sample it
    published (JSON, wall clock)."""
    rclpy.init()
    node = rclpy.create_node("latency_source")
    pubs = {
        "image": node.create_publisher(Image, "image", SENSOR_PUB_QOS),
        "info": node.create_publisher(CameraInfo, "camera_info", SENSOR_PUB_QOS),
        "imu": node.create_publisher(Imu, "imu", SENSOR_PUB_QOS),
        "state": node.create_publisher(Odometry, "state", SENSOR_PUB_QOS),
        "pose": node.create_publisher(PoseStamped, "mocap/pose", SENSOR_PUB_QOS),
    }
    camera = CameraModel.pinhole(width, height, math.radians(90), R_body_cam=mount_rotation(0.0))
    renderer = SkyRenderer(
        replace(SkySettings(), width=width, height=height, horizon_fraction=None), seed=1
    )
    images = [
        array_to_image(
            renderer.render(k, [Target(width * 0.55 + 0.5 * k, height * 0.45, 3.0, -25.0)]),
            "mono8",
            seconds_to_stamp(0.0),
            "camera",
        )
        for k in range(30)
    ]
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (
        node.count_subscribers("image") < 1 or (mocap and node.count_subscribers("mocap/pose") < 1)
    ):
        rclpy.spin_once(node, timeout_sec=0.05)
    stamps: dict[str, list[float]] = {"images": [], "mocap": []}
    # Flying on at 0.2 m/s from here: a steady track (a wrap in it, as t % 100 was, is a
    # jump the estimator rightly rejects as an outlier).
    start = time.time()

    def publish_image() -> None:
        t = time.time()
        stamp = seconds_to_stamp(t)
        if not mocap:  # with mocap, state_estimator publishes the state
            pubs["state"].publish(
                state_to_odometry(
                    AircraftState(t, np.array([0.0, 0.0, -1.0]), v_forward=0.2),
                    frame_id="odom",
                    child_frame_id="base_stabilized",
                )
            )
            pubs["imu"].publish(imu_from_attitude(0.0, 0.0, 0.0, stamp, "base_link"))
        pubs["info"].publish(camera_info_from_model(camera, stamp, "camera"))
        image = images[_back_and_forth(len(stamps["images"]), len(images))]
        t = time.time()
        image.header.stamp = seconds_to_stamp(t)  # as a driver stamps it
        pubs["image"].publish(image)
        stamps["images"].append(t)

    def publish_mocap() -> None:
        t = time.time()
        pubs["pose"].publish(
            mocap_to_pose(t, np.array([0.2 * (t - start), 0.0, -1.0]), 0.0, 0.0, 0.0, "odom")
        )
        pubs["imu"].publish(imu_from_attitude(0.0, 0.0, 0.0, seconds_to_stamp(t), "base_link"))
        stamps["mocap"].append(t)

    node.create_timer(1.0 / 30.0, publish_image)
    if mocap:
        node.create_timer(0.01, publish_mocap)
    print(json.dumps({"began": time.time()}), flush=True)
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.01)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps(stamps), flush=True)


def run_resolution(
    width: int,
    height: int,
    seconds: float,
    logs: Path,
    *,
    mocap: bool,
    composed: bool = False,
    stage_probes: bool = False,
) -> dict[str, Any]:
    """One measurement; with ``mocap`` the 100 Hz mocap → state_estimator stream runs too;
    ``composed`` runs detector, projector and avoider in one process (svpc_container).
    The camera source is a process of its own (:func:`run_source`); this one only listens,
    counting what is stamped inside the measuring window. ``stage_probes``: listen to the
    detections and features too (their arrival times and counts) — which perturbs what is
    measured: two more readers on the image path and this process woken three times a
    frame, on two cores ≈ 1 ms of the p95 at 1280×720, so the latency runs go without."""
    processes = []
    for index, command in enumerate(node_commands(mocap=mocap, composed=composed)):
        run = f"{width}x{height}_{'composed' if composed else 'separate'}{'_mocap' * mocap}"
        with open(logs / f"{run}_process{index}.log", "w") as log:
            processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT))
    source = None
    try:
        rclpy.init()
        node = rclpy.create_node("latency_probe")
        counts = {"commands": 0, "detections": 0, "features": 0, "states": 0}
        latencies: list[float] = []
        seen: set[tuple[int, int]] = set()
        window = {"start": math.inf, "stop": math.inf}

        def stamp_s(stamp) -> float:
            return stamp.sec + 1e-9 * stamp.nanosec

        def inside(t: float) -> bool:
            return window["start"] <= t < window["stop"]

        def on_stamp(msg: Header) -> None:
            key = (msg.stamp.sec, msg.stamp.nanosec)
            if key in seen or not inside(stamp_s(msg.stamp)):
                return  # a timer step reusing an older feature, or outside the window
            seen.add(key)
            counts["commands"] += 1
            latencies.append(time.time() - stamp_s(msg.stamp))

        node.create_subscription(Header, "vpc/input_stamp", on_stamp, COMMAND_QOS)
        stage: dict[str, list[float]] = {"detection": [], "feature": []}
        detector_stages: dict[str, str] = {}  # the detector's own per-stage times
        projector: dict[str, str] = {}  # the projector's counters

        def on_diagnostics(msg: DiagnosticArray) -> None:
            now = time.time()
            for status in msg.status:
                if status.name.startswith("feature_detector") and inside(now):
                    detector_stages.update({v.key: v.value for v in status.values})
                if status.name.startswith("sphere_projector"):  # since its start
                    projector.update({v.key: v.value for v in status.values})

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, COMMAND_QOS)

        def arrival(name: str, count_key: str):
            def callback(msg) -> None:
                t = stamp_s(msg.header.stamp)
                if inside(t):
                    counts[count_key] += 1
                    stage[name].append(time.time() - t)

            return callback

        if stage_probes:
            node.create_subscription(
                PointStamped, "detection", arrival("detection", "detections"), COMMAND_QOS
            )
            node.create_subscription(
                Vector3Stamped, "feature", arrival("feature", "features"), COMMAND_QOS
            )

        def on_state(msg: Odometry) -> None:
            counts["states"] += inside(stamp_s(msg.header.stamp))

        node.create_subscription(Odometry, "state", on_state, SENSOR_PUB_QOS)
        # Wait for discovery: every node process up (publishing its outputs).
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (
            node.count_publishers("vpc/input_stamp") < 1
            or (mocap and node.count_publishers("state") < 1)
            or (stage_probes and min(map(node.count_publishers, ("detection", "feature"))) < 1)
        ):
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(2.0)  # solver load in vpc_avoider
        command = [sys.executable, __file__, "--source", f"{width}x{height}"]
        source = subprocess.Popen(
            command + (["--mocap"] if mocap else []), stdout=subprocess.PIPE, text=True
        )
        assert source.stdout is not None
        began = json.loads(source.stdout.readline())["began"]  # discovered, publishing
        window["start"] = began + 2.0  # after 2 s of warm-up
        window["stop"] = window["start"] + seconds
        while time.time() < window["stop"] + 1.0:  # what is in flight still arrives
            rclpy.spin_once(node, timeout_sec=0.01)
        source.send_signal(signal.SIGINT)
        out, _ = source.communicate(timeout=30)
        published = json.loads(out.strip().splitlines()[-1])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in [*processes, *([source] if source else [])]:  # never leave one behind
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in processes:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
    ms = np.array(latencies) * 1e3
    stages = {
        f"{name}_median_ms": float(np.median(v) * 1e3) if v else math.nan
        for name, v in stage.items()
    }

    def detector_value(key: str) -> float:
        return float(detector_stages.get(key, "nan"))

    return {
        "median_ms": float(np.median(ms)) if len(ms) else math.nan,
        "p95_ms": float(np.percentile(ms, 95)) if len(ms) else math.nan,
        "max_ms": float(np.max(ms)) if len(ms) else math.nan,
        "images": sum(window["start"] <= t < window["stop"] for t in published["images"]),
        "mocap": sum(window["start"] <= t < window["stop"] for t in published["mocap"]),
        **counts,
        **stages,
        **{k: detector_value(k) for k in DETECTOR_STAGES + DETECTOR_COUNTS},
        "projector_rejected": ", ".join(
            f"{k} {projector[k]}" for k in PROJECTOR_REJECTIONS if projector.get(k, "0") != "0"
        )
        or "none",
    }


def detector_line(r: dict[str, Any]) -> str:
    """The detector node's own stage medians and counts since its start (its diagnostics)."""
    return (
        f"arrival {r['arrival_lag_ms_p50']:.2f} ms after the stamp, decode "
        f"{r['decode_ms_p50']:.2f}, detect {r['detect_ms_p50']:.2f} (p95 "
        f"{r['detect_ms_p95']:.2f}), publish {r['publish_ms_p50']:.2f} ms, then deferred "
        f"{r['deferred_ms_p50']:.2f} ms; since its start {r['frames']:.0f} frames → "
        f"{r['published']:.0f} detections, {r['tracks_dropped']:.0f} tracks dropped"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--logs", type=Path, help="keep the node processes' logs here")
    parser.add_argument("--source", help=argparse.SUPPRESS)  # WIDTHxHEIGHT: be the source
    parser.add_argument("--mocap", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.source:
        width, height = (int(v) for v in args.source.split("x"))
        run_source(width, height, args.mocap)
        return
    layouts = {  # key prefix of the last line → (description, composed?)
        "": ("one process per node", False),
        "composed_": (
            "detector + projector + avoider composed in one process (svpc_container)",
            True,
        ),
    }
    p95: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        logs = args.logs or Path(tmp)
        logs.mkdir(parents=True, exist_ok=True)
        for prefix, (layout, composed) in layouts.items():
            for width, height in ((640, 480), (1280, 720)):
                r = run_resolution(
                    width, height, args.seconds, logs, mocap=False, composed=composed
                )
                p95[f"{prefix}latency_p95_ms_{width}x{height}"] = r["p95_ms"]
                print(
                    f"latency {width}×{height}, {layout}: median {r['median_ms']:.2f} ms, p95 "
                    f"{r['p95_ms']:.2f} ms, max {r['max_ms']:.1f} ms; images {r['images']} → "
                    f"commands {r['commands']}; "
                    f"in the detector node (medians): {detector_line(r)}",
                    flush=True,
                )
        for width, height in ((640, 480), (1280, 720)):
            r = run_resolution(width, height, args.seconds, logs, mocap=True, stage_probes=True)
            print(
                f"keeping up, {width}×{height} at 30 fps + mocap at 100 Hz, with the stage "
                f"probes: images {r['images']} → detections {r['detections']} → features "
                f"{r['features']} → commands {r['commands']}; mocap {r['mocap']} → states "
                f"{r['states']} (median image → detection {r['detection_median_ms']:.2f} ms, → "
                f"feature {r['feature_median_ms']:.2f} ms; latency median {r['median_ms']:.2f}, "
                f"p95 {r['p95_ms']:.2f} ms under this load); detector: {detector_line(r)}; "
                f"projector rejections since its start: {r['projector_rejected']}",
                flush=True,
            )
    print(" ".join(f"{key}={value:.3f}" for key, value in p95.items()))


if __name__ == "__main__":
    main()

"""End-to-end latency over DDS: image stamp → the command that used it.

Starts feature_detector, sphere_projector and vpc_avoider (``control_trigger: feature``)
as separate processes on a private DDS domain, publishes a 30 fps camera stream (a dim
target on synthetic sky, stamped with the wall clock) with CameraInfo, IMU attitude and a
state, plus a 100 Hz mocap stream through state_estimator, and listens to
``vpc/input_stamp`` (the stamp of the image whose feature each command used). Prints median
and p95 latency per resolution and message counts (published → detected → projected →
commanded, mocap → state), then a machine-readable last line:
``latency_p95_ms_640x480=<f> latency_p95_ms_1280x720=<f>``.

Run: ``.venv/bin/python benchmarks/graph_latency.py [--seconds 15]``.
"""

from __future__ import annotations

import argparse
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

DOMAIN = str(150 + os.getpid() % 50)
os.environ["ROS_DOMAIN_ID"] = DOMAIN
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# Large shared-memory segments: images travel whole (see config/fastdds_profile.xml).
os.environ.setdefault(
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    str(Path(__file__).resolve().parents[1] / "config" / "fastdds_profile.xml"),
)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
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


#: The detector node's per-stage medians (its diagnostics) printed beside the latency.
DETECTOR_STAGES = ("arrival_lag_ms_p50", "decode_ms_p50", "detect_ms_p50", "publish_ms_p50")


def run_resolution(
    width: int, height: int, seconds: float, logs: Path, *, mocap: bool, composed: bool = False
) -> dict[str, float]:
    """One measurement; with ``mocap`` the 100 Hz mocap → state_estimator stream runs too;
    ``composed`` runs detector, projector and avoider in one process (svpc_container)."""
    processes = []
    for index, command in enumerate(node_commands(mocap=mocap, composed=composed)):
        with open(logs / f"process{index}_{width}_{composed}.log", "w") as log:
            processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT))
    try:
        rclpy.init()
        node = rclpy.create_node("latency_probe")
        pubs = {
            "image": node.create_publisher(Image, "image", SENSOR_PUB_QOS),
            "info": node.create_publisher(CameraInfo, "camera_info", SENSOR_PUB_QOS),
            "imu": node.create_publisher(Imu, "imu", SENSOR_PUB_QOS),
            "state": node.create_publisher(Odometry, "state", SENSOR_PUB_QOS),
            "pose": node.create_publisher(PoseStamped, "mocap/pose", SENSOR_PUB_QOS),
        }
        counts = {
            "images": 0,
            "detections": 0,
            "features": 0,
            "commands": 0,
            "mocap": 0,
            "states": 0,
        }
        latencies: list[float] = []
        seen: set[tuple[int, int]] = set()
        state: dict[str, Any] = {"k": 0, "measuring": False}

        def on_stamp(msg: Header) -> None:
            key = (msg.stamp.sec, msg.stamp.nanosec)
            if key in seen:
                return  # a timer step reusing an older feature
            seen.add(key)
            counts["commands"] += 1
            latencies.append(time.time() - (msg.stamp.sec + 1e-9 * msg.stamp.nanosec))

        node.create_subscription(Header, "vpc/input_stamp", on_stamp, COMMAND_QOS)
        stage: dict[str, list[float]] = {"detection": [], "feature": []}
        detector_stages: dict[str, str] = {}  # the detector's own per-stage times

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name.startswith("feature_detector") and state["measuring"]:
                    detector_stages.update({v.key: v.value for v in status.values})

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, COMMAND_QOS)

        def arrival(name: str, count_key: str):
            def callback(msg) -> None:
                counts[count_key] += 1
                stamp = msg.header.stamp
                stage[name].append(time.time() - (stamp.sec + 1e-9 * stamp.nanosec))

            return callback

        node.create_subscription(
            PointStamped, "detection", arrival("detection", "detections"), COMMAND_QOS
        )
        node.create_subscription(
            Vector3Stamped, "feature", arrival("feature", "features"), COMMAND_QOS
        )
        node.create_subscription(
            Odometry,
            "state",
            lambda _m: counts.__setitem__("states", counts["states"] + 1),
            SENSOR_PUB_QOS,
        )
        camera = CameraModel.pinhole(
            width, height, math.radians(90), R_body_cam=mount_rotation(0.0)
        )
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
        # Wait for discovery: every node process subscribed.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (
            node.count_subscribers("image") < 1
            or node.count_subscribers("feature") < 1
            or (mocap and node.count_subscribers("mocap/pose") < 1)
        ):
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(2.0)  # solver load in vpc_avoider
        state.update(k=0, measuring=False)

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
            image = images[state["k"] % len(images)]
            image.header.stamp = seconds_to_stamp(time.time())  # as a driver stamps it
            pubs["image"].publish(image)
            state["k"] += 1
            if state["measuring"]:
                counts["images"] += 1

        def publish_mocap() -> None:
            t = time.time()
            pubs["pose"].publish(
                mocap_to_pose(t, np.array([0.2 * (t % 100), 0.0, -1.0]), 0.0, 0.0, 0.0, "odom")
            )
            pubs["imu"].publish(imu_from_attitude(0.0, 0.0, 0.0, seconds_to_stamp(t), "base_link"))
            if state["measuring"]:
                counts["mocap"] += 1

        timers = [node.create_timer(1.0 / 30.0, publish_image)]
        if mocap:
            timers.append(node.create_timer(0.01, publish_mocap))
        warm_up_end = time.monotonic() + 2.0
        while time.monotonic() < warm_up_end:
            rclpy.spin_once(node, timeout_sec=0.01)
        latencies.clear()
        for values in stage.values():
            values.clear()
        for key in counts:
            counts[key] = 0
        state["measuring"] = True
        stop_at = time.monotonic() + seconds
        while time.monotonic() < stop_at:
            rclpy.spin_once(node, timeout_sec=0.01)
        state["measuring"] = False
        for timer in timers:
            node.destroy_timer(timer)  # stop publishing; what is in flight still arrives
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in processes:  # never leave node processes behind, even on an error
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

    def detector_ms(key: str) -> float:
        return float(detector_stages.get(key, "nan"))

    return {
        "median_ms": float(np.median(ms)) if len(ms) else math.nan,
        "p95_ms": float(np.percentile(ms, 95)) if len(ms) else math.nan,
        **counts,
        **stages,
        **{k: detector_ms(k) for k in DETECTOR_STAGES},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=15.0)
    args = parser.parse_args()
    layouts = {  # key prefix of the last line → (description, composed?)
        "": ("one process per node", False),
        "composed_": (
            "detector + projector + avoider composed in one process (svpc_container)",
            True,
        ),
    }
    p95: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for prefix, (layout, composed) in layouts.items():
            for width, height in ((640, 480), (1280, 720)):
                r = run_resolution(
                    width, height, args.seconds, Path(tmp), mocap=False, composed=composed
                )
                p95[f"{prefix}latency_p95_ms_{width}x{height}"] = r["p95_ms"]
                print(
                    f"latency {width}×{height}, {layout}: median {r['median_ms']:.2f} ms, p95 "
                    f"{r['p95_ms']:.2f} ms over {r['commands']} commands (median image → "
                    f"detection {r['detection_median_ms']:.2f} ms, → feature "
                    f"{r['feature_median_ms']:.2f} ms); images {r['images']} → detections "
                    f"{r['detections']} → features {r['features']}; in the detector node "
                    f"(medians): arrival {r['arrival_lag_ms_p50']:.2f} ms after the stamp, "
                    f"decode {r['decode_ms_p50']:.2f}, detect {r['detect_ms_p50']:.2f}, "
                    f"publish {r['publish_ms_p50']:.2f} ms",
                    flush=True,
                )
        for width, height in ((640, 480), (1280, 720)):
            r = run_resolution(width, height, args.seconds, Path(tmp), mocap=True)
            print(
                f"keeping up, {width}×{height} at 30 fps + mocap at 100 Hz: images "
                f"{r['images']} → detections {r['detections']} → features {r['features']} → "
                f"commands {r['commands']}; mocap {r['mocap']} → states {r['states']} "
                f"(latency p95 {r['p95_ms']:.2f} ms under this load)",
                flush=True,
            )
    print(" ".join(f"{key}={value:.3f}" for key, value in p95.items()))


if __name__ == "__main__":
    main()

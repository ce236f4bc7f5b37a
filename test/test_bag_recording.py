"""Recording bags: the MCAP rosbag2 writer, reindex after a kill, and the recorder node over
DDS against publishers of every QoS (issue 11, item 4)."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import spin_until, start_node, stop_node
from std_msgs.msg import String

from spherical_vpc_ros.bag.reader import messages, topic_counts
from spherical_vpc_ros.bag.reindex import reindex
from spherical_vpc_ros.bag.typestore import jazzy_typestore
from spherical_vpc_ros.bag.writer import BagWriter, qos_profile

TYPESTORE = jazzy_typestore()
STRING = TYPESTORE.types["std_msgs/msg/String"]


def _cdr(text: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(STRING(data=text), "std_msgs/msg/String"))


def _write(path, n: int, **options) -> BagWriter:
    writer = BagWriter(path, **options)
    writer.add_topic("/latched", "std_msgs/msg/String", [qos_profile(transient_local=True)])
    writer.add_topic("/stream", "std_msgs/msg/String")
    for i in range(n):
        topic = "/latched" if i % 10 == 0 else "/stream"
        writer.write(topic, 1_000_000_000 + i * 10_000_000, _cdr(f"message {i} " * 4))
    return writer


def test_the_bag_is_rosbag2_jazzy_and_other_mcap_tools_read_it(tmp_path):
    _write(tmp_path / "bag", 200).close()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy" and info["version"] == 9
    assert info["relative_file_paths"] == ["bag_0.mcap"]  # rosbag2's file naming
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_topic["/latched"]["message_count"] == 20
    assert by_topic["/latched"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == (
        "transient_local"
    )
    # rosbags (another implementation) reads it back, QoS included ...
    assert [m.data for _, _, m in messages(tmp_path / "bag")][:2] == [
        "message 0 " * 4,
        "message 1 " * 4,
    ]
    # ... and so does the MCAP reference library, chunks compressed with zstd.
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 200
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_files_split_by_duration_and_by_size(tmp_path):
    _write(tmp_path / "by_time", 300, max_bag_duration_s=1.0).close()  # 3 s of messages
    assert len(list((tmp_path / "by_time").glob("*.mcap"))) == 3
    _write(tmp_path / "by_size", 2000, max_bag_size=20_000, chunk_size=4_000).close()
    files = sorted((tmp_path / "by_size").glob("*.mcap"))
    assert len(files) >= 3
    assert sum(n for _, n in topic_counts(tmp_path / "by_size").values()) == 2000
    assert len(list(messages(tmp_path / "by_size"))) == 2000


def test_an_existing_directory_is_refused(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("data")
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        BagWriter(tmp_path / "bag")
    assert (tmp_path / "bag" / "keep.txt").read_text() == "data"


def test_a_killed_recording_is_readable_after_reindex(tmp_path):
    writer = _write(tmp_path / "live", 3000, chunk_size=8_000)
    assert writer._stream is not None
    writer._stream.flush()  # what the kernel holds when the process dies
    shutil.copytree(tmp_path / "live", tmp_path / "killed")
    mcap_file = tmp_path / "killed" / "killed_0.mcap"
    if not mcap_file.exists():
        (tmp_path / "killed" / "live_0.mcap").rename(mcap_file)
    size = mcap_file.stat().st_size
    with open(mcap_file, "r+b") as stream:
        stream.truncate(size - 500)  # the last chunk cut short
    result = reindex(tmp_path / "killed")
    assert result["recovered"] == ["killed_0.mcap"]
    assert (tmp_path / "killed" / "killed_0.mcap.unfinished").exists()  # nothing deleted
    recovered = [m.data for _, _, m in messages(tmp_path / "killed")]
    # Every message up to the last completed chunk, in order, none invented.
    assert 2000 < len(recovered) < 3000
    assert recovered == [f"message {i} " * 4 for i in range(len(recovered))]
    counts = topic_counts(tmp_path / "killed")
    assert counts["/stream"][1] + counts["/latched"][1] == len(recovered)


# ------------------------------------------------------------------ recorder over DDS
@pytest.fixture
def recorder(tmp_path):
    started = []

    def start(*args):
        log = tmp_path / f"recorder{len(started)}.log"
        process = start_node("spherical_vpc_ros.nodes.bag_recorder", *args, log=log)
        started.append((process, log))
        return process, log

    yield start
    for process, log in started:
        if process.poll() is None:
            assert stop_node(process) == 0, log.read_text()[-3000:]


def _wait_for_log(log, text: str, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log.read_text():
            return True
        time.sleep(0.1)
    return False


def test_the_recorder_matches_best_effort_and_latched_publishers(ros_node, recorder, tmp_path):
    bag = tmp_path / "bag"
    latched = ros_node.create_publisher(
        String,
        "/some/status",  # latched by its QoS, not by a name the recorder knows
        QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        ),
    )
    latched.publish(String(data="published before the recorder started"))
    best_effort = ros_node.create_publisher(
        String, "/camera/raw", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    process, log = recorder(
        "-p", f"output:={bag}", "-p", "topics:=['/some/status', '/camera/raw']"
    )
    assert _wait_for_log(log, "recording to")
    assert spin_until(ros_node, lambda: best_effort.get_subscription_count() > 0, 30)
    for i in range(50):
        best_effort.publish(String(data=f"frame {i}"))
        spin_until(ros_node, lambda: False, 0.02)
    assert stop_node(process) == 0, log.read_text()[-3000:]
    counts = topic_counts(bag)
    assert counts["/some/status"][1] == 1  # the latched sample, once
    assert counts["/camera/raw"][1] >= 45  # best effort on one machine: nearly all
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
        for t in meta["topics_with_message_count"]
    }
    assert qos["/some/status"]["durability"] == "transient_local"
    assert qos["/camera/raw"]["reliability"] == "best_effort"


def test_the_recorder_refuses_an_existing_bag_directory(recorder, tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("an earlier run")
    process, log = recorder("-p", f"output:={bag}")
    assert process.wait(timeout=30) == 1
    assert "refusing to overwrite" in log.read_text()
    assert (bag / "metadata.yaml").read_text() == "an earlier run"


def test_a_recorder_killed_mid_run_leaves_a_bag_reindex_recovers(ros_node, recorder, tmp_path):
    bag = tmp_path / "bag"
    publisher = ros_node.create_publisher(String, "/chatter", 10)
    process, log = recorder("-p", f"output:={bag}", "-p", "metadata_period_s:=0.2")
    assert _wait_for_log(log, "recording to")
    assert spin_until(ros_node, lambda: publisher.get_subscription_count() > 0, 30)
    for i in range(3000):  # several 1 MiB chunks of 2 kB messages
        publisher.publish(String(data=f"{i:06d}" + "x" * 2000))
        if i % 50 == 0:
            spin_until(ros_node, lambda: False, 0.01)
    spin_until(ros_node, lambda: False, 1.0)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    assert (bag / "metadata.yaml").exists()  # kept current while recording
    result = subprocess.run(
        [sys.executable, "-m", "spherical_vpc_ros.bag.reindex", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    data = [m.data for _, _, m in messages(bag, ["/chatter"])]
    assert len(data) >= 1000  # up to the last completed chunk
    numbers = [int(d[:6]) for d in data]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)


def test_the_player_keeps_a_latched_topic_latched(ros_node, tmp_path):
    """A late subscriber still gets the latched sample the player published before it
    joined (the recorded transient-local QoS), and the stream's timing is kept."""
    from ros_helpers import ros_env

    bag = tmp_path / "latched"
    writer = BagWriter(bag)
    writer.add_topic("/status", "std_msgs/msg/String", [qos_profile(transient_local=True)])
    writer.add_topic("/ticks", "std_msgs/msg/String")
    writer.write("/status", 1_000_000_000, _cdr("armed"))
    # 60 s of a 10 Hz stream after it: the player outlives the late subscriber's
    # discovery and the writer's first heartbeats however slow the machine (it is
    # stopped once the latched sample is in).
    for i in range(600):
        writer.write("/ticks", 1_000_000_000 + (i + 1) * 100_000_000, _cdr(f"tick {i}"))
    writer.close()
    tick_times: list[float] = []
    ros_node.create_subscription(
        String, "/ticks", lambda _: tick_times.append(time.monotonic()), 10
    )
    player = subprocess.Popen(
        [sys.executable, "-m", "spherical_vpc_ros.bag.play", str(bag), "--delay", "0.5"],
        env=ros_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        # Ticks arriving: the player is playing, and /status went out before them.
        assert spin_until(ros_node, lambda: len(tick_times) >= 3, 30), _output(player)
        latched: list = []
        ros_node.create_subscription(
            String,
            "/status",
            latched.append,
            QoSProfile(
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            ),
        )
        assert spin_until(ros_node, lambda: bool(latched), 40), _output(player)
        assert latched[0].data == "armed"
        assert player.poll() is None  # still playing: the sample was the latched one
        # The recorded 0.1 s spacing is kept (not the whole stream in a burst).
        spin_until(ros_node, lambda: len(tick_times) >= 20, 10)
        spacing = float(np.median(np.diff(tick_times)))
        assert 0.07 < spacing < 0.13, spacing
        assert stop_node(player) in (0, 130)  # a clean stop on SIGINT
    finally:
        if player.poll() is None:
            player.kill()


def _output(process: subprocess.Popen) -> str:
    """What a still-running child printed so far (it is stopped)."""
    process.kill()
    out, _ = process.communicate(timeout=10)
    return out or ""

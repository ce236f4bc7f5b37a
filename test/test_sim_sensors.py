"""The simulator's camera reports what the real detector would: its track confirmation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.sim.plant import PlantState
from spherical_vpc_ros.sim.scenario import CameraSpec, SensorSpec
from spherical_vpc_ros.sim.sensors import FeatureSensor, TrackConfirmation

HIT = FeatureMeasurement(0.0, 1.5, 0.1)


def _reported(track: TrackConfirmation, frames: str) -> str:
    """Frames as 'x' (a detection) or '.' (none) → what is reported, the same way."""
    return "".join(
        "x" if track.update(HIT if frame == "x" else None) is not None else "." for frame in frames
    )


@pytest.mark.parametrize(
    ("frames", "reported"),
    [
        ("x.........", ".........."),  # a one-frame glimpse is never a detection
        ("x.x.x.x.x.", ".........."),  # nor every other frame: the count restarts
        ("xx........", ".x........"),  # confirmed on the second frame in a row
        (".xxxx.....", "..xxx....."),
        ("xx.....x..", ".x.....x.."),  # five frames of coasting: still the same track
        ("xx......x.", ".x........"),  # six: dropped, to be confirmed again
        ("xx......xx", ".x.......x"),
    ],
)
def test_a_track_is_reported_from_its_second_frame_in_a_row_and_coasts_five(frames, reported):
    assert _reported(TrackConfirmation(2, 5), frames) == reported


def test_three_frames_to_confirm_and_one_frame_confirming_everything():
    assert _reported(TrackConfirmation(3, 0), "xx.xxx.xx") == ".....x..."
    assert _reported(TrackConfirmation(1, 0), "x.xx..x") == "x.xx..x"
    track = TrackConfirmation(3, 0)
    _reported(track, "xx.x")
    assert track.held_back == 3


def _camera_sensor(confirm_frames: int) -> FeatureSensor:
    spec = SensorSpec(
        mode="camera",
        camera=CameraSpec(pixel_noise_px=0.0),  # 90° ahead
        confirm_frames=confirm_frames,
    )
    return FeatureSensor(spec, np.random.default_rng(1))


def test_the_simulated_camera_reports_an_object_ahead_from_the_confirming_frame():
    """An object 3 m dead ahead: imaged every frame; reported from the second."""
    truth = PlantState(position=np.zeros(3), velocity=np.zeros(3), yaw=0.0)
    ahead = np.array([3.0, 0.0, 0.0])
    for confirm_frames, first in ((2, 1), (1, 0)):
        sensor = _camera_sensor(confirm_frames)
        out = [sensor.capture(0.04 * k, truth, ahead, 0.0, 0.0) for k in range(4)]
        assert [o is not None for o in out] == [k >= first for k in range(4)]
        assert out[3] is not None and out[3].sigma == pytest.approx(math.pi / 2, abs=1e-6)


def test_the_virtual_point_is_never_gated():
    sensor = FeatureSensor(SensorSpec(mode="virtual", confirm_frames=3), np.random.default_rng(1))
    truth = PlantState(position=np.zeros(3), velocity=np.zeros(3), yaw=0.0)
    assert sensor.capture(0.0, truth, np.array([3.0, 0.0, 0.0]), 0.0, 0.0) is not None


@pytest.mark.parametrize("field", [{"confirm_frames": 0}, {"track_coast_frames": -1}])
def test_a_nonsense_confirmation_is_refused(field):
    with pytest.raises(ConfigError, match="confirm_frames"):
        SensorSpec(mode="camera", **field)

"""The simulator's camera reports what the real detector would: its track confirmation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.detection.detector import DetectorSettings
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
        ("x.........", ".........."),  # a one-frame glimpse is never a detection: T = 4
        ("xx........", ".x........"),  # T = 4, then 4 + 0.85·4 = 7.4 ≥ 4.5
        ("x.x.......", "..x......."),  # 4, max(0, −2 + 3.4) = 1.4, 4 + 1.19 = 5.19
        ("x..x..x...", ".........."),  # two frames without wear it out: 4, 1.4, 0, 4, …
        ("xx.....x..", ".x.....x.."),  # five frames of coasting: still the same track
        ("xx......x.", ".x........"),  # six: dropped, to be confirmed again
        ("xx......xx", ".x.......x"),
    ],
)
def test_a_track_is_confirmed_by_the_detectors_hmm_score_and_coasts_five(frames, reported):
    """The score written out with the detector's defaults (β = 2, α = 0.85, threshold 4.5,
    an SNR-6 target: 4 of evidence a frame with it, −2 without)."""
    assert _reported(TrackConfirmation(6.0, 5), frames) == reported


@pytest.mark.parametrize("snr", [3.5, 4.0, 5.0, 6.0, 10.0])
def test_a_steady_target_is_confirmed_after_the_detectors_frames_to_confirm(snr):
    """Against the detector's closed form (DetectorSettings.frames_to_confirm)."""
    reported = _reported(TrackConfirmation(snr, 5), "x" * 20)
    assert reported.index("x") + 1 == DetectorSettings().frames_to_confirm(snr)


def test_without_a_target_snr_every_detection_is_reported():
    track = TrackConfirmation(None, 0)
    assert _reported(track, "x.xx..x") == "x.xx..x" and track.held_back == 0
    track = TrackConfirmation(6.0, 5)
    _reported(track, "x..x..x")
    assert track.held_back == 3


def _camera_sensor(target_snr: float | None) -> FeatureSensor:
    spec = SensorSpec(
        mode="camera",
        camera=CameraSpec(pixel_noise_px=0.0),  # 90° ahead
        target_snr=target_snr,
    )
    return FeatureSensor(spec, np.random.default_rng(1))


def test_the_simulated_camera_reports_an_object_ahead_from_the_confirming_frame():
    """An object 3 m dead ahead: imaged every frame; reported from the frame that confirms
    its track (the second at SNR 6, the third at SNR 4), or from the first ungated."""
    truth = PlantState(position=np.zeros(3), velocity=np.zeros(3), yaw=0.0)
    ahead = np.array([3.0, 0.0, 0.0])
    for target_snr, first in ((6.0, 1), (4.0, 2), (None, 0)):
        sensor = _camera_sensor(target_snr)
        out = [sensor.capture(0.04 * k, truth, ahead, 0.0, 0.0) for k in range(4)]
        assert [o is not None for o in out] == [k >= first for k in range(4)]
        assert out[3] is not None and out[3].sigma == pytest.approx(math.pi / 2, abs=1e-6)


def test_the_virtual_point_is_never_gated():
    sensor = FeatureSensor(SensorSpec(mode="virtual", target_snr=3.5), np.random.default_rng(1))
    truth = PlantState(position=np.zeros(3), velocity=np.zeros(3), yaw=0.0)
    assert sensor.capture(0.0, truth, np.array([3.0, 0.0, 0.0]), 0.0, 0.0) is not None


@pytest.mark.parametrize(
    ("field", "match"),
    [({"target_snr": 2.5}, "never confirms"), ({"track_coast_frames": -1}, "coast")],
)
def test_a_nonsense_confirmation_is_refused(field, match):
    with pytest.raises(ConfigError, match=match):
        SensorSpec(mode="camera", **field)

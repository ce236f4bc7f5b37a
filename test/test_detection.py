"""The point detector on synthetic sky: detection, localisation, clutter, dropouts, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, Target, target_from_range

CONTRAST = -15.0  # gray levels at full coverage: peak ≈ −13 after the PSF, noise σ = 2


def _sequence(
    frames: int,
    *,
    seed: int,
    size: float = 2.5,
    contrast: float = CONTRAST,
    visible=lambda k: True,
    detector: PointDetector | None = None,
):
    renderer = SkyRenderer(SkySettings(), seed=seed)
    detector = detector or PointDetector()
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(150, 450), rng.uniform(100, 300)
    du, dv = rng.uniform(-0.8, 0.8, 2)
    out = []
    for k in range(frames):
        target = Target(u + du * k, v + dv * k, size, contrast)
        image = renderer.render(k, [target] if visible(k) else [])
        result = detector.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        out.append((target, result))
    return out


@pytest.mark.parametrize("size", [2.0, 3.0, 4.0])
def test_detects_small_dim_target_with_subpixel_accuracy(size):
    errors, confirmed = [], []
    for seed in range(4):
        run = _sequence(40, seed=seed, size=size)
        first = next(k for k, (_, r) in enumerate(run) if r.detections)
        confirmed.append(first)
        for target, result in run[first + 2 :]:
            assert result.detections, "track lost"
            d = result.detections[0]
            errors.append(math.hypot(d.u - target.u, d.v - target.v))
    rms = math.sqrt(np.mean(np.square(errors)))
    assert rms < 0.5, f"{size} px: {rms:.2f} px RMS"
    assert np.median(confirmed) <= 6 and max(confirmed) <= 12  # ≤ 0.4 s at 30 fps


def test_temporal_stage_rejects_single_frame_clutter_that_cmo_alone_accepts():
    """A bright-contrast blob for one frame: a CMO threshold detector fires, the HMM bank
    does not (its threshold is above the single-frame clip)."""
    renderer = SkyRenderer(SkySettings(), seed=9)
    detector = PointDetector()
    settings = detector.settings
    assert settings.single_frame_rejected
    fired_cmo, fired_tbd = 0, 0
    for k in range(60):
        flashes = [Target(100 + 7 * k % 400, 120 + 5 * k % 200, 3.0, -40.0)] if k % 6 == 3 else []
        image = renderer.render(k, flashes)
        result = detector.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        fired_tbd += bool(result.detections)
        # CMO-only detector: single-frame SNR map above a (generous) threshold of 5.
        from spherical_vpc_ros.core.detection.spatial import (
            cmo,
            line_kernels,
            max_pool2,
            normalise,
        )

        z = normalise(max_pool2(cmo(image, line_kernels(5), "both")), 32, 1.0, 100.0)
        z[np.asarray(renderer.sky_mask[::2, ::2][: z.shape[0], : z.shape[1]]) == 0] = 0
        fired_cmo += bool(flashes) and z.max() > 5.0
    assert fired_cmo == 10  # every flash
    assert fired_tbd == 0


def test_holds_a_track_through_short_dropouts_then_drops_it():
    """The track survives a 4-frame dropout with its id; once the target is gone for good,
    the HMM evidence decays, the track coasts ``max_missed_frames`` frames, then drops."""
    settings = DetectorSettings(max_missed_frames=5)
    gap = range(20, 24)
    run = _sequence(
        80, seed=3, visible=lambda k: k not in gap and k < 40, detector=PointDetector(settings)
    )
    ids = [r.detections[0].track_id for _, r in run[12:40] if r.detections]
    assert len(ids) == 28 and len(set(ids)) == 1  # detected every frame, one track
    after = [r.detections[0] if r.detections else None for _, r in run[40:80]]
    coasting = [d for d in after if d is not None and d.coasting]
    assert len(coasting) == settings.max_missed_frames
    last = max(i for i, d in enumerate(after) if d is not None)
    assert all(d is None for d in after[last + 1 :]) and last < 20
    assert after[last].coasting


@pytest.mark.parametrize("encoding", ["mono8", "mono16", "bgr8", "rgb8"])
def test_every_supported_encoding_detects(encoding):
    renderer = SkyRenderer(SkySettings(), seed=5)
    detector = PointDetector()
    hits = 0
    for k in range(20):
        image = renderer.render(k, [Target(300 + 0.3 * k, 200, 3.0, -20.0)], encoding=encoding)
        hits += bool(detector.process(image, encoding, k / 30.0).detections)
    assert hits >= 14


@pytest.mark.parametrize(
    ("image", "encoding", "reason"),
    [
        (np.zeros((0, 0), np.uint8), "mono8", "empty"),
        (np.zeros((48, 64), np.float64), "mono8", "dtype"),
        (np.zeros((48, 64), np.uint8), "yuv422", "unsupported"),
        (np.zeros((48, 64), np.uint8), "bgr8", "channel"),
        (np.full((48, 64), np.nan, np.float32), "32FC1", "NaN"),
    ],
)
def test_bad_input_is_a_counted_rejection(image, encoding, reason):
    detector = PointDetector()
    result = detector.process(image, encoding, 0.0)
    assert result.rejected is not None and reason in result.rejected
    assert detector.counters.rejected == 1 and result.detections == ()


def test_size_change_mid_stream_resets_and_is_counted():
    detector = PointDetector()
    detector.process(np.full((480, 640), 200, np.uint8), "mono8", 0.0)
    result = detector.process(np.full((240, 320), 200, np.uint8), "mono8", 0.04)
    assert result.rejected is None
    assert detector.counters.size_changes == 1


def test_target_size_and_contrast_follow_range_through_the_camera_model():
    camera = CameraModel.pinhole(640, 480, math.radians(90), R_body_cam=mount_rotation(0.0))
    near = target_from_range(camera, np.array([1.0, 0.0, 0.0]), 20.0)
    far = target_from_range(camera, np.array([1.0, 0.0, 0.0]), 80.0)
    assert near is not None and far is not None
    assert near.u == pytest.approx(320) and near.v == pytest.approx(240)
    assert near.diameter_px == pytest.approx(4 * far.diameter_px)
    assert abs(near.peak_contrast(0.7)) > abs(far.peak_contrast(0.7))
    assert target_from_range(camera, np.array([-1.0, 0.0, 0.0]), 20.0) is None  # behind


def test_bad_detector_settings_are_refused():
    with pytest.raises(ConfigError, match="structuring_length"):
        DetectorSettings(structuring_length=4)
    with pytest.raises(ConfigError, match="forgetting"):
        DetectorSettings(forgetting=1.0)


def test_frames_to_confirm_formula_matches_the_recursion():
    s = DetectorSettings()  # clip 6, β 2, α 0.85, threshold 4.5
    assert s.frames_to_confirm(6.0) == 2  # 4 + 0.85·4 = 7.4 ≥ 4.5 > 4
    assert s.frames_to_confirm(3.0) == 7  # 1·(1 − 0.85⁷)/0.15 = 4.7
    assert math.isinf(s.frames_to_confirm(2.5))  # 0.5 / 0.15 = 3.3 < 4.5
    # The formula against the recursion itself:
    for snr in (2.8, 3.5, 5.0, 9.0):
        t, n = 0.0, 0
        while t < s.detection_threshold and n < 100:
            t = max(0.0, min(snr, s.snr_clip) - s.evidence_bias + s.forgetting * t)
            n += 1
        assert n == s.frames_to_confirm(snr)

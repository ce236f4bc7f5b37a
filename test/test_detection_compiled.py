"""The detector's compiled temporal stage against the OpenCV/NumPy reference, and the
track-gated (windowed) processing against whole-frame processing."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector
from spherical_vpc_ros.core.detection.spatial import LocalStatistics
from spherical_vpc_ros.core.detection.temporal import HmmFilterBank
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, Target

VELOCITY_SETS = [
    ((0, 0), (2, 0), (-2, 0)),  # the default branches
    ((0, 0), (0, 2), (0, -2), (3, -1)),  # vertical and oblique motion, odd shifts
    ((1, 1),),
]


def _response_sequence(shape: tuple[int, int], frames: int, seed: int) -> list[np.ndarray]:
    """Pooled-response-like uint8 maps: noise with a few moving blobs and a bright edge."""
    rng = np.random.default_rng(seed)
    h, w = shape
    out = []
    for k in range(frames):
        image = rng.gamma(2.0, 2.0, shape).astype(np.float32)
        for i in range(3):
            y, x = (7 + 5 * i + k) % h, (3 + 11 * i + 2 * k) % w
            image[y, x] += 30.0
        image[:, -1] += 20.0  # clutter on the border column
        out.append(np.clip(image, 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("velocities", VELOCITY_SETS)
@pytest.mark.parametrize("shape", [(36, 64), (17, 23), (5, 6)])
def test_compiled_bank_equals_the_reference(velocities, shape):
    """Oracle: the per-branch OpenCV dilate / scaleAdd / threshold / max on the SNR map."""
    reference = HmmFilterBank(velocities, 0.85, 2.0)
    compiled = HmmFilterBank(velocities, 0.85, 2.0)
    frames = _response_sequence(shape, 25, seed=len(velocities) + shape[0])
    statistics = LocalStatistics(frames[0], 8, 1.0)
    peak = 0.0
    for pooled in frames:
        expected = reference.update(statistics.snr(pooled, 6.0)).copy()
        got = compiled.update_compiled(pooled, statistics.mean, statistics.inverse_std, 6.0)
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-5)
        peak = max(peak, float(expected.max()))
    assert peak > 1.0  # the blobs built evidence: the comparison is not of zeros


def _twin_banks(velocities, shape, frames: int, seed: int):
    """Two equal banks, a response sequence and its statistics' arguments."""
    banks = (HmmFilterBank(velocities, 0.85, 2.0), HmmFilterBank(velocities, 0.85, 2.0))
    sequence = _response_sequence(shape, frames, seed=seed)
    statistics = LocalStatistics(sequence[0], 8, 1.0)
    return (*banks, sequence, (statistics.mean, statistics.inverse_std, 6.0))


@pytest.mark.parametrize("velocities", VELOCITY_SETS)
def test_a_window_update_equals_the_whole_frame_inside_the_window(velocities):
    """After identical histories, one windowed step gives the whole-frame step's score
    inside the window and leaves the maps outside it as they were."""
    shape, window = (40, 60), (5, 21, 30, 58)
    whole, windowed, frames, args = _twin_banks(velocities, shape, 12, seed=3)
    for pooled in frames[:-1]:
        whole.update_compiled(pooled, *args)
        before = windowed.update_compiled(pooled, *args).copy()
    expected = whole.update_compiled(frames[-1], *args)
    got = windowed.update_compiled(frames[-1], *args, windows=[window])
    r0, r1, c0, c1 = window
    np.testing.assert_array_equal(got[r0:r1, c0:c1], expected[r0:r1, c0:c1])
    outside = np.ones(shape, bool)
    outside[r0:r1, c0:c1] = False
    np.testing.assert_array_equal(got[outside], before[outside])


@pytest.mark.parametrize("velocities", VELOCITY_SETS)
def test_several_windows_in_one_step_equal_the_whole_frame_inside_each(velocities):
    """A track window overlapping a search strip, updated in one step: inside both (and
    their overlap, computed twice) the whole-frame step's maps, as if the union had been
    updated at once; a second step from there still equals the whole frame in both
    (each window read the maps of the last step, not its neighbour's new ones)."""
    shape = (40, 60)
    windows = [(12, 30, 20, 44), (0, 14, 0, 60)]  # a window reaching into the strip above
    whole, windowed, frames, args = _twin_banks(velocities, shape, 14, seed=5)
    for pooled in frames[:-2]:
        whole.update_compiled(pooled, *args)
        windowed.update_compiled(pooled, *args)
    # the inner region, away from the windows' outer borders by the branch reach
    reach = 1 + max(max(abs(dx), abs(dy)) for dx, dy in velocities)
    for step, pooled in enumerate(frames[-2:]):
        expected = whole.update_compiled(pooled, *args)
        got = windowed.update_compiled(pooled, *args, windows=windows)
        margin = reach * step  # the second step's edges read stale maps outside
        for r0, r1, c0, c1 in windows:
            inner = (
                slice(r0 + margin if r0 else 0, r1 - margin),
                slice(c0 + margin if c0 else 0, c1 - margin if c1 < shape[1] else c1),
            )
            np.testing.assert_array_equal(got[inner], expected[inner])
        assert expected[:14].max() > 1.0


def test_after_window_frames_the_outside_continues_from_the_last_whole_frame():
    """Window frames leave T_b outside the window as the last whole frame left it, so the
    next whole frame continues from there: outside the window (less the reach of the
    branch shifts) it equals a bank that skipped the window frames."""
    velocities = VELOCITY_SETS[1]
    shape, window = (40, 60), (5, 21, 30, 58)
    frames = _response_sequence(shape, 6, seed=8)
    statistics = LocalStatistics(frames[0], 8, 1.0)
    args = (statistics.mean, statistics.inverse_std, 6.0)
    gated = HmmFilterBank(velocities, 0.85, 2.0)
    skipped = HmmFilterBank(velocities, 0.85, 2.0)
    for bank in (gated, skipped):
        bank.update_compiled(frames[0], *args)
        bank.update_compiled(frames[1], *args)
    gated.update_compiled(frames[2], *args, windows=[window])  # one window frame
    expected = skipped.update_compiled(frames[3], *args).copy()
    got = gated.update_compiled(frames[3], *args)
    reach = 1 + max(max(abs(dx), abs(dy)) for dx, dy in velocities)
    r0, r1, c0, c1 = window
    far = np.ones(shape, bool)
    far[max(0, r0 - reach) : r1 + reach, max(0, c0 - reach) : c1 + reach] = False
    np.testing.assert_array_equal(got[far], expected[far])
    assert expected[far].max() > 1.0  # evidence there, not a comparison of zeros


def _track_run(settings: DetectorSettings, seed: int, frames: int = 60, visible=None):
    """Detections of a moving target on rendered sky (a fixed seed: both runs see the same
    images)."""
    renderer = SkyRenderer(SkySettings(), seed=seed)
    detector = PointDetector(settings)
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(150, 450), rng.uniform(100, 300)
    du, dv = rng.uniform(-1.5, 1.5, 2)
    out = []
    for k in range(frames):
        target = Target(u + du * k, v + dv * k, 2.5, -15.0)
        shown = visible is None or visible(k)
        image = renderer.render(k, [target] if shown else [])
        result = detector.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        out.append((target, result.detections[0] if result.detections else None))
    return out, detector


def test_compiled_detector_equals_the_reference_detector():
    base = DetectorSettings(search_every_frames=1)
    for seed in range(3):
        reference, _ = _track_run(replace(base, compiled=False), seed)
        compiled, _ = _track_run(base, seed)
        for (_, a), (_, b) in zip(reference, compiled, strict=True):
            assert (a is None) == (b is None)
            if a is not None and b is not None:
                assert (a.track_id, a.track_age, a.coasting) == (
                    b.track_id,
                    b.track_age,
                    b.coasting,
                )
                assert a.u == pytest.approx(b.u, abs=1e-6) and a.v == pytest.approx(b.v, abs=1e-6)
                assert a.score == pytest.approx(b.score, rel=1e-5)


@pytest.mark.parametrize("strips", [True, False])
def test_gated_tracking_reports_what_whole_frame_processing_reports(strips):
    """Windowed frames (with a search strip, or between whole-frame searches) follow the
    target as whole frames do: the same frames with a track, positions within a hundredth
    of a pixel."""
    whole_settings = DetectorSettings(search_every_frames=1)
    gated_settings = DetectorSettings(search_every_frames=4, search_strips=strips)
    windowed = 0
    for seed in range(4):
        whole, _ = _track_run(whole_settings, seed)
        gated, detector = _track_run(gated_settings, seed)
        windowed += detector.counters.window_frames
        for (_, a), (_, b) in zip(whole, gated, strict=True):
            assert (a is None) == (b is None)
            if a is not None and b is not None:
                assert math.hypot(a.u - b.u, a.v - b.v) < 0.01
                assert a.track_id == b.track_id and a.coasting == b.coasting
    assert windowed > 4 * 30  # most frames after confirmation were windowed


def test_the_first_window_frame_scores_as_the_whole_frame_does_inside_the_window():
    """One window frame after identical whole frames: CMO, pooling, mask and HMM inside the
    window equal the whole frame's to the bit (the crop's margin hides its own borders)."""
    renderer = SkyRenderer(SkySettings(), seed=1)
    whole = PointDetector(DetectorSettings(search_every_frames=1))
    gated = PointDetector(DetectorSettings(search_every_frames=4))
    for k in range(40):
        target = Target(300 + 0.7 * k, 200 - 0.4 * k, 2.5, -15.0)
        image = renderer.render(k, [target])
        whole.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        gated.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        if gated.last_window is not None:
            break
    assert gated.last_window is not None, "no window frame"
    assert whole.last_score_map is not None and gated.last_score_map is not None
    r0, r1, c0, c1 = gated.last_window
    assert (r1 - r0, c1 - c0) == (49, 49)  # ± 24 pooled px = ± 48 full px
    assert whole.pooled_response is not None and gated.pooled_response is not None
    np.testing.assert_array_equal(
        gated.pooled_response[r0:r1, c0:c1], whole.pooled_response[r0:r1, c0:c1]
    )
    np.testing.assert_array_equal(
        gated.last_score_map[r0:r1, c0:c1], whole.last_score_map[r0:r1, c0:c1]
    )


def test_a_coasting_track_keeps_its_window_and_a_dropped_one_goes_back_to_whole_frames():
    """While the track coasts (target gone) each frame is still processed in the window
    around its prediction (with the search strip); once it is dropped, every frame is
    searched whole until a new track is measured."""
    settings = DetectorSettings(search_every_frames=4, max_missed_frames=3)
    renderer = SkyRenderer(SkySettings(), seed=2)
    detector = PointDetector(settings)
    coasting_windows, windows_after_drop, frames_after_drop = [], 0, 0
    for k in range(60):
        image = renderer.render(k, [Target(300 + 0.6 * k, 200.0, 2.5, -15.0)] if k < 30 else [])
        dropped_before = detector.counters.tracks_dropped  # (the dropping frame: windowed)
        result = detector.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        if result.detections and result.detections[0].coasting:
            coasting_windows.append(detector.last_window is not None)
        if dropped_before:
            frames_after_drop += 1
            windows_after_drop += detector.last_window is not None
    assert coasting_windows == [True] * settings.max_missed_frames
    assert detector.counters.tracks_dropped == 1
    assert frames_after_drop > 20 and windows_after_drop == 0


def test_a_dropout_inside_the_window_is_bridged_by_the_same_track():
    """Three frames without the target, then it is back where the track predicts it: the
    same track takes it up again, and the dropout costs no whole-frame search."""
    renderer = SkyRenderer(SkySettings(), seed=3)
    detector = PointDetector(DetectorSettings())
    ids, whole_after_confirmation = [], 0
    for k in range(45):
        shown = not 20 <= k < 23
        target = Target(250 + 0.6 * k, 180 - 0.3 * k, 2.5, -15.0)
        result = detector.process(
            renderer.render(k, [target] if shown else []),
            "mono8",
            k / 30.0,
            mask=renderer.sky_mask,
        )
        if result.detections:
            ids.append(result.detections[0].track_id)
            whole_after_confirmation += k > 10 and detector.last_window is None
    assert len(ids) > 35 and len(set(ids)) == 1
    assert detector.counters.tracks_dropped == 0
    assert whole_after_confirmation == 0


def test_the_reference_path_tracks_without_windows():
    """compiled: false with the default search_every_frames: the OpenCV reference processes
    every frame whole (it has no window path) and still tracks."""
    run, detector = _track_run(DetectorSettings(compiled=False), seed=1, frames=30)
    assert detector.counters.window_frames == 0
    assert sum(d is not None for _, d in run[10:]) == 20


def test_no_window_without_a_track():
    """Target-free sky: every frame is processed whole (the false-alarm figures are those
    of the whole-frame detector)."""
    renderer = SkyRenderer(SkySettings(), seed=5)
    detector = PointDetector(DetectorSettings(search_every_frames=4))
    for k in range(20):
        detector.process(renderer.render(k, []), "mono8", k / 30.0, mask=renderer.sky_mask)
    assert detector.counters.window_frames == 0 and detector.counters.tracks_started == 0


@pytest.mark.parametrize("strips", [True, False])
def test_while_tracking_the_rest_of_the_frame_is_searched_every_n_frames(strips):
    """Outside the tracking window every pooled pixel is searched once in each
    search_every_frames frames (its pooled response, noisy sky, changes when it is): with
    strips a quarter of the rows each frame (no frame searched whole), else the whole
    frame one frame in four."""
    renderer = SkyRenderer(SkySettings(), seed=3)
    detector = PointDetector(DetectorSettings(search_every_frames=4, search_strips=strips))
    previous, changed, tracking = None, [], False
    for k in range(40):
        target = Target(300 + 0.5 * k, 200 + 0.3 * k, 2.5, -15.0)
        detector.process(renderer.render(k, [target]), "mono8", k / 30.0, renderer.sky_mask)
        score = detector.pooled_response.copy()
        tracking = tracking or detector.last_window is not None
        if previous is not None and tracking:
            outside = score != previous
            if detector.last_window is not None:  # (None: a whole-frame search)
                r0, r1, c0, c1 = detector.last_window
                outside[max(0, r0 - 4) : r1 + 4, max(0, c0 - 4) : c1 + 4] = False
            changed.append(outside.any(axis=1))  # rows updated outside the window
        previous = score
    assert len(changed) >= 24  # tracked and windowed from early on
    rows = np.array(changed[-24:])  # frames × pooled rows
    sky_rows = rows.any(axis=0)
    assert sky_rows.mean() > 0.5  # most rows hold sky (the renderer's mask removes ground)
    for first in range(0, 24, 4):  # every row of sky updated in each run of 4 frames
        assert np.array_equal(rows[first : first + 4].any(axis=0), sky_rows)
    per_frame = rows.sum(axis=1) / sky_rows.sum()
    if strips:
        assert per_frame.max() < 0.4  # about a quarter of them each frame, never all
    else:
        assert sorted(np.round(per_frame, 1))[-6:] == [1.0] * 6  # whole frames, 1 in 4
        assert np.count_nonzero(per_frame > 0.5) == 6


def test_the_statistics_refresh_is_deferred_to_finish_frame_with_the_same_detections(
    monkeypatch: pytest.MonkeyPatch,
):
    """Past the first frame, ``process`` builds no local statistics: the periodic refresh
    waits for ``finish_frame`` (the node calls it after publishing), or else for the next
    ``process``, which then does it first — the detections are the same either way. The
    target is lost halfway, so both the window and the whole-frame paths are covered."""
    import spherical_vpc_ros.core.detection.detector as detector_module

    built = {"in_process": 0, "in_finish": 0, "unfinished": 0}
    where = {"now": "in_process"}

    class CountedStatistics(LocalStatistics):
        def __init__(self, *args: object, **kwargs: object) -> None:
            built[where["now"]] += 1
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(detector_module, "LocalStatistics", CountedStatistics)
    renderer = SkyRenderer(SkySettings(), seed=4)
    frames = [
        renderer.render(k, [Target(320 + 0.5 * k, 240.0, 2.5, -15.0)] if k < 40 else [])
        for k in range(72)
    ]
    finished, unfinished = PointDetector(DetectorSettings()), PointDetector(DetectorSettings())
    whole_frames = windowed_frames = 0
    for k, image in enumerate(frames):
        where["now"] = "in_process"
        a = finished.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        if k > 0:
            assert built["in_process"] == 1, f"frame {k}: statistics built inside process"
        whole_frames += finished.last_window is None
        windowed_frames += finished.last_window is not None
        where["now"] = "in_finish"
        finished.finish_frame()
        assert not finished.refresh_pending
        where["now"] = "unfinished"
        b = unfinished.process(image, "mono8", k / 30.0, mask=renderer.sky_mask)
        assert [(d.u, d.v, d.score, d.track_id) for d in a.detections] == [
            (d.u, d.v, d.score, d.track_id) for d in b.detections
        ]
        np.testing.assert_array_equal(finished.last_score_map, unfinished.last_score_map)
    assert whole_frames > 20 and windowed_frames > 20
    assert built["in_finish"] == 72 // 4  # every fourth frame's refresh, each done once
    assert built["unfinished"] == 1 + 72 // 4 - 1  # the first; the last still pending
    assert unfinished.refresh_pending

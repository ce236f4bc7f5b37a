"""Evaluate the point detector like a detection system, on seeded synthetic sky sequences.

Per (target size, contrast): detection probability after confirmation, frames to confirm,
localisation error (px RMS) and false alarms per frame; target-free sequences for the
false-alarm rate (per frame and per hour at 30 fps); a system operating characteristic
(SOC) by sweeping the detection threshold; and throughput in frames per second on one core.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import cv2
import numpy as np

from spherical_vpc_ros.core.detection import DetectorSettings, PointDetector
from spherical_vpc_ros.sim.sky import SkyRenderer, SkySettings, Target

HIT_RADIUS_PX = 2.0
FPS = 30.0


@dataclass(frozen=True)
class CellResult:
    """Figures of one (size, contrast) cell."""

    size_px: float
    contrast: float
    peak_snr: float
    detection_probability: float
    frames_to_confirm: float
    localisation_rms_px: float
    false_alarms_per_frame: float


def run_sequence(
    detector: PointDetector,
    renderer: SkyRenderer,
    frames: int,
    seed: int,
    size: float | None,
    contrast: float,
) -> tuple[list[int], list[float], int]:
    """(frames with a hit, hit errors, false alarms) for one sequence."""
    rng = np.random.default_rng(seed + 1000)
    s = renderer.settings
    u, v = rng.uniform(0.2 * s.width, 0.8 * s.width), rng.uniform(0.15 * s.height, 0.6 * s.height)
    du, dv = rng.uniform(-0.8, 0.8, 2)
    hits, errors, false_alarms = [], [], 0
    for k in range(frames):
        target = Target(u + du * k, v + dv * k, size, contrast) if size else None
        image = renderer.render(k, [target] if target else [])
        result = detector.process(image, "mono8", k / FPS, mask=renderer.sky_mask)
        for d in result.detections:
            error = math.hypot(d.u - target.u, d.v - target.v) if target else math.inf
            if error <= HIT_RADIUS_PX:
                hits.append(k)
                errors.append(error)
            elif error > 1.5 * HIT_RADIUS_PX:
                false_alarms += 1
    return hits, errors, false_alarms


def evaluate_cell(
    settings: DetectorSettings,
    size: float,
    contrast: float,
    *,
    sequences: int,
    frames: int,
    sky: SkySettings,
    settle: int = 10,
) -> CellResult:
    """Run ``sequences`` seeded sequences of one cell."""
    hit_frames, all_errors, false_alarms, confirm = 0, [], 0, []
    for seed in range(sequences):
        renderer = SkyRenderer(sky, seed=seed)
        hits, errors, fa = run_sequence(
            PointDetector(settings), renderer, frames, seed, size, contrast
        )
        hit_frames += sum(1 for k in set(hits) if k >= settle)
        all_errors += [e for k, e in zip(hits, errors, strict=True) if k >= settle]
        false_alarms += fa
        confirm.append(hits[0] + 1 if hits else math.inf)
    peak = abs(Target(0, 0, size, contrast).peak_contrast(sky.psf_sigma_px))
    return CellResult(
        size,
        contrast,
        peak / sky.noise_std,
        hit_frames / (sequences * (frames - settle)),
        float(np.median(confirm)),
        math.sqrt(np.mean(np.square(all_errors))) if all_errors else math.nan,
        false_alarms / (sequences * frames),
    )


def false_alarm_rate(
    settings: DetectorSettings, *, sequences: int, frames: int, sky: SkySettings
) -> float:
    """False alarms per frame on target-free sequences."""
    total = 0
    for seed in range(sequences):
        renderer = SkyRenderer(sky, seed=100 + seed)
        _, _, fa = run_sequence(PointDetector(settings), renderer, frames, seed, None, 0.0)
        total += fa
    return total / (sequences * frames)


def soc_curve(
    settings: DetectorSettings,
    thresholds: list[float],
    *,
    size: float,
    contrast: float,
    sequences: int,
    frames: int,
    sky: SkySettings,
) -> list[tuple[float, float, float]]:
    """(threshold, detection probability, false alarms per frame) for each threshold."""
    out = []
    for threshold in thresholds:
        s = replace(settings, detection_threshold=threshold)
        cell = evaluate_cell(s, size, contrast, sequences=sequences, frames=frames, sky=sky)
        fa = false_alarm_rate(s, sequences=sequences, frames=frames, sky=sky)
        out.append((threshold, cell.detection_probability, fa + cell.false_alarms_per_frame))
    return out


@contextmanager
def _one_opencv_thread() -> Iterator[None]:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)


def _timing_frames(width: int, height: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Eight rendered frames with a moving target, and the renderer's sky mask."""
    renderer = SkyRenderer(replace(SkySettings(), width=width, height=height), seed=0)
    images = [
        renderer.render(k, [Target(width / 3 + k, height / 3, 2.5, -15.0)]) for k in range(8)
    ]
    return images, renderer.sky_mask


def throughput_fps(
    settings: DetectorSettings,
    width: int,
    height: int,
    *,
    frames: int = 150,
) -> float:
    """Frames per second of the full detector (mono8) on one core, frames back to back."""
    with _one_opencv_thread():
        images, mask = _timing_frames(width, height)
        detector = PointDetector(settings)
        for k in range(5):
            detector.process(images[k % 8], "mono8", k / FPS, mask=mask)
        start = time.perf_counter()
        for k in range(frames):
            detector.process(images[k % 8], "mono8", (k + 5) / FPS, mask=mask)
        return frames / (time.perf_counter() - start)


def paced_frame_ms(
    settings: DetectorSettings,
    width: int,
    height: int,
    *,
    period_s: float = 1.0 / 30.0,
    frames: int = 90,
) -> tuple[float, float]:
    """Median and p95 processing time (ms, one core) when frames arrive every ``period_s``.

    Back-to-back frames (``throughput_fps``) keep the detector's ~10 MB working set in the
    caches; at a real camera rate the core idles between frames and each frame starts cold,
    which on a shared virtual machine can cost more than the computation itself.
    """
    with _one_opencv_thread():
        images, mask = _timing_frames(width, height)
        detector = PointDetector(settings)
        times = []
        for k in range(frames + 5):
            time.sleep(period_s)  # an idle core, as between camera frames
            result = detector.process(images[k % 8], "mono8", k / FPS, mask=mask)
            times.append(result.processing_time_s * 1e3)
            detector.finish_frame()  # as the node does, once the detection is out
        return float(np.median(times[5:])), float(np.percentile(times[5:], 95))

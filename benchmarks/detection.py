"""Detection benchmark: Pd / frames to confirm / localisation / false alarms, SOC, fps.

Run: ``.venv/bin/python benchmarks/detection.py [--quick] [--out runs/detection]``.
Writes ``soc.png`` (detection probability vs false alarms per frame) and prints the tables;
the last line is ``fps_640x480=<f> fps_1280x720=<f> fps_1920x1080=<f>`` (one core, mono8,
default settings: a tracked target, windowed between whole-frame searches).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from spherical_vpc_ros.core.detection import DetectorSettings
from spherical_vpc_ros.sim.detection_eval import (
    FPS,
    evaluate_cell,
    false_alarm_rate,
    paced_frame_ms,
    soc_curve,
    throughput_fps,
)
from spherical_vpc_ros.sim.sky import SkySettings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer sequences (CI smoke run)")
    parser.add_argument("--out", type=Path, default=Path("runs/detection"))
    args = parser.parse_args()
    sequences, frames = (2, 30) if args.quick else (6, 45)
    settings, sky = DetectorSettings(), SkySettings()
    print(
        f"sky: {sky.width}×{sky.height}, noise σ = {sky.noise_std} gray levels, clouds "
        f"{sky.cloud_amplitude} gray levels at {sky.cloud_scale_px} px, horizon at "
        f"{sky.horizon_fraction}; {sequences} sequences × {frames} frames per cell"
    )
    print(
        "| size (px) | contrast | peak SNR | Pd | frames to confirm | loc. RMS (px) | FA/frame |"
    )
    print("|---|---|---|---|---|---|---|")
    for size in (1.5, 2.0, 3.0, 4.0):
        for contrast in (-6.0, -8.0, -10.0, -15.0, -20.0):
            c = evaluate_cell(
                settings, size, contrast, sequences=sequences, frames=frames, sky=sky
            )
            print(
                f"| {size:.1f} | {contrast:.0f} | {c.peak_snr:.1f} | "
                f"{c.detection_probability:.2f} | {c.frames_to_confirm:.0f} | "
                f"{c.localisation_rms_px:.2f} | {c.false_alarms_per_frame:.3f} |"
            )
    n_frames = sequences * 2 * frames
    fa = false_alarm_rate(settings, sequences=sequences, frames=2 * frames, sky=sky)
    # With zero counts, quote the 95 % upper bound (rule of three), not "0 per hour".
    bound = max(fa, 3.0 / n_frames)
    label = "95 % upper bound " if fa == 0 else ""
    print(
        f"target-free: {fa:.4f} false alarms per frame over {n_frames} frames ({label}"
        f"{bound:.4f}/frame = {bound * FPS * 3600:.0f} per hour at {FPS:.0f} fps)"
    )
    # The threshold must exceed snr_clip − β (4.0 by default): one frame of clutter never confirms.
    thresholds = [4.1, 4.5, 5.5, 7.0, 9.0, 12.0]
    args.out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    for contrast in (-8.0, -10.0, -15.0):
        curve = soc_curve(
            settings,
            thresholds,
            size=2.5,
            contrast=contrast,
            sequences=sequences,
            frames=frames,
            sky=sky,
        )
        print(
            f"SOC, 2.5 px, contrast {contrast:.0f}: "
            + ", ".join(f"τ={t:g}: Pd={pd:.2f} FA={f:.3f}" for t, pd, f in curve)
        )
        ax.plot(
            [max(f, 1e-4) for _, _, f in curve],
            [pd for _, pd, _ in curve],
            "o-",
            label=f"contrast {contrast:.0f}",
        )
    ax.set(
        xscale="log",
        xlabel="false alarms per frame",
        ylabel="detection probability",
        title="system operating characteristic (2.5 px target)",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "soc.png", dpi=90)
    print(f"SOC curve: {args.out / 'soc.png'}")
    # Default settings: while the target is tracked, three frames in four are processed in
    # a window around it (search_every_frames = 4). "whole" searches every frame entirely
    # (what the detector costs while nothing is tracked, e.g. before acquisition).
    whole = replace(settings, search_every_frames=1)
    fps = {
        f"{w}x{h}": throughput_fps(settings, w, h)
        for w, h in ((640, 480), (1280, 720), (1920, 1080))
    }
    for name, value in fps.items():
        print(f"throughput {name}: {value:.0f} fps on one core ({1e3 / value:.2f} ms/frame)")
    for w, h in ((640, 480), (1280, 720), (1920, 1080)):
        value = throughput_fps(whole, w, h)
        print(
            f"throughput {w}x{h}, whole frame every frame: {value:.0f} fps ({1e3 / value:.2f} ms)"
        )
    for label, chosen in (("", settings), (", whole frame every frame", whole)):
        for w, h in ((640, 480), (1280, 720)):
            median, p95 = paced_frame_ms(chosen, w, h)
            print(
                f"paced at 30 fps {w}x{h}{label}: median {median:.2f} ms, p95 {p95:.2f} ms "
                "per frame (cold caches after each idle gap; this is what the ROS graph sees)"
            )
    print(" ".join(f"fps_{name}={value:.1f}" for name, value in fps.items()))


if __name__ == "__main__":
    main()

"""The point detector: CMO (spatial) → HMM filter bank (temporal) → peak → track.

``PointDetector.process(image, encoding, time_s, mask=None)`` returns a :class:`FrameResult`
with zero or more ranked :class:`Detection` s (sub-pixel centroid, score, single-frame SNR,
track id and age, coasting flag) and the processing time. Bad input is a counted rejection
(``FrameResult.rejected`` says why), never an exception; a change of image size resets the
temporal state and is counted.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from spherical_vpc_ros.core.detection.image import ImageInputError, to_gray_u8
from spherical_vpc_ros.core.detection.kernels import load_compiled, snr_at
from spherical_vpc_ros.core.detection.spatial import (
    LocalStatistics,
    Polarity,
    Workspace,
    cmo,
    line_kernels,
    max_pool2,
    subpixel_centroid,
)
from spherical_vpc_ros.core.detection.temporal import HmmFilterBank, Region
from spherical_vpc_ros.core.errors import ConfigError

#: Velocity branches (pooled px / frame, each ± 1 by the 3×3 neighbourhood): stationary
#: covers |v| ≤ 2 full px per frame in any direction, the two horizontal branches up to 6 px
#: per frame sideways, where crossing traffic and yaw move a target fastest. Add (0, ±2) for
#: fast vertical motion (each branch costs ~10 % of the frame time at 1280×720).
DEFAULT_VELOCITIES = ((0, 0), (2, 0), (-2, 0))


@dataclass(frozen=True)
class DetectorSettings:
    """Detector parameters (pixels are full-resolution unless said otherwise)."""

    structuring_length: int = 5  # CMO line length; targets narrower than this respond
    # Aircraft against sky are darker than the sky in nearly all see-and-avoid imagery;
    # "both" (adds bright-on-dark) costs about 18 % more frame time at 1280×720.
    polarity: Polarity = "dark"
    presmooth: bool = True  # 3×3 binomial pre-filter matched to the optics' PSF
    noise_window: int = 32  # local-contrast window (pooled px)
    noise_floor: float = 1.0  # gray levels: flat sky does not divide by ~0
    statistics_every_frames: int = 4  # refresh the local mean/std this often
    snr_clip: float = 6.0  # single-frame evidence cap
    forgetting: float = 0.85  # α of the HMM recursion
    evidence_bias: float = 2.0  # β: SNR that counts as no evidence (noise drifts to 0)
    velocities: tuple[tuple[int, int], ...] = DEFAULT_VELOCITIES  # pooled px / frame
    detection_threshold: float = 4.5  # on the HMM score; > clip − β rejects 1-frame clutter
    max_candidates: int = 1
    min_separation_px: int = 16  # between ranked candidates
    gate_px: float = 12.0  # association gate of the track
    max_missed_frames: int = 5  # a confirmed track coasts this many frames, then drops
    mono16_shift: int = 8
    # Cost that follows what there is to look at: while one track is held (measured or
    # coasting), each frame is processed in a window of ± ``track_window_px`` around the predicted
    # track (the HMM keeps full rate there), and the rest of the frame is searched once
    # every ``search_every_frames`` frames: one horizontal strip of 1/search_every_frames of
    # it per frame (``search_strips``, so that no frame costs a whole search), or the whole
    # frame every search_every_frames-th frame. 1 = the whole frame every frame.
    search_every_frames: int = 4
    search_strips: bool = True
    track_window_px: int = 48
    compiled: bool = True  # fused numba SNR + HMM kernel (False: the OpenCV reference)

    def __post_init__(self) -> None:
        checks = [
            (
                self.structuring_length >= 3 and self.structuring_length % 2 == 1,
                "structuring_length",
                "odd ≥ 3",
            ),
            (self.polarity in ("both", "dark", "bright"), "polarity", "both|dark|bright"),
            (self.noise_window >= 4, "noise_window", "≥ 4"),
            (self.noise_floor > 0, "noise_floor", "> 0"),
            (self.statistics_every_frames >= 1, "statistics_every_frames", "≥ 1"),
            (self.snr_clip > 0, "snr_clip", "> 0"),
            (0 <= self.forgetting < 1, "forgetting", "[0, 1)"),
            (0 <= self.evidence_bias < self.snr_clip, "evidence_bias", "[0, snr_clip)"),
            (len(self.velocities) >= 1, "velocities", "at least one branch"),
            (
                self.detection_threshold > self.snr_clip - self.evidence_bias,
                "detection_threshold",
                "> snr_clip − evidence_bias (so one frame of clutter is never confirmed)",
            ),
            (self.max_candidates >= 1, "max_candidates", "≥ 1"),
            (self.gate_px > 0, "gate_px", "> 0"),
            (self.max_missed_frames >= 0, "max_missed_frames", "≥ 0"),
            (0 <= self.mono16_shift <= 8, "mono16_shift", "0…8"),
            (self.search_every_frames >= 1, "search_every_frames", "≥ 1"),
            (
                self.track_window_px >= self.gate_px + 2 * self.structuring_length,
                "track_window_px",
                "≥ gate_px + 2 · structuring_length (the gate and the CMO fit inside)",
            ),
        ]
        for ok, name, allowed in checks:
            if not ok:
                raise ConfigError(f"detector.{name} = {getattr(self, name)!r}: allowed {allowed}")

    @property
    def single_frame_rejected(self) -> bool:
        """True when one frame of clutter can never reach the threshold."""
        return self.detection_threshold > self.snr_clip - self.evidence_bias

    def frames_to_confirm(self, snr: float) -> float:
        """Frames a steady target of single-frame SNR ``snr`` needs to be confirmed."""
        z = min(snr, self.snr_clip) - self.evidence_bias
        if z <= 0:
            return math.inf
        limit = z / (1 - self.forgetting)
        if limit < self.detection_threshold:
            return math.inf
        if self.forgetting == 0:
            return 1.0
        return math.ceil(
            math.log(1 - self.detection_threshold * (1 - self.forgetting) / z)
            / math.log(self.forgetting)
        )


@dataclass(frozen=True)
class Detection:
    """A point feature in pixel coordinates (OpenCV: centre of the top-left pixel is 0, 0)."""

    u: float
    v: float
    score: float  # HMM score
    snr: float  # single-frame SNR at the peak
    track_id: int
    track_age: int  # frames since the track was created
    coasting: bool  # True while held through a dropout (position predicted)
    time_s: float


@dataclass(frozen=True)
class FrameResult:
    """What one frame produced."""

    time_s: float
    detections: tuple[Detection, ...]
    processing_time_s: float
    rejected: str | None = None


@dataclass
class DetectorCounters:
    """Counts for diagnostics."""

    frames: int = 0
    rejected: int = 0
    size_changes: int = 0
    tracks_started: int = 0
    tracks_dropped: int = 0
    window_frames: int = 0  # frames processed in the tracking window only
    reasons: dict[str, int] = field(default_factory=dict)


@dataclass
class _Track:
    track_id: int
    u: float
    v: float
    du: float = 0.0
    dv: float = 0.0
    age: int = 0
    missed: int = 0
    score: float = 0.0
    snr: float = 0.0


class PointDetector:
    """Detects and tracks one (or a few) small targets."""

    def __init__(self, settings: DetectorSettings | None = None) -> None:
        self.settings = settings or DetectorSettings()
        self._kernels = line_kernels(self.settings.structuring_length)
        self._bank = HmmFilterBank(
            self.settings.velocities, self.settings.forgetting, self.settings.evidence_bias
        )
        self._shape: tuple[int, int] | None = None
        self._statistics: LocalStatistics | None = None
        #: A refresh of the statistics from the last frame's pooled map, not yet done
        #: (:meth:`finish_frame`).
        self._refresh_pending = False
        self._mask_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._workspace: Workspace | None = None
        self._crop_workspaces: dict[tuple[int, int], Workspace] = {}
        load_compiled()  # snr_at is used on both paths
        self._track: _Track | None = None
        self._next_id = 1
        self.counters = DetectorCounters()
        self.last_score_map: np.ndarray | None = None
        #: The pooled window (row0, row1, col0, col1) of the last frame, None if whole.
        self.last_window: Region | None = None

    @property
    def pooled_response(self) -> np.ndarray | None:
        """The pooled CMO response of the last frame (after the mask); after a window frame
        only its ``last_window`` is of that frame."""
        return None if self._workspace is None else self._workspace.pooled

    def reset(self) -> None:
        """Forget the temporal evidence and the track."""
        self._bank.reset()
        self._track = None
        self._statistics = None
        self._refresh_pending = False

    @property
    def refresh_pending(self) -> bool:
        """Is a refresh of the local statistics waiting for :meth:`finish_frame`?"""
        return self._refresh_pending

    def finish_frame(self) -> None:
        """The last frame's deferred work, if not done yet: the periodic refresh of the
        local statistics (every ``statistics_every_frames`` frames, ≈ 0.9 ms at 1280×720
        paced) from the pooled map as that frame left it, used from the next frame on.
        A node calls it after publishing the frame's detection, off the image-to-command
        path; otherwise the next :meth:`process` does it first, with the same result."""
        if self._refresh_pending:
            self._refresh_pending = False
            self._refresh_statistics()

    def _reject(self, time_s: float, reason: str, start: float) -> FrameResult:
        self.counters.rejected += 1
        key = reason.split(":")[0][:40]
        self.counters.reasons[key] = self.counters.reasons.get(key, 0) + 1
        return FrameResult(time_s, (), time.perf_counter() - start, reason)

    def process(
        self, image: np.ndarray, encoding: str, time_s: float, mask: np.ndarray | None = None
    ) -> FrameResult:
        """Detect in one frame stamped ``time_s`` (s); ``mask`` (nonzero = sky) is optional."""
        self.finish_frame()
        start = time.perf_counter()
        self.counters.frames += 1
        s = self.settings
        if not math.isfinite(time_s):
            return self._reject(time_s, "non-finite stamp", start)
        try:
            gray = to_gray_u8(image, encoding, mono16_shift=s.mono16_shift)
        except ImageInputError as error:
            return self._reject(time_s, str(error), start)
        if mask is not None and mask.shape[:2] != gray.shape:
            return self._reject(time_s, f"mask shape {mask.shape} ≠ image {gray.shape}", start)
        if gray.shape[0] < 8 or gray.shape[1] < 8:
            return self._reject(time_s, f"image too small: {gray.shape}", start)
        if self._shape is not None and gray.shape != self._shape:
            self.counters.size_changes += 1
            self.reset()
        self._shape = gray.shape
        if self._workspace is None or self._workspace.shape != gray.shape:
            self._workspace = Workspace(gray.shape)
        window = self.last_window = self._tracking_window(gray.shape)
        if window is None:
            regions = None
            response = self._spatial_full(gray, mask)
        else:
            strip = self._search_strip(gray.shape)
            regions = [window] if strip is None else [window, strip]
            for region in regions:
                response = self._spatial_window(gray, mask, region)
            self.counters.window_frames += 1
            if strip is not None and self.counters.frames % s.statistics_every_frames == 0:
                # (from the strips of the last frames: no frame is searched whole)
                self._refresh_pending = True
        score = self._temporal(regions)
        searched: list[Region | None] = list(regions) if regions else [None]  # None: whole
        peaks = [p for region in searched for p in self._peaks(score, region)]
        # A peak counts as a measurement only with evidence in this very frame (single-frame
        # SNR above β); otherwise it is the HMM's memory of a target that has gone (a
        # dropout): the track coasts on its velocity instead of following a decaying peak.
        measured = [
            m
            for m in (self._refine(response, score, x, y) for x, y in peaks)
            if m[3] >= s.evidence_bias
        ]
        detections = self._update_track(measured, time_s)
        return FrameResult(time_s, detections, time.perf_counter() - start)

    def _tracking_window(self, shape: tuple[int, int]) -> Region | None:
        """The pooled window (row0, row1, col0, col1) to process this frame, or None for
        the whole frame: no track (or one just begun), a search frame, or no statistics.

        A coasting track keeps its window, around its prediction: a missed frame (a
        dropout, 20 % of frames in a poor sky) then costs no whole-frame search, which set
        the latency's p95. Re-acquiring a target that jumped out of the window (≥ 48 px in
        a frame) takes 1–3 frames longer (the strips' HMM runs at a quarter rate until the
        track drops): measured in docs/testing.md."""
        s, track = self.settings, self._track
        if (
            s.search_every_frames == 1
            or not s.compiled  # the reference path processes whole frames only
            or s.max_candidates > 1  # candidates elsewhere are wanted every frame
            or track is None
            or track.age < 1
            or self._statistics is None
            or (not s.search_strips and self.counters.frames % s.search_every_frames == 0)
        ):
            return None
        pooled_h, pooled_w = shape[0] // 2, shape[1] // 2
        # Pooled pixel x covers full pixels 2x − 1 … 2x, so full u is pooled ⌊(u + 1)/2⌋.
        cx = math.floor((track.u + track.du + 1.0) / 2.0)
        cy = math.floor((track.v + track.dv + 1.0) / 2.0)
        half = (s.track_window_px + 1) // 2
        row0, row1 = max(0, cy - half), min(pooled_h, cy + half + 1)
        col0, col1 = max(0, cx - half), min(pooled_w, cx + half + 1)
        if row1 - row0 < 2 or col1 - col0 < 2:  # predicted off the image: search it all
            return None
        return row0, row1, col0, col1

    def _search_strip(self, shape: tuple[int, int]) -> Region | None:
        """With ``search_strips``: this frame's strip of the search, full-width pooled rows
        (row0, row1, 0, width); the strips of ``search_every_frames`` frames tile the frame."""
        s = self.settings
        if not s.search_strips:
            return None
        pooled_h, pooled_w = shape[0] // 2, shape[1] // 2
        n, k = s.search_every_frames, self.counters.frames % s.search_every_frames
        return k * pooled_h // n, (k + 1) * pooled_h // n, 0, pooled_w

    def _refresh_statistics(self) -> None:
        ws = self._workspace
        assert ws is not None and ws.pooled is not None
        s = self.settings
        self._statistics = LocalStatistics(ws.pooled, s.noise_window, s.noise_floor)

    def _spatial_full(self, gray: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        """Stage 1 over the whole frame: the CMO response (full res, returned) and the
        pooled map (``workspace.pooled``)."""
        s, ws = self.settings, self._workspace
        assert ws is not None
        if s.presmooth:  # [1 2 1]/4 binomial ≈ Gaussian σ 0.85 px, matched to the PSF
            gray = cv2.GaussianBlur(gray, (3, 3), 0, dst=ws.smoothed)
        response = cmo(gray, self._kernels, s.polarity, ws)
        pooled = max_pool2(response)
        if mask is not None:  # at pooled resolution: a cell counts only if all of it is sky
            cv2.bitwise_and(pooled, self._pooled_mask(mask), dst=pooled)
        ws.pooled = pooled
        if self._statistics is None or self._statistics.shape != pooled.shape:
            self._refresh_statistics()  # this frame needs them
        elif self.counters.frames % s.statistics_every_frames == 0:
            self._refresh_pending = True  # for the next frames (finish_frame)
        return response

    def _spatial_window(
        self, gray: np.ndarray, mask: np.ndarray | None, window: Region
    ) -> np.ndarray:
        """Stage 1 in the tracking window only: the CMO of a crop with a margin wide enough
        that the response inside equals the whole frame's, written into the full-size
        response and pooled maps (elsewhere they keep the last full frame's values)."""
        s, ws = self.settings, self._workspace
        assert ws is not None and ws.pooled is not None
        row0, row1, col0, col1 = window
        height, width = gray.shape
        # Full-res response rows needed: pooled rows row0 … row1 − 1 cover 2·row0 − 1 …
        # 2·row1 − 2; one more pooled row on each side is computed and dropped so that
        # the 2×2 pooling of the crop sees the same pixels as the whole frame's.
        r0, r1 = max(0, 2 * row0 - 2), min(height, 2 * row1)
        c0, c1 = max(0, 2 * col0 - 2), min(width, 2 * col1)
        # Reach of the blur (1 px) and of close = dilate + erode (2 · L//2 px), and one spare.
        margin = 2 * (s.structuring_length // 2) + 2
        g0, g1 = max(0, r0 - margin), min(height, r1 + margin)
        h0, h1 = max(0, c0 - margin), min(width, c1 + margin)
        crop = gray[g0:g1, h0:h1]
        crop_ws = self._crop_workspace(crop.shape)
        if s.presmooth:
            crop = cv2.GaussianBlur(crop, (3, 3), 0, dst=crop_ws.smoothed)
        crop_response = cmo(crop, self._kernels, s.polarity, crop_ws)
        # Keep the crop's response away from its own borders (where it differs).
        v0, v1 = (g0 + margin if g0 > 0 else 0), (g1 - margin if g1 < height else height)
        u0, u1 = (h0 + margin if h0 > 0 else 0), (h1 - margin if h1 < width else width)
        response = ws.horizontal
        response[v0:v1, u0:u1] = crop_response[v0 - g0 : v1 - g0, u0 - h0 : u1 - h0]
        sub = max_pool2(response[r0:r1, c0:c1])
        skip_row, skip_col = row0 - r0 // 2, col0 - c0 // 2
        pooled_sub = sub[skip_row : skip_row + row1 - row0, skip_col : skip_col + col1 - col0]
        if mask is not None:
            pooled_sub = cv2.bitwise_and(pooled_sub, self._pooled_mask(mask)[row0:row1, col0:col1])
        ws.pooled[row0:row1, col0:col1] = pooled_sub
        return response

    def _crop_workspace(self, shape: tuple[int, int]) -> Workspace:
        cached = self._crop_workspaces.get(shape)
        if cached is None:
            cached = self._crop_workspaces[shape] = Workspace(shape)
        return cached

    def _temporal(self, regions: list[Region] | None) -> np.ndarray:
        """Stage 2: SNR and the HMM bank (in ``regions`` only, if given)."""
        s, ws, stats = self.settings, self._workspace, self._statistics
        assert ws is not None and ws.pooled is not None and stats is not None
        if s.compiled:
            score = self._bank.update_compiled(
                ws.pooled, stats.mean, stats.inverse_std, s.snr_clip, windows=regions
            )
        else:  # (never windowed: _tracking_window)
            score = self._bank.update(stats.snr(ws.pooled, s.snr_clip))
        self.last_score_map = score
        return score

    # ------------------------------------------------------------------ internals
    def _pooled_mask(self, mask: np.ndarray) -> np.ndarray:
        """0/255 mask at pooled resolution, cached while the caller passes the same mask."""
        cached = self._mask_cache
        if cached is None or cached[0] is not mask:
            sky = np.where(mask != 0, 255, 0).astype(np.uint8)
            h, w = sky.shape[0] // 2 * 2, sky.shape[1] // 2 * 2
            pooled = np.ascontiguousarray(
                cv2.erode(sky[:h, :w], np.ones((2, 2), np.uint8))[::2, ::2]
            )
            self._mask_cache = cached = (mask, pooled)
        return cached[1]

    def _peaks(self, score: np.ndarray, window: Region | None) -> list[tuple[int, int]]:
        """Peaks of the score above the threshold, searched in ``window`` if given."""
        s = self.settings
        row0, row1, col0, col1 = window or (0, score.shape[0], 0, score.shape[1])
        _, best, _, location = cv2.minMaxLoc(score[row0:row1, col0:col1])
        if best < s.detection_threshold:
            return []
        if s.max_candidates == 1:
            return [(int(location[0]) + col0, int(location[1]) + row0)]
        radius = max(1, s.min_separation_px // 4)
        local_max = cv2.dilate(score, np.ones((2 * radius + 1, 2 * radius + 1), np.uint8))
        ys, xs = np.nonzero((score >= local_max) & (score >= s.detection_threshold))
        order = np.argsort(-score[ys, xs])[: s.max_candidates]
        return [(int(xs[i]), int(ys[i])) for i in order]

    def _refine(
        self, response: np.ndarray, score: np.ndarray, x: int, y: int
    ) -> tuple[float, float, float, float]:
        """Full-resolution sub-pixel centroid around a pooled peak, its score and SNR."""
        s, ws, stats = self.settings, self._workspace, self._statistics
        assert ws is not None and ws.pooled is not None and stats is not None
        # Pooled pixel (x, y) is the 2×2 dilation (anchor 1, 1) sampled at (2x, 2y): it covers
        # full pixels 2x − 1 … 2x.
        u, v = subpixel_centroid(response, 2 * x, 2 * y, s.structuring_length // 2 + 1)
        snr = snr_at(ws.pooled, stats.mean, stats.inverse_std, s.snr_clip, y, x)
        return u, v, float(score[y, x]), float(snr)

    def _update_track(
        self,
        measured: list[tuple[float, float, float, float]],
        time_s: float,
    ) -> tuple[Detection, ...]:
        s = self.settings
        track = self._track
        out: list[Detection] = []
        primary = None
        if track is not None:
            pu, pv = track.u + track.du, track.v + track.dv
            gated = [m for m in measured if math.hypot(m[0] - pu, m[1] - pv) <= s.gate_px]
            primary = min(gated, key=lambda m: math.hypot(m[0] - pu, m[1] - pv), default=None)
            if primary is not None:
                track.du = 0.5 * track.du + 0.5 * (primary[0] - track.u)
                track.dv = 0.5 * track.dv + 0.5 * (primary[1] - track.v)
                track.u, track.v, track.score, track.snr = primary
                track.age += 1
                track.missed = 0
            else:
                track.missed += 1
                track.age += 1
                if track.missed > s.max_missed_frames:
                    self.counters.tracks_dropped += 1
                    self._track = track = None
                else:
                    track.u, track.v = pu, pv
        if track is None and measured:
            primary = measured[0]
            track = self._track = _Track(
                self._next_id, primary[0], primary[1], score=primary[2], snr=primary[3]
            )
            self._next_id += 1
            self.counters.tracks_started += 1
        if track is not None:
            out.append(
                Detection(
                    track.u,
                    track.v,
                    track.score,
                    track.snr,
                    track.track_id,
                    track.age,
                    track.missed > 0,
                    time_s,
                )
            )
        for m in measured:
            if m is not primary and len(out) < s.max_candidates:
                out.append(Detection(m[0], m[1], m[2], m[3], 0, 0, False, time_s))
        return tuple(out)

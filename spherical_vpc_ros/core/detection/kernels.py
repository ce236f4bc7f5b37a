"""Compiled (numba) form of the detector's temporal stage: SNR, evidence and every HMM
branch in one sweep over the pooled map.

The reference is the OpenCV/NumPy path of :mod:`.spatial` (``LocalStatistics.snr``) and
:mod:`.temporal` (``HmmFilterBank.update``): per branch a shifted 3×3 dilation, a scaled
add, a clamp and a running max, each a full pass over a float32 map, plus two passes for
the SNR. Here each pooled pixel is read once and the branch maps once per frame, which
is what keeps the working set in cache when frames arrive at camera pace. The tests hold
the two paths equal to float32 rounding.

Border semantics follow the reference exactly: branch (dx, dy) maps source pixel x − v to
x, and its 3×3 neighbourhood only sees source pixels inside the shifted source rectangle
(clamping an index onto that rectangle repeats a neighbour already in the max, so it
changes nothing); destination pixels whose source centre falls outside get no memory.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit


@njit(cache=True)
def snr_at(
    pooled: np.ndarray, mean: np.ndarray, inverse_std: np.ndarray, clip: float, y: int, x: int
) -> np.float32:
    """Single-frame SNR of one pooled pixel (``LocalStatistics.snr`` at (y, x))."""
    z = (np.float32(pooled[y, x]) - mean[y, x]) * inverse_std[y, x]
    return min(z, np.float32(clip))


@njit(cache=True, fastmath=True)
def _edge_pixel(
    r0: np.ndarray,
    r1: np.ndarray,
    r2: np.ndarray,
    evidence: np.float32,
    alpha: np.float32,
    s: int,
    x_lo: int,
    x_hi: int,
) -> np.float32:
    """A column near the source rectangle's edge: neighbours clamped onto it, or no memory
    when the source centre ``s`` itself is outside."""
    if s < x_lo or s >= x_hi:
        return evidence if evidence > 0 else np.float32(0.0)
    left, right = max(s - 1, x_lo), min(s + 1, x_hi - 1)
    m = max(max(r0[left], r0[s]), r0[right])
    m = max(m, max(max(r1[left], r1[s]), r1[right]))
    m = max(m, max(max(r2[left], r2[s]), r2[right]))
    t = evidence + alpha * m
    return t if t > 0 else np.float32(0.0)


@njit(cache=True, fastmath=True)
def hmm_update(
    pooled: np.ndarray,
    mean: np.ndarray,
    inverse_std: np.ndarray,
    clip: float,
    bias: float,
    forgetting: float,
    velocities: np.ndarray,
    previous: np.ndarray,
    current: np.ndarray,
    score: np.ndarray,
    evidence: np.ndarray,
    rows: tuple[int, int],
    columns: tuple[int, int],
) -> None:
    """T_b ← max(0, z − β + α · max₃ₓ₃ T_b(· − v_b)) for every branch, S ← max_b T_b.

    ``pooled`` (uint8), ``mean`` and ``inverse_std`` (float32) are (h, w); ``previous`` and
    ``current`` (float32) are (B, h, w) and ``velocities`` (int) (B, 2) as (dx, dy); only
    the rectangle ``rows`` × ``columns`` (half-open) is written (the whole map for a full
    frame, a window around a track otherwise). ``evidence`` is a float32 row buffer ≥ w.
    """
    n_branches, h, w = previous.shape
    clip32, bias32, alpha = np.float32(clip), np.float32(bias), np.float32(forgetting)
    zero = np.float32(0.0)
    x_start, x_stop = columns
    width = x_stop - x_start
    for y in range(rows[0], rows[1]):
        # Loops run over views from x_start with a non-negative counter: no wraparound
        # checks, so LLVM vectorises them.
        p_row, m_row = pooled[y, x_start:x_stop], mean[y, x_start:x_stop]
        k_row, e_row = inverse_std[y, x_start:x_stop], evidence[x_start:x_stop]
        for i in range(width):
            z = (np.float32(p_row[i]) - m_row[i]) * k_row[i]
            e_row[i] = (z if z < clip32 else clip32) - bias32
        score_row = score[y, x_start:x_stop]
        for b in range(n_branches):
            dx, dy = velocities[b, 0], velocities[b, 1]
            # Source rectangle of this branch (reference: ``temporal._shifted_views``).
            y_lo, y_hi = max(0, -dy), min(h, h - dy)
            x_lo, x_hi = max(0, -dx), min(w, w - dx)
            source_y = y - dy
            out = current[b, y]
            if source_y < y_lo or source_y >= y_hi:  # uncovered border row: no memory
                o_row = out[x_start:x_stop]
                for i in range(width):
                    t = e_row[i]
                    o_row[i] = t if t > zero else zero
            else:
                prev = previous[b]
                r0 = prev[max(source_y - 1, y_lo)]
                r1 = prev[source_y]
                r2 = prev[min(source_y + 1, y_hi - 1)]
                # Interior columns: all three source columns inside the rectangle; the few
                # edge columns take the clamped path.
                inner_start = min(max(x_start, x_lo + dx + 1), x_stop)
                inner_stop = max(min(x_stop, x_hi + dx - 1), inner_start)
                for x in range(x_start, inner_start):
                    out[x] = _edge_pixel(r0, r1, r2, evidence[x], alpha, x - dx, x_lo, x_hi)
                # Views from the first interior source column so that every index is a
                # non-negative loop counter (no wraparound checks: the loop vectorises).
                first = inner_start - dx - 1
                a, c, d = r0[first:], r1[first:], r2[first:]
                e, o = evidence[inner_start:], out[inner_start:]
                for i in range(inner_stop - inner_start):
                    m = max(max(a[i], a[i + 1]), a[i + 2])
                    m = max(m, max(max(c[i], c[i + 1]), c[i + 2]))
                    m = max(m, max(max(d[i], d[i + 1]), d[i + 2]))
                    t = e[i] + alpha * m
                    o[i] = t if t > zero else zero
                for x in range(inner_stop, x_stop):
                    out[x] = _edge_pixel(r0, r1, r2, evidence[x], alpha, x - dx, x_lo, x_hi)
            o_row = out[x_start:x_stop]
            if b == 0:
                score_row[:] = o_row
            else:
                for i in range(width):
                    v = o_row[i]
                    score_row[i] = v if v > score_row[i] else score_row[i]


@functools.cache
def load_compiled() -> None:
    """Compile or load the kernels now, once per process (from the cache next to this
    module in ≈ 0.1 s, seconds cold), not inside the first frame."""
    maps = np.zeros((1, 4, 4), np.float32)
    stats = np.ones((4, 4), np.float32)
    pooled = np.zeros((4, 4), np.uint8)
    velocities = np.zeros((1, 2), np.int64)
    hmm_update(
        pooled,
        stats,
        stats,
        6.0,
        2.0,
        0.85,
        velocities,
        maps,
        maps.copy(),
        stats.copy(),
        np.zeros(4, np.float32),
        (0, 4),
        (0, 4),
    )
    snr_at(pooled, stats, stats, 6.0, 0, 0)

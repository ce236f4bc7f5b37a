"""Stage 2, temporal: a bank of max-product HMM filters over small image velocities.

Each branch b models a target moving by v_b pooled pixels per frame, give or take one pixel
(the 3×3 neighbourhood). In the log domain the max-product (Viterbi) HMM recursion with
exponential forgetting α is

    T_b,k(x) = max(0, z_k(x) − β + α · max_{|x' − (x − v_b)| ≤ 1} T_b,k−1(x')),

with z_k the clipped single-frame SNR and β a bias: z − β is, up to scale, the
log-likelihood ratio of "target of SNR ≈ 2β" against "noise", negative for typical noise,
so noise does not accumulate along its best paths (clamping at 0 makes it a CUSUM per
path). The score is S_k = max_b T_b,k. One frame of clutter adds at most (clip − β): a
threshold above that rejects single-frame clutter by construction, and a steady target of
SNR z is confirmed after n frames with (z − β)(1 − αⁿ)/(1 − α) ≥ threshold. Sum-product
HMM filters (QUT) behave alike; max-product costs one dilation per branch and needs no
renormalisation.
"""

from __future__ import annotations

import cv2
import numpy as np

_NEIGHBOURHOOD = np.ones((3, 3), np.uint8)


def _shifted_views(
    shape: tuple[int, int], dx: int, dy: int
) -> tuple[tuple[slice, slice], tuple[slice, slice], list[tuple[slice, slice]]]:
    """(source, destination, uncovered border) index pairs for out(x) = src(x − (dx, dy))."""
    h, w = shape
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    border = []
    if dy > 0:
        border.append((slice(0, dy), slice(None)))
    elif dy < 0:
        border.append((slice(h + dy, h), slice(None)))
    if dx > 0:
        border.append((slice(None), slice(0, dx)))
    elif dx < 0:
        border.append((slice(None), slice(w + dx, w)))
    return (ys, xs), (yd, xd), border


class HmmFilterBank:
    """Evidence maps T_b for each velocity branch (double-buffered, no per-frame allocation)."""

    def __init__(
        self, velocities: tuple[tuple[int, int], ...], forgetting: float, bias: float
    ) -> None:
        self.velocities = velocities
        self.forgetting = forgetting
        self.bias = bias
        self._maps: list[list[np.ndarray]] = []
        self._views: list = []
        self._evidence: np.ndarray | None = None
        self.score: np.ndarray | None = None

    def reset(self) -> None:
        """Forget all evidence (e.g. after an image size change)."""
        self._maps = []
        self.score = None

    def update(self, z: np.ndarray) -> np.ndarray:
        """Fuse one SNR map; return the score map S_k (valid until the next call)."""
        if not self._maps or self._maps[0][0].shape != z.shape:
            self._maps = [[np.zeros_like(z), np.zeros_like(z)] for _ in self.velocities]
            self._views = [_shifted_views(z.shape, dx, dy) for dx, dy in self.velocities]
            self._evidence = np.zeros_like(z)
            self.score = np.zeros_like(z)
        assert self._evidence is not None and self.score is not None
        np.subtract(z, np.float32(self.bias), out=self._evidence)
        for i, (buffers, (src, dst, border)) in enumerate(
            zip(self._maps, self._views, strict=True)
        ):
            previous, current = buffers
            # Shift by the branch velocity and take the 3×3 neighbourhood max in one pass.
            cv2.dilate(previous[src], _NEIGHBOURHOOD, dst=current[dst])
            for index in border:
                current[index] = 0.0
            cv2.scaleAdd(current, self.forgetting, self._evidence, dst=current)
            cv2.threshold(current, 0.0, 0.0, cv2.THRESH_TOZERO, dst=current)  # clamp at 0
            if i == 0:
                self.score[:] = current
            else:
                cv2.max(self.score, current, dst=self.score)
            buffers.reverse()
        return self.score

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

from collections.abc import Sequence

import cv2
import numpy as np

from spherical_vpc_ros.core.detection import kernels

_NEIGHBOURHOOD = np.ones((3, 3), np.uint8)

#: A rectangle of the pooled map: (row0, row1, col0, col1), half-open.
Region = tuple[int, int, int, int]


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
    """Evidence maps T_b for each velocity branch (double-buffered, no per-frame allocation).

    Two update paths give the same maps (to float32 rounding): :meth:`update`, the
    OpenCV/NumPy reference, from an SNR map; :meth:`update_compiled`, the fused numba kernel
    of :mod:`.kernels`, from the pooled response and its local statistics, optionally over a
    window only (the rest of the maps keeps its last values).
    """

    def __init__(
        self, velocities: tuple[tuple[int, int], ...], forgetting: float, bias: float
    ) -> None:
        self.velocities = velocities
        self.forgetting = forgetting
        self.bias = bias
        self._velocity_array = np.array(velocities, dtype=np.int64).reshape(-1, 2)
        self._previous: np.ndarray | None = None  # (B, h, w) float32: T_b,k−1
        self._current: np.ndarray | None = None  # (B, h, w) float32: T_b,k being written
        self._views: list = []
        self._evidence: np.ndarray | None = None
        self.score: np.ndarray | None = None

    def reset(self) -> None:
        """Forget all evidence (e.g. after an image size change)."""
        self._previous = self._current = None
        self.score = None

    def _allocate(self, shape: tuple[int, int]) -> None:
        if self._previous is not None and self._previous.shape[1:] == shape:
            return
        maps_shape = (len(self.velocities), *shape)
        self._previous = np.zeros(maps_shape, np.float32)
        self._current = np.zeros(maps_shape, np.float32)
        self._views = [_shifted_views(shape, dx, dy) for dx, dy in self.velocities]
        self._evidence = np.zeros(shape, np.float32)
        self.score = np.zeros(shape, np.float32)

    def update(self, z: np.ndarray) -> np.ndarray:
        """Fuse one SNR map; return the score map S_k (valid until the next call)."""
        self._allocate(z.shape)
        assert self._previous is not None and self._current is not None
        assert self._evidence is not None and self.score is not None
        np.subtract(z, np.float32(self.bias), out=self._evidence)
        for i, (src, dst, border) in enumerate(self._views):
            previous, current = self._previous[i], self._current[i]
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
        self._previous, self._current = self._current, self._previous
        return self.score

    def update_compiled(
        self,
        pooled: np.ndarray,
        mean: np.ndarray,
        inverse_std: np.ndarray,
        clip: float,
        windows: Sequence[Region] | None = None,
    ) -> np.ndarray:
        """:meth:`update` of the SNR min((pooled − mean)·inverse_std, clip), in one compiled
        sweep; only inside each of ``windows`` = (row0, row1, col0, col1), if given
        (half-open; the score outside them is then stale). Every window reads the maps of
        the last update, so overlapping or adjacent windows give what one update of their
        union would. Returns the score map."""
        self._allocate(pooled.shape)
        assert self._previous is not None and self._current is not None
        assert self._evidence is not None and self.score is not None
        h, w = pooled.shape
        regions = list(windows or [])
        for row0, row1, col0, col1 in regions or [(0, h, 0, w)]:
            kernels.hmm_update(
                pooled,
                mean,
                inverse_std,
                clip,
                self.bias,
                self.forgetting,
                self._velocity_array,
                self._previous,
                self._current,
                self.score,
                self._evidence[0],
                (row0, row1),
                (col0, col1),
            )
        if not regions:
            self._previous, self._current = self._current, self._previous
        for row0, row1, col0, col1 in regions:  # outside them T_b,k−1 stays as it was
            self._previous[:, row0:row1, col0:col1] = self._current[:, row0:row1, col0:col1]
        return self.score

"""Stage 1, spatial: close-minus-open (CMO) morphology and local contrast normalisation.

CMO with a line structuring element of length L responds to features narrower than L along
it. Taking the minimum of the horizontal and vertical responses keeps blobs narrower than
L in *both* directions (point targets) and suppresses edges and lines (horizon, cloud
boundaries), as in QUT's airborne collision-detection work (Lai, Ford, Mejias et al.).
``close − open`` sees both polarities; ``close − I`` (black top-hat) only dark-on-bright,
``I − open`` (white top-hat) only bright-on-dark.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

Polarity = Literal["both", "dark", "bright"]


def line_kernels(length: int) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal (1×L) and vertical (L×1) structuring elements."""
    return np.ones((1, length), np.uint8), np.ones((length, 1), np.uint8)


class Workspace:
    """Preallocated uint8 images for one frame size (saves ~10 % of the frame time)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self.smoothed, self.first, self.second, self.horizontal, self.vertical = (
            np.empty(shape, np.uint8) for _ in range(5)
        )
        self.pooled: np.ndarray | None = None  # the detector's pooled map (half size)


def cmo(
    gray: np.ndarray,
    kernels: tuple[np.ndarray, np.ndarray],
    polarity: Polarity,
    workspace: Workspace | None = None,
) -> np.ndarray:
    """CMO response (uint8, same size): min over the horizontal and vertical elements.

    With a ``workspace`` the result lives in ``workspace.horizontal`` (overwritten by the
    next call).
    """
    ws = workspace or Workspace(gray.shape)
    for kernel, out in zip(kernels, (ws.horizontal, ws.vertical), strict=True):
        if polarity == "both":
            closed = cv2.morphologyEx(gray, cv2.MORPH_CLOSE, kernel, dst=ws.first)
            opened = cv2.morphologyEx(gray, cv2.MORPH_OPEN, kernel, dst=ws.second)
            cv2.subtract(closed, opened, dst=out)
        elif polarity == "dark":
            cv2.subtract(
                cv2.morphologyEx(gray, cv2.MORPH_CLOSE, kernel, dst=ws.first), gray, dst=out
            )
        else:
            cv2.subtract(
                gray, cv2.morphologyEx(gray, cv2.MORPH_OPEN, kernel, dst=ws.first), dst=out
            )
    return cv2.min(ws.horizontal, ws.vertical, dst=ws.horizontal)


_POOL = np.ones((2, 2), np.uint8)


def max_pool2(image: np.ndarray) -> np.ndarray:
    """2×2 max pooling (the temporal stage runs at half resolution)."""
    h, w = image.shape[0] // 2 * 2, image.shape[1] // 2 * 2
    return np.ascontiguousarray(cv2.dilate(image[:h, :w], _POOL)[::2, ::2])


class LocalStatistics:
    """Local mean and standard deviation of a response map, for its local SNR.

    The CMO response of noise and clutter is positive with a spatially varying mean. The
    statistics are box averages over ``window`` pixels computed on a 4× downsampled map and
    interpolated back: clutter statistics vary slowly in space and time, so the detector
    refreshes them every few frames and this stays cheap. The standard deviation never
    falls below ``noise_floor`` gray levels.
    """

    def __init__(self, response: np.ndarray, window: int, noise_floor: float) -> None:
        r = response.astype(np.float32)
        h, w = r.shape
        self.shape = r.shape
        size = (max(1, w // 4), max(1, h // 4))
        k = max(3, window // 4 | 1)
        mean = cv2.boxFilter(
            cv2.resize(r, size, interpolation=cv2.INTER_AREA),
            -1,
            (k, k),
            borderType=cv2.BORDER_REFLECT,
        )
        square = cv2.boxFilter(
            cv2.resize(r * r, size, interpolation=cv2.INTER_AREA),
            -1,
            (k, k),
            borderType=cv2.BORDER_REFLECT,
        )
        variance = np.maximum(square - mean * mean, noise_floor * noise_floor)
        self.mean = cv2.resize(mean, (w, h), interpolation=cv2.INTER_LINEAR)
        self.inverse_std = cv2.resize(
            1.0 / np.sqrt(variance), (w, h), interpolation=cv2.INTER_LINEAR
        )

    def snr(self, response: np.ndarray, clip: float) -> np.ndarray:
        """(response − mean) / std, clipped above at ``clip``."""
        z = cv2.subtract(response, self.mean, dtype=cv2.CV_32F)
        cv2.multiply(z, self.inverse_std, dst=z)
        np.minimum(z, clip, out=z)
        return z


def normalise(response: np.ndarray, window: int, noise_floor: float, clip: float) -> np.ndarray:
    """Local SNR of ``response`` in one call (see :class:`LocalStatistics`)."""
    return LocalStatistics(response, window, noise_floor).snr(response, clip)


def subpixel_centroid(response: np.ndarray, x: int, y: int, radius: int) -> tuple[float, float]:
    """Sub-pixel centre of the blob near (x, y): re-centre on the local maximum, then take
    the centroid of the response above half that maximum (rejects the noise floor).

    Coordinates are OpenCV's: the centre of the top-left pixel is (0, 0).
    """
    h, w = response.shape

    def window(cx: int, cy: int, r: int) -> tuple[int, int, np.ndarray]:
        x0, y0 = max(0, cx - r), max(0, cy - r)
        return x0, y0, response[y0 : min(h, cy + r + 1), x0 : min(w, cx + r + 1)]

    x0, y0, patch = window(x, y, 2)
    iy, ix = np.unravel_index(int(np.argmax(patch)), patch.shape)
    peak_x, peak_y = x0 + int(ix), y0 + int(iy)
    x0, y0, patch = window(peak_x, peak_y, radius)
    weights = patch.astype(np.float64) - 0.5 * float(response[peak_y, peak_x])
    weights[weights < 0] = 0.0
    total = weights.sum()
    if total <= 0:
        return float(peak_x), float(peak_y)
    ys, xs = np.mgrid[y0 : y0 + patch.shape[0], x0 : x0 + patch.shape[1]]
    return float((xs * weights).sum() / total), float((ys * weights).sum() / total)

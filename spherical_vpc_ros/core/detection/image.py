"""Image input checks and conversion to the detector's 8-bit grayscale working format."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

Encoding = Literal["mono8", "mono16", "bgr8", "rgb8", "32FC1"]
ENCODINGS: dict[str, tuple[type, int]] = {
    "mono8": (np.uint8, 1),
    "mono16": (np.uint16, 1),
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "32FC1": (np.float32, 1),
}


class ImageInputError(ValueError):
    """An image the detector cannot use (empty, wrong dtype or channels, NaN, …)."""


def to_gray_u8(image: np.ndarray, encoding: str, *, mono16_shift: int = 8) -> np.ndarray:
    """Validate ``image`` against its ``sensor_msgs/Image`` encoding; return uint8 gray.

    mono16 is scaled by ``>> mono16_shift``; 32FC1 is taken as intensities in [0, 1].
    """
    if encoding not in ENCODINGS:
        raise ImageInputError(f"unsupported encoding {encoding!r}; use one of {list(ENCODINGS)}")
    if not isinstance(image, np.ndarray) or image.size == 0:
        raise ImageInputError("empty image")
    dtype, channels = ENCODINGS[encoding]
    if image.dtype != dtype:
        raise ImageInputError(f"{encoding} needs dtype {np.dtype(dtype).name}, got {image.dtype}")
    shape_ok = image.ndim == 2 if channels == 1 else (image.ndim == 3 and image.shape[2] == 3)
    if channels == 1 and image.ndim == 3 and image.shape[2] == 1:
        image, shape_ok = image[:, :, 0], True
    if not shape_ok:
        raise ImageInputError(f"{encoding} needs {channels} channel(s), got shape {image.shape}")
    if encoding == "mono8":
        return np.ascontiguousarray(image)
    if encoding == "mono16":
        return (image >> mono16_shift).clip(0, 255).astype(np.uint8)
    if encoding == "32FC1":
        if not np.all(np.isfinite(image)):
            raise ImageInputError("32FC1 image contains NaN or inf")
        return (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    code = cv2.COLOR_BGR2GRAY if encoding == "bgr8" else cv2.COLOR_RGB2GRAY
    return cv2.cvtColor(image, code)

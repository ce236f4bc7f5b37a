"""Point-feature detection of dim, small targets against sky (CMO + HMM track-before-detect)."""

from spherical_vpc_ros.core.detection.detector import (
    Detection,
    DetectorSettings,
    FrameResult,
    PointDetector,
)
from spherical_vpc_ros.core.detection.image import ImageInputError, to_gray_u8

__all__ = [
    "Detection",
    "DetectorSettings",
    "FrameResult",
    "ImageInputError",
    "PointDetector",
    "to_gray_u8",
]

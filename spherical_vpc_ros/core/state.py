"""Plain data exchanged between estimator, controllers and avoider (aircraft convention)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spherical_vpc_ros.core.types import FloatArray


@dataclass(frozen=True)
class AircraftState:
    """Estimated aircraft state in the paper's frames (world NED, body FRD, SI units).

    ``v_forward`` and ``v_lateral`` are body x/y velocities in the level (yaw-only) frame,
    ``v_down`` the vertical velocity (positive down), ``yaw_rate`` the heading rate ω_z.
    """

    time_s: float
    position_ned: FloatArray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0
    v_forward: float = 0.0
    v_lateral: float = 0.0
    v_down: float = 0.0
    yaw_rate: float = 0.0

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        scalars = (
            self.time_s,
            self.yaw,
            self.roll,
            self.pitch,
            self.v_forward,
            self.v_lateral,
            self.v_down,
            self.yaw_rate,
        )
        return all(math.isfinite(v) for v in scalars) and bool(
            np.isfinite(self.position_ned).all()
        )


@dataclass(frozen=True)
class FeatureMeasurement:
    """A de-rotated spherical point feature (σ, γ) in rad, stamped with its image time."""

    time_s: float
    sigma: float
    gamma: float
    camera: str = ""  # the rig camera that saw it ("" if not from a camera, or unknown)

    def is_valid(self) -> bool:
        """Finite and away from the poles (where γ is undefined)."""
        return bool(
            np.isfinite([self.time_s, self.sigma, self.gamma]).all()
            and 1e-6 < self.sigma < np.pi - 1e-6
        )

"""Named array aliases used across the core (shapes in the docstrings of each user)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Unit vector(s) of shape (3,) or (n, 3).
Bearing = NDArray[np.float64]
#: Spherical feature(s) (σ, γ) in radians, shape (2,) or (n, 2).
Feature = NDArray[np.float64]
#: Pixel coordinate(s) (u, v), shape (2,) or (n, 2).
Pixel = NDArray[np.float64]
#: 3×3 rotation matrix.
Rotation3 = NDArray[np.float64]

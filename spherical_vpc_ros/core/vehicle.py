"""The one source of the vehicle's physical constants (paper §II-C, AscTec Hummingbird).

Every settings class that needs the mass, gravity or hover thrust takes its default from
here; nothing else writes these numbers.
"""

from __future__ import annotations

#: Mass of the paper's quadrotor with camera (kg); the paper does not print it.
DEFAULT_MASS_KG = 0.71
#: Standard gravity (m/s²).
DEFAULT_GRAVITY_MPS2 = 9.81


def hover_thrust_n(mass_kg: float, gravity_mps2: float) -> float:
    """Thrust that balances gravity, m·g (N)."""
    return mass_kg * gravity_mps2

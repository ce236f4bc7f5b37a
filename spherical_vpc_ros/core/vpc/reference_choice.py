"""The choice of the reference features s* = (σ*, γ*) when avoidance engages (§IV-A, and
beyond the paper).

Pure functions of the avoidance settings, the detections collected before engaging (the
*engage window*: time, world azimuth ψ + γ, σ, γ of each) and the latest feature:

* vertical side: σ* mirrored to the object's side of the horizon, judged on the window's
  mean σ; within ``side_deadband`` of the horizon the preference is "object below" (pass
  above it, away from the ground);
* lateral side: the rule of the road on the line of sight's world turn rate
  (``side_selection = los_rate``) or the object's side (``position``, the paper); within
  ``side_deadband`` of the nose the preference is "object left" (turn right, as the rules
  of the air ask of aircraft meeting head-on); on a constant bearing an object ahead beyond
  ``pass_behind_bearing`` is passed behind, and one aft of ``mirror_aft_bearing`` (closing
  from behind) is put on the other side, the turn going through the tail;
* magnitudes that never turn the aircraft towards the object: |γ*| ≥ |γ₀| +
  ``turn_away_margin`` (≤ ``max_gamma_ref``), |σ* − π/2| ≥ |σ₀ − π/2| −
  ``sigma_toward_allowance`` (≤ ``max_sigma_ref_offset``), and at least
  ``aft_sigma_ref_offset`` for an object first seen aft of the beam; for one first seen at
  the edge of a view limited in azimuth (``edge_entry``) |σ* − π/2| ≥ |σ₀ − π/2| +
  ``limited_view_sigma_margin`` instead (a vertical escape away from the object).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from spherical_vpc_ros.core.angles import wrap_scalar
from spherical_vpc_ros.core.state import FeatureMeasurement
from spherical_vpc_ros.core.vpc.settings import AvoidanceSettings

#: One detection of the engage window: (t, world azimuth ψ + γ, σ, γ), rad and s.
WindowSample = tuple[float, float, float, float]


def significant_slope(times: ArrayLike, values: ArrayLike) -> tuple[float, bool]:
    """Least-squares slope of ``values`` over ``times`` (≥ 4 points) and whether it stands
    3 standard errors out of the fit's noise (otherwise its sign is the noise's)."""
    t = np.asarray(times, dtype=float)
    fit, covariance = np.polyfit(t - t[0], np.asarray(values, dtype=float), 1, cov=True)
    slope = float(fit[0])
    return slope, abs(slope) >= 3.0 * math.sqrt(max(float(covariance[0, 0]), 0.0))


def window_turn_rate(window: Sequence[WindowSample]) -> tuple[float, bool]:
    """The world azimuth's rate over the window (rad/s, NED: > 0 turns right; ≥ 4 samples)
    and whether it is 3 standard errors out of the noise (:func:`significant_slope`)."""
    return significant_slope([w[0] for w in window], np.unwrap([w[1] for w in window]))


def choose_references(
    settings: AvoidanceSettings,
    window: Sequence[WindowSample],
    feature: FeatureMeasurement,
    *,
    edge_entry: bool = False,
) -> tuple[float, float]:
    """(σ*, γ*) for an engagement on ``feature`` after the detections ``window``;
    ``edge_entry``: first seen at the edge of a view limited in azimuth (a forward
    camera's side), see :func:`sigma_ref_offset`."""
    if settings.reference_mode == "fixed":
        return settings.sigma_ref, settings.gamma_ref
    sigma_mean, gamma_mean = window_means(window, feature)
    offset = sigma_ref_offset(settings, feature, edge_entry=edge_entry)
    sigma_ref = (
        math.pi / 2 - offset if object_below(settings, sigma_mean) else math.pi / 2 + offset
    )
    side = lateral_side(settings, window, feature, gamma_mean)
    return sigma_ref, side * gamma_ref_magnitude(settings, feature)


def object_below(settings: AvoidanceSettings, sigma: float) -> bool:
    """Is an object at colatitude σ to be passed above — below the horizon, or within
    ``side_deadband`` above it (the fixed preference near the horizon)?"""
    return sigma <= math.pi / 2 + settings.side_deadband


def window_means(
    window: Sequence[WindowSample], feature: FeatureMeasurement
) -> tuple[float, float]:
    """(σ, γ) averaged over the window (γ on the circle); the feature's if it is empty."""
    if not window:
        return feature.sigma, wrap_scalar(feature.gamma)
    sigma = float(np.mean([w[2] for w in window]))
    gamma = float(np.angle(np.mean(np.exp(1j * np.array([w[3] for w in window])))))
    return sigma, gamma


def position_side(settings: AvoidanceSettings, gamma_mean: float) -> float:
    """+1 if the object is on the right; within ``side_deadband`` of the nose −1 (object
    left: turn right) rather than whichever side the noise picks."""
    if abs(gamma_mean) < settings.side_deadband:
        return -1.0
    return 1.0 if gamma_mean >= 0 else -1.0


def lateral_side(
    settings: AvoidanceSettings,
    window: Sequence[WindowSample],
    feature: FeatureMeasurement,
    gamma_mean: float,
) -> float:
    """+1 to keep the object on the right (γ* > 0), −1 on the left."""
    by_position = position_side(settings, gamma_mean)
    if settings.side_selection == "position" or len(window) < 4:
        return by_position
    rate, significant = window_turn_rate(window)
    if abs(rate) >= settings.los_rate_threshold and significant:
        return 1.0 if rate > 0 else -1.0
    # Constant bearing: a collision course. Then the object's ground velocity across the
    # track points from its side towards the track, and at |γ| > 45° (90° crossing) it is
    # faster than the aircraft; turning away would fly with it and be caught. Keep it on
    # the other side instead: turn towards where it comes from and pass behind it.
    bearing = abs(wrap_scalar(feature.gamma))
    if settings.pass_behind_bearing < bearing < math.pi / 2:
        return -by_position
    # Closing from behind: mirror it across the line of sight, turning through the tail.
    if bearing > settings.mirror_aft_bearing:
        return -by_position
    return by_position


def gamma_ref_magnitude(settings: AvoidanceSettings, feature: FeatureMeasurement) -> float:
    """|γ*|: the configured one, or further aft for an object first seen aft of it.

    Reaching a γ* forward of the object's bearing would turn the aircraft towards it; for
    an object approaching from behind (overtaking) that flies into its path.
    """
    wanted = abs(wrap_scalar(feature.gamma)) + settings.turn_away_margin
    return min(max(abs(settings.gamma_ref), wanted), settings.max_gamma_ref)


def sigma_ref_offset(
    settings: AvoidanceSettings, feature: FeatureMeasurement, *, edge_entry: bool = False
) -> float:
    """|σ* − π/2|: the configured one, or nearly the object's own when it is further off the
    horizon: bringing it more than ``sigma_toward_allowance`` towards the horizon would
    climb or descend towards it. For an object first seen at the edge of a limited view,
    ``limited_view_sigma_margin`` *beyond* the object's own: it has just come in from the
    side, often late and close, where the allowance would fly towards its altitude
    (forward-camera campaign: docs/simulation.md)."""
    own = abs(math.pi / 2 - feature.sigma)
    if edge_entry:
        wanted = own + settings.limited_view_sigma_margin
    else:
        wanted = own - settings.sigma_toward_allowance
    least = abs(math.pi / 2 - settings.sigma_ref)
    if abs(wrap_scalar(feature.gamma)) > math.pi / 2:
        # Aft of the beam (overtaking): the object cannot be out-turned; the vertical escape
        # (v_z up to twice the forward speed) gets a larger share.
        least = max(least, settings.aft_sigma_ref_offset)
    return max(least, min(wanted, settings.max_sigma_ref_offset))


def line_of_sight_turns_aft(window: Sequence[WindowSample], feature: FeatureMeasurement) -> bool:
    """Does the window's line of sight turn in the world, 3 standard errors out of the
    noise, towards the tail on the object's side (the object passes behind)?"""
    if len(window) < 4:
        return False
    rate, significant = window_turn_rate(window)  # aft for an object on the right: > 0
    return significant and rate * math.sin(wrap_scalar(feature.gamma)) > 0


def aft_drift(window: Sequence[WindowSample]) -> float | None:
    """How fast |γ| grows over the window (rad/s; 0 unless 3 standard errors out of the
    noise), or None unless the object stays aft of the beam all along.

    > 0: the line of sight drifts aft, the object is being left behind (the virtual-point
    equivalent of a shrinking image); < 0: it moves forward (closing from behind).
    """
    if len(window) < 4:
        return None
    magnitude = np.abs(np.array([wrap_scalar(w[3]) for w in window]))
    if not np.all(magnitude > math.pi / 2):
        return None
    slope, significant = significant_slope([w[0] for w in window], magnitude)
    return slope if significant else 0.0

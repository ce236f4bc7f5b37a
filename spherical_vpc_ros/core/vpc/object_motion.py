"""Where is the object going? Its position and velocity from bearings and the aircraft's
own motion (bearings-only target motion analysis), with no range measurement.

One bearing fixes the object to a ray from the aircraft; the aircraft's own motion makes
the range along it observable. For an object at constant velocity, p(t) = p + v·(t − t₀),
every line of sight u(t) seen from the aircraft's position a(t) gives

    u(t) × (p + v·(t − t₀) − a(t)) = 0,

three equations of rank two, *linear* in the six unknowns (p, v): the pseudo-linear
estimator, solved by least squares over a window. It is biased towards the aircraft: its
residuals are distances (range × bearing error), smaller for a nearer object, and flying
straight at constant velocity the aircraft's own path fits every bearing exactly (p = a,
v = ȧ). With 0.1° of bearing noise and a 3 s window of the avoider's turn it put objects
1.1–1.7 m away at 0.6–0.9 m. So it only starts the maximum-likelihood fit: least squares
on the bearing errors themselves, u(t) × r(t)/|r(t)| (Gauss–Newton / Levenberg–Marquardt,
scipy), which scatters about the true range instead. Its covariance is σ²(JᵀJ)⁻¹, σ² the
residuals' variance but no less than the bearing noise's; the range's relative error
follows through its gradient. Along the line of sight the range stays unobservable (that
error large) until a turn or a climb — the avoider's own manoeuvre — changes the
aircraft's velocity across it.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from spherical_vpc_ros.core.sphere import features_to_bearing

#: Fewest lines of sight a fit uses (6 unknowns, 2 independent equations each).
MIN_SAMPLES = 8
#: A fit that puts the object nearer than this (m) is the aircraft's own path (the
#: pseudo-linear fit's exact solution when it flies straight), not an object.
MIN_RANGE_M = 0.05
#: Most residual evaluations of the maximum-likelihood refinement (it starts close).
MAX_EVALUATIONS = 30


@dataclass(frozen=True)
class ObjectMotion:
    """The object's estimated position (world NED, m) at ``time_s`` and velocity (m/s),
    with the standard errors of each (m, m/s: the square root of the covariance's trace)."""

    time_s: float
    position: np.ndarray
    velocity: np.ndarray
    position_error_m: float
    velocity_error_mps: float
    range_error_ratio: float = math.inf  # the standard error of λ (module docstring)


def line_of_sight_world(sigma: float, gamma: float, yaw: float) -> np.ndarray:
    """The unit line of sight (world NED) of the de-rotated feature (σ, γ) seen at ``yaw``."""
    level = features_to_bearing(np.array([sigma, gamma]))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * level[0] - s * level[1], s * level[0] + c * level[1], level[2]])


def pseudo_linear_fit(
    times: np.ndarray, aircraft: np.ndarray, lines: np.ndarray, time_s: float
) -> np.ndarray | None:
    """The pseudo-linear least-squares (p, v) (module docstring), p at ``time_s``: the
    start of :func:`fit_constant_velocity`. None with fewer than MIN_SAMPLES lines of
    sight or a singular system."""
    n = len(times)
    if n < MIN_SAMPLES:
        return None
    skew = np.zeros((n, 3, 3))  # [u]×, one per line of sight
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -lines[:, 2], lines[:, 1], -lines[:, 0]
    skew -= skew.transpose(0, 2, 1)
    rows = np.concatenate([skew, skew * (times - time_s)[:, None, None]], axis=2).reshape(-1, 6)
    rhs = np.einsum("nij,nj->ni", skew, aircraft).reshape(-1)
    normal = rows.T @ rows
    if not np.all(np.isfinite(normal)) or np.linalg.cond(normal) > 1e12:
        return None
    return np.linalg.solve(normal, rows.T @ rhs)


def _bearing_residuals(
    x: np.ndarray, tau: np.ndarray, aircraft: np.ndarray, lines: np.ndarray
) -> np.ndarray:
    """u_k × r_k/|r_k| for every line of sight (3n): the sines of the bearing errors."""
    offsets = x[:3] + np.outer(tau, x[3:]) - aircraft
    units = offsets / np.maximum(np.linalg.norm(offsets, axis=1), 1e-9)[:, None]
    return np.cross(lines, units).reshape(-1)


def _bearing_jacobian(
    x: np.ndarray, tau: np.ndarray, aircraft: np.ndarray, lines: np.ndarray
) -> np.ndarray:
    """d(u × r/|r|)/d(p, v) = [u]×·(I − n nᵀ)/|r| · [I, τ I] (3n × 6)."""
    offsets = x[:3] + np.outer(tau, x[3:]) - aircraft
    ranges = np.maximum(np.linalg.norm(offsets, axis=1), 1e-9)
    units = offsets / ranges[:, None]
    skew = np.zeros((len(tau), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -lines[:, 2], lines[:, 1], -lines[:, 0]
    skew -= skew.transpose(0, 2, 1)
    projector = np.eye(3) - units[:, :, None] * units[:, None, :]
    d_offset = skew @ projector / ranges[:, None, None]
    return np.concatenate([d_offset, d_offset * tau[:, None, None]], axis=2).reshape(-1, 6)


def fit_constant_velocity(
    times: np.ndarray,
    aircraft: np.ndarray,
    lines: np.ndarray,
    time_s: float,
    bearing_noise: float = 0.0,
) -> ObjectMotion | None:
    """The maximum-likelihood (p, v) for bearing errors alike in every direction: the
    pseudo-linear fit refined by least squares on the bearing errors themselves (module
    docstring), from lines of sight ``lines`` (n×3, unit, world) seen from ``aircraft``
    (n×3) at ``times``; p at ``time_s``. Its errors from the residuals' variance, at least
    ``bearing_noise``² (rad, 1σ). None with too few lines of sight, a singular system or
    a refinement that does not converge."""
    start = pseudo_linear_fit(times, aircraft, lines, time_s)
    if start is None:
        return None
    tau = np.asarray(times, dtype=float) - time_s
    fit = least_squares(
        _bearing_residuals,
        start,
        jac=_bearing_jacobian,
        method="lm",
        args=(tau, aircraft, lines),
        # a metre's range to a millimetre is plenty: the bearings do not say more
        ftol=1e-6,
        xtol=1e-4,
        max_nfev=MAX_EVALUATIONS,
    )
    if fit.status < 0 or not np.all(np.isfinite(fit.x)):  # (status 0: evaluations used up)
        return None
    n, jacobian = len(times), fit.jac
    information = jacobian.T @ jacobian
    if np.linalg.cond(information) > 1e12:
        return None
    # 2n independent residuals (each cross product is normal to its line of sight), 6 unknowns
    variance = max(float(fit.fun @ fit.fun) / max(2 * n - 6, 1), bearing_noise**2)
    covariance = variance * np.linalg.inv(information)
    # the range to the last line of sight and its error, through its gradient n·[I, τ I]
    last = fit.x[:3] + tau[-1] * fit.x[3:] - aircraft[-1]
    range_m = float(np.linalg.norm(last))
    if range_m < MIN_RANGE_M:
        return None
    gradient = np.concatenate([last, tau[-1] * last]) / max(range_m, 1e-9)
    range_error = math.sqrt(max(float(gradient @ covariance @ gradient), 0.0))
    return ObjectMotion(
        time_s,
        fit.x[:3],
        fit.x[3:],
        math.sqrt(max(float(np.trace(covariance[:3, :3])), 0.0)),
        math.sqrt(max(float(np.trace(covariance[3:, 3:])), 0.0)),
        range_error / range_m if range_m > 0.0 else math.inf,
    )


class ObjectMotionEstimator:
    """Keeps the aircraft's recent poses and the lines of sight of the last ``window_s``;
    :meth:`estimate` fits them (:func:`fit_constant_velocity`).

    A feature is paired with the aircraft's position and heading at its *image* stamp
    (interpolated in the recorded poses): the features come late, the poses on time."""

    def __init__(self, window_s: float, bearing_noise: float = 0.0) -> None:
        self.window_s = window_s
        self.bearing_noise = bearing_noise
        self._poses: deque[tuple[float, np.ndarray, float]] = deque()  # (t, position, yaw)
        self._seen: deque[tuple[float, np.ndarray, np.ndarray]] = deque()  # (t, a, u)

    def clear(self) -> None:
        """Forget the lines of sight (a new object, or a gap in them)."""
        self._seen.clear()

    def record_pose(self, time_s: float, position: np.ndarray, yaw: float) -> None:
        """The aircraft's position (world NED) and heading at ``time_s``."""
        if self._poses and time_s <= self._poses[-1][0]:
            return
        self._poses.append((time_s, np.array(position, dtype=float), float(yaw)))
        # keep enough to pair a feature up to a window late
        while self._poses and time_s - self._poses[0][0] > 2.0 * self.window_s:
            self._poses.popleft()

    def add_feature(self, time_s: float, sigma: float, gamma: float) -> bool:
        """A fresh feature (image stamp, σ, γ); False if no recorded pose brackets its
        stamp (it is not used). A gap longer than the window starts the fit afresh."""
        pose = self._pose_at(time_s)
        if pose is None:
            return False
        position, yaw = pose
        if self._seen and time_s - self._seen[-1][0] > self.window_s:
            self._seen.clear()
        self._seen.append((time_s, position, line_of_sight_world(sigma, gamma, yaw)))
        while self._seen and time_s - self._seen[0][0] > self.window_s:
            self._seen.popleft()
        return True

    def estimate(self, time_s: float) -> ObjectMotion | None:
        """The fit over the window, the position carried to ``time_s``."""
        if len(self._seen) < MIN_SAMPLES:
            return None
        times = np.array([sample[0] for sample in self._seen])
        aircraft = np.array([sample[1] for sample in self._seen])
        lines = np.array([sample[2] for sample in self._seen])
        return fit_constant_velocity(times, aircraft, lines, time_s, self.bearing_noise)

    def _pose_at(self, time_s: float) -> tuple[np.ndarray, float] | None:
        poses = self._poses
        if not poses or time_s < poses[0][0] or time_s > poses[-1][0] + 1e-9:
            return None
        times = [pose[0] for pose in poses]
        k = bisect_left(times, time_s)
        if (k < len(poses) and times[k] == time_s) or k == 0:
            return poses[k][1], poses[k][2]
        (t0, p0, y0), (t1, p1, y1) = poses[k - 1], poses[min(k, len(poses) - 1)]
        w = 0.0 if t1 <= t0 else (time_s - t0) / (t1 - t0)
        dyaw = math.remainder(y1 - y0, math.tau)
        return p0 + w * (p1 - p0), y0 + w * dyaw

"""Constant-bearing watch while avoiding: is the object still on a collision course?

Holding the feature at s* keeps a *static* object on a divergent spiral: the aircraft yaws
all the time and the line of sight turns in the world with it. An object faster than the
aircraft can instead hold a constant world bearing while the aircraft flies its reference
— constant bearing, decreasing range: a collision course (the CBDR rule of seamanship).
The line of sight's horizontal turn rate in the world is measured from the features alone
(range stays unknown): the least-squares slope α̇ of the world azimuth α = ψ + γ over a
window, times sin σ (the rate at which the direction moves on the sphere). σ's own drift is
left out: it mostly follows the aircraft's climb or descent towards σ*, and the remedy, γ*
on the other side, acts in the horizontal.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class BearingMonitor:
    """Collects (t, world azimuth, σ) while avoiding and tells when the LOS stopped turning.

    A verdict needs ``window_s`` of features gathered at least ``settle_s`` after the last
    :meth:`restart` (the aircraft needs time to change its velocity after a new reference).
    """

    def __init__(self, window_s: float, settle_s: float, rate_threshold: float) -> None:
        self.window_s = window_s
        self.settle_s = settle_s
        self.rate_threshold = rate_threshold
        self._since = math.inf
        self._samples: deque[tuple[float, float, float]] = deque()

    def restart(self, time_s: float) -> None:
        """Forget the window; collect again from ``time_s + settle_s``."""
        self._since = time_s + self.settle_s
        self._samples.clear()

    def add(self, time_s: float, world_azimuth: float, sigma: float) -> None:
        """A fresh feature: its stamp, world azimuth ψ + γ (rad, NED) and σ (rad)."""
        if time_s < self._since:
            return
        self._samples.append((time_s, world_azimuth, sigma))
        while self._samples and time_s - self._samples[0][0] > self.window_s:
            self._samples.popleft()

    def line_of_sight_rate(self) -> float | None:
        """The LOS horizontal turn rate (rad/s) over a full window, or None before one is full."""
        if len(self._samples) < 3:
            return None
        t, azimuth, sigma = (np.array(column) for column in zip(*self._samples, strict=True))
        if t[-1] - t[0] < 0.9 * self.window_s:  # misses may leave a gap at the window's edge
            return None
        t = t - t[0]
        azimuth_rate = float(np.polyfit(t, np.unwrap(azimuth), 1)[0])
        return abs(math.sin(float(np.mean(sigma))) * azimuth_rate)

    def collision_course(self) -> bool | None:
        """Does a full window show the line of sight turning slower than the threshold?
        None before a window is full."""
        rate = self.line_of_sight_rate()
        return None if rate is None else rate < self.rate_threshold

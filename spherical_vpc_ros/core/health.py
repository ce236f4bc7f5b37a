"""Health over a sliding window: input rates, staleness, recent faults (ROS-free).

Diagnostics levels come from what is happening *now*, not from counters since start: a
node is OK when every required input arrives at (a fraction of) its expected rate and
nothing went wrong in the last ``window_s`` seconds; WARN while an input is slow or
stale or faults were recent; a required input that has not arrived yet is WARN too (ERROR
is left to the node: a failed configuration, no clock). When the cause goes away the
level clears by itself, one window later at most.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import IntEnum


class Level(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels (same numbers)."""

    OK = 0
    WARN = 1
    ERROR = 2


def _drop_before(times: deque[float], oldest: float) -> None:
    """Drop the times (oldest first) before ``oldest``."""
    while times and times[0] < oldest:
        times.popleft()


@dataclass
class RateMonitor:
    """Arrival times of one input over the last ``window_s`` seconds.

    ``expected_hz`` ≤ 0 means no rate is expected (the input is reported, never judged);
    otherwise the input is slow below ``min_ratio`` · expected and stale when nothing came
    for ``stale_after_s`` (default: five expected periods, at least half a second).
    """

    name: str
    expected_hz: float
    required: bool = True
    window_s: float = 2.0
    min_ratio: float = 0.5
    stale_after_s: float | None = None
    _times: deque[float] = field(default_factory=deque, repr=False)
    _last: float | None = field(default=None, repr=False)
    _first: float | None = field(default=None, repr=False)
    received: int = 0

    def tick(self, now_s: float) -> None:
        """One message arrived at ``now_s``."""
        self.received += 1
        if self._first is None:
            self._first = now_s
        self._last = now_s
        self._times.append(now_s)
        self._prune(now_s)

    def _prune(self, now_s: float) -> None:
        _drop_before(self._times, now_s - self.window_s)

    def rate_hz(self, now_s: float) -> float:
        """Messages per second over the window ending at ``now_s``."""
        self._prune(now_s)
        return len(self._times) / self.window_s

    def age_s(self, now_s: float) -> float:
        """Seconds since the last message (inf: never)."""
        return math.inf if self._last is None else max(0.0, now_s - self._last)

    def stale_limit_s(self) -> float:
        if self.stale_after_s is not None:
            return self.stale_after_s
        if self.expected_hz <= 0.0:
            return math.inf
        return max(0.5, 5.0 / self.expected_hz)

    def judge(self, now_s: float) -> tuple[Level, str]:
        """This input's level and, when not OK, why."""
        if self.expected_hz <= 0.0 or not self.required:
            return Level.OK, ""
        if self._last is None:
            return Level.WARN, f"{self.name}: nothing received yet"
        age = self.age_s(now_s)
        if age > self.stale_limit_s():
            return Level.WARN, f"{self.name}: stale ({age:.2f} s)"
        rate = self.rate_hz(now_s)
        # Not judged until a whole window has passed since the first message.
        if rate < self.min_ratio * self.expected_hz and self._window_full(now_s):
            return Level.WARN, f"{self.name}: {rate:.1f} Hz < {self.expected_hz:.1f} Hz expected"
        return Level.OK, ""

    def _window_full(self, now_s: float) -> bool:
        return self._first is not None and now_s - self._first >= self.window_s


@dataclass
class EventWindow:
    """Times of one kind of fault (rejections, solver failures, …) over ``window_s``."""

    name: str
    level: Level = Level.WARN
    window_s: float = 5.0
    _times: deque[float] = field(default_factory=deque, repr=False)

    def record(self, now_s: float, count: int = 1) -> None:
        for _ in range(count):
            self._times.append(now_s)
        self._prune(now_s)

    def _prune(self, now_s: float) -> None:
        _drop_before(self._times, now_s - self.window_s)  # faults older than the window expire

    def recent(self, now_s: float) -> int:
        self._prune(now_s)
        return len(self._times)

    def judge(self, now_s: float) -> tuple[Level, str]:
        n = self.recent(now_s)
        if n == 0:
            return Level.OK, ""
        return self.level, f"{n} {self.name} in the last {self.window_s:g} s"


@dataclass
class HealthMonitor:
    """The inputs and fault kinds of one node; :meth:`assess` gives level and message."""

    rates: dict[str, RateMonitor] = field(default_factory=dict)
    events: dict[str, EventWindow] = field(default_factory=dict)
    _totals: dict[str, int] = field(default_factory=dict, repr=False)

    def add_input(self, name: str, expected_hz: float, **options: object) -> RateMonitor:
        monitor = RateMonitor(name, expected_hz, **options)  # type: ignore[arg-type]
        self.rates[name] = monitor
        return monitor

    def add_event(self, name: str, **options: object) -> EventWindow:
        window = EventWindow(name, **options)  # type: ignore[arg-type]
        self.events[name] = window
        return window

    def received(self, name: str, now_s: float) -> None:
        self.rates[name].tick(now_s)

    def fault(self, name: str, now_s: float, count: int = 1) -> None:
        if count > 0:
            self.events[name].record(now_s, count)

    def counted(self, name: str, total: int, now_s: float) -> None:
        """Record as faults at ``now_s`` what a cumulative counter gained since last time."""
        self.fault(name, now_s, total - self._totals.get(name, 0))
        self._totals[name] = total

    def assess(self, now_s: float) -> tuple[Level, str]:
        """The worst level of every input and fault kind, with every cause listed."""
        level, causes = Level.OK, []
        judged: list[RateMonitor | EventWindow] = [*self.rates.values(), *self.events.values()]
        for item in judged:
            item_level, cause = item.judge(now_s)
            if item_level > Level.OK:
                causes.append(cause)
            level = max(level, item_level)
        return level, "; ".join(causes)

    def values(self, now_s: float) -> dict[str, str]:
        """Per-input rate and age, per-fault recent count (for diagnostics values)."""
        out: dict[str, str] = {}
        for name, monitor in self.rates.items():
            out[f"{name}_rate_hz"] = f"{monitor.rate_hz(now_s):.1f}"
            age = monitor.age_s(now_s)
            out[f"{name}_age_s"] = "never" if math.isinf(age) else f"{age:.3f}"
        for name, window in self.events.items():
            out[f"recent_{name.replace(' ', '_')}"] = str(window.recent(now_s))
        return out

"""Per-stage processing times over the last frames (ROS-free): where a node's time goes.

times = StageTimes(window=200)
with times.stage("decode"): ...
times.summary()  # {'decode_ms_p50': '0.41', 'decode_ms_p95': '0.77', ...}
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


class StageTimes:
    """The last ``window`` durations of each named stage, in seconds."""

    def __init__(self, window: int = 200) -> None:
        self.window = window
        self._times: dict[str, deque[float]] = {}

    def record(self, stage: str, seconds: float) -> None:
        self._times.setdefault(stage, deque(maxlen=self.window)).append(seconds)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name`` (recorded also when it raises)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.record(name, time.perf_counter() - start)

    def percentile_ms(self, stage: str, q: float) -> float:
        """The ``q``-th percentile of a stage's recent durations, ms (nan: none yet)."""
        values = self._times.get(stage)
        return float(np.percentile(values, q) * 1e3) if values else float("nan")

    def summary(self) -> dict[str, str]:
        """Median and 95th percentile of every stage, ms, as diagnostics values."""
        out = {}
        for name in self._times:
            out[f"{name}_ms_p50"] = f"{self.percentile_ms(name, 50):.3f}"
            out[f"{name}_ms_p95"] = f"{self.percentile_ms(name, 95):.3f}"
        return out

"""Per-stage timing: percentiles over a sliding window of frames."""

from __future__ import annotations

import math
import time

import pytest

from spherical_vpc_ros.core.stage_times import StageTimes


def test_percentiles_of_the_last_window_only():
    times = StageTimes(window=3)
    for ms in (100.0, 1.0, 2.0, 3.0):  # the first falls out of the window
        times.record("detect", ms / 1e3)
    assert times.percentile_ms("detect", 50) == pytest.approx(2.0)
    assert times.percentile_ms("detect", 100) == pytest.approx(3.0)
    assert times.summary() == {"detect_ms_p50": "2.000", "detect_ms_p95": "2.900"}
    assert math.isnan(times.percentile_ms("decode", 50))


def test_a_stage_is_timed_even_when_it_raises():
    times = StageTimes()
    with pytest.raises(ValueError), times.stage("decode"):
        time.sleep(0.01)
        raise ValueError("bad image")
    assert times.percentile_ms("decode", 50) >= 9.0

"""Shared fixtures: hypothesis profile and a per-session solver cache directory."""

from __future__ import annotations

from hypothesis import settings

settings.register_profile("ci", max_examples=60, deadline=None)
settings.load_profile("ci")

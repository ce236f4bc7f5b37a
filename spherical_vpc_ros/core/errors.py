"""Typed errors raised by the core instead of letting NaN travel downstream."""

from __future__ import annotations


class GeometryError(ValueError):
    """An input cannot be mapped (non-finite, zero-length, at a pole, behind the camera)."""


class ConfigError(ValueError):
    """A settings value is out of its allowed range; the message names the field."""

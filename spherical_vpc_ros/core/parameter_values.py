"""Settings dataclasses from ROS-style parameter values, without ROS (nodes and bag replay)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any


def dataclass_from_values(cls: type, values: dict[str, Any], *, prefix: str = "") -> Any:
    """Build a settings dataclass from parameter values (validation is the class's own)."""
    kwargs = {}
    for f in fields(cls):
        key = f"{prefix}{f.name}"
        if key in values:
            value = values[key]
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


def flatten(nested: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'a': {'b': 1}} → {'a.b': 1}: a parameter file's nesting as dotted names."""
    out: dict[str, Any] = {}
    for key, value in nested.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out

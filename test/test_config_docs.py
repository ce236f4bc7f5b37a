"""Parameter files and the README stay true to the node schemas."""

from __future__ import annotations

from pathlib import Path

import yaml

from spherical_vpc_ros.nodes.vpc_avoider import NODE_SPECS
from spherical_vpc_ros.nodes.vpc_avoider_schema import (
    settings_from_parameters,
    vpc_parameter_specs,
)

REPO = Path(__file__).resolve().parents[1]


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def test_vpc_yaml_has_exactly_the_schema_with_a_comment_each():
    path = REPO / "config" / "vpc_avoider.yaml"
    data = yaml.safe_load(path.read_text())
    values = _flatten(data["vpc_avoider"]["ros__parameters"])
    schema = {s.name for s in [*NODE_SPECS, *vpc_parameter_specs()]}
    assert set(values) == schema
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped and not stripped.startswith("#") and not stripped.endswith(":"):
            assert lines[i - 1].strip().startswith("#"), f"no comment above {stripped!r}"
    vpc_values = {k: v for k, v in values.items() if "." in k}
    settings_from_parameters(vpc_values)  # the shipped file is valid


def test_readme_documents_every_parameter():
    readme = (REPO / "README.md").read_text()
    missing = [
        s.name for s in [*NODE_SPECS, *vpc_parameter_specs()] if f"`{s.name}`" not in readme
    ]
    assert not missing

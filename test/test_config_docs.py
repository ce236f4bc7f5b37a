"""Parameter files and docs/parameters.md stay true to the node schemas."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from spherical_vpc_ros.core.parameter_values import flatten
from spherical_vpc_ros.nodes.schemas import node_schemas, readme_with_tables, render_yaml
from spherical_vpc_ros.nodes.vpc_avoider_schema import settings_from_parameters

REPO = Path(__file__).resolve().parents[1]
SCHEMAS = node_schemas()


@pytest.mark.parametrize("node", sorted(SCHEMAS))
def test_parameter_file_is_generated_from_the_schema(node):
    path = REPO / "config" / f"{node}.yaml"
    assert path.read_text() == render_yaml(node, SCHEMAS[node]), (
        f"{path} drifted: run python -m spherical_vpc_ros.nodes.schemas config"
    )
    values = flatten(yaml.safe_load(path.read_text())[node]["ros__parameters"])
    assert set(values) == {s.name for s in SCHEMAS[node]}
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped and not stripped.startswith("#") and not stripped.endswith(":"):
            assert lines[i - 1].strip().startswith("#"), f"no comment above {stripped!r}"


def test_shipped_vpc_file_is_valid():
    data = yaml.safe_load((REPO / "config" / "vpc_avoider.yaml").read_text())
    values = flatten(data["vpc_avoider"]["ros__parameters"])
    settings_from_parameters({k: v for k, v in values.items() if "." in k})


def test_readme_documents_every_parameter():
    readme = (REPO / "docs" / "parameters.md").read_text()
    missing = [
        f"{node}: {s.name}"
        for node, specs in SCHEMAS.items()
        for s in specs
        if f"`{s.name}`" not in readme
    ]
    assert not missing


def test_readme_parameter_tables_are_generated_from_the_schemas():
    readme = (REPO / "docs" / "parameters.md").read_text()
    assert readme == readme_with_tables(readme), (
        "README parameter tables drifted: run "
        "python -m spherical_vpc_ros.nodes.schemas --readme docs/parameters.md"
    )

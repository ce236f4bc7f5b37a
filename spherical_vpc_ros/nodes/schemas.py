"""Every node's parameter schema in one place, and the YAML files generated from them.

``python -m spherical_vpc_ros.nodes.schemas config/`` rewrites ``config/<node>.yaml`` (one
comment line per parameter); a test fails if a committed file differs from the schema.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from spherical_vpc_ros.nodes import (
    bag_recorder,
    feature_detector,
    lateral_controller,
    mavlink_bridge,
    sim_node,
    sphere_projector,
    state_estimator,
    vpc_avoider,
)
from spherical_vpc_ros.nodes.params import ParamSpec
from spherical_vpc_ros.nodes.vpc_avoider_schema import vpc_parameter_specs


def node_schemas() -> dict[str, list[ParamSpec]]:
    """node name → its parameters."""
    return {
        "sim": sim_node.SPECS,
        "state_estimator": [*state_estimator.NODE_SPECS, *state_estimator.estimator_specs()],
        "feature_detector": [*feature_detector.NODE_SPECS, *feature_detector.detector_specs()],
        "sphere_projector": sphere_projector.SPECS,
        "vpc_avoider": [*vpc_avoider.NODE_SPECS, *vpc_parameter_specs()],
        "lateral_controller": [*lateral_controller.NODE_SPECS, *lateral_controller.lqri_specs()],
        "bag_recorder": bag_recorder.SPECS,
        "mavlink_bridge": mavlink_bridge.SPECS,
    }


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(round(value, 9))
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    return str(value)


def render_yaml(node: str, specs: list[ParamSpec]) -> str:
    """ROS 2 parameter file text for ``node``: nested by dotted names, a comment each."""
    lines = [
        f"# Parameters of the {node} node (ROS 2 form). Units SI, angles in radians.",
        f"# ros2 run spherical_vpc_ros <executable> --ros-args --params-file {node}.yaml",
        "# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas",
        f"{node}:",
        "  ros__parameters:",
    ]
    open_section = None
    for spec in sorted(specs, key=lambda s: ("." in s.name, s.name.split(".")[0])):
        section, _, name = spec.name.rpartition(".")
        if section != open_section and section:
            lines.append(f"    {section}:")
            open_section = section
        indent = "      " if section else "    "
        unit = f" [{spec.unit}]" if spec.unit else ""
        rng = f" (range {spec.minimum:g} … {spec.maximum:g})" if spec.minimum is not None else ""
        read_only = (
            " (read-only)" if spec.read_only and "read-only" not in spec.description else ""
        )
        lines.append(f"{indent}# {spec.description}{unit}{rng}{read_only}")
        lines.append(f"{indent}{name}: {_yaml_value(spec.default)}")
    return "\n".join(lines) + "\n"


def _markdown_value(value: Any) -> str:
    if isinstance(value, str):
        return f"`{value}`"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return (
            "["
            + ", ".join(repr(v) if isinstance(v, str) else _markdown_value(v) for v in value)
            + "]"
        )
    return str(value)


def render_markdown(specs: list[ParamSpec]) -> str:
    """The README's parameter table of one node."""
    rows = ["| parameter | default | unit | range | description |", "|---|---|---|---|---|"]
    for spec in specs:
        rng = f"[{spec.minimum:g}, {spec.maximum:g}]" if spec.minimum is not None else ""
        read_only = " **read-only**" if spec.read_only else ""
        rows.append(
            f"| `{spec.name}` | {_markdown_value(spec.default)} | {spec.unit} | {rng} | "
            f"{spec.description}{read_only} |"
        )
    return "\n".join(rows) + "\n"


def readme_with_tables(readme: str) -> str:
    """``readme`` with the table under each ``## `node` `` heading (any level) regenerated."""
    lines = readme.splitlines(keepends=True)
    out: list[str] = []
    i = 0
    schemas = node_schemas()
    while i < len(lines):
        out.append(lines[i])
        heading = lines[i]
        node = heading.split("`")[1] if heading.lstrip("#").startswith(" `") else None
        i += 1
        if node in schemas:
            while i < len(lines) and not lines[i].startswith("|"):  # blank line(s)
                out.append(lines[i])
                i += 1
            while i < len(lines) and lines[i].startswith("|"):  # the old table
                i += 1
            out.append(render_markdown(schemas[node]))
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    """Write every node's YAML into the given directory (default ``config``) and, with
    ``--readme FILE`` (docs/parameters.md), regenerate the parameter tables in that page."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--readme"]:
        path = Path(args[1])
        path.write_text(readme_with_tables(path.read_text(encoding="utf-8")), encoding="utf-8")
        print(f"wrote the parameter tables of {path}")
        return 0
    out = Path(args[0] if args else "config")
    for node, specs in node_schemas().items():
        (out / f"{node}.yaml").write_text(render_yaml(node, specs), encoding="utf-8")
        print(f"wrote {out / f'{node}.yaml'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

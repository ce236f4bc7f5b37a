"""The ROS-free layers must not import rclpy or any *_msgs package."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "spherical_vpc_ros"
ROS_FREE = ["core", "sim", "bag"]


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def _is_ros(module: str) -> bool:
    return module in {"rclpy", "rosidl_runtime_py", "builtin_interfaces"} or module.endswith(
        "_msgs"
    )


@pytest.mark.parametrize("layer", ROS_FREE)
def test_layer_is_ros_free(layer):
    files = sorted((PACKAGE / layer).rglob("*.py"))
    if layer in ("core", "sim"):
        assert files, f"{layer} has no modules"
    offenders = {
        str(f.relative_to(PACKAGE)): sorted(m for m in _imported_modules(f) if _is_ros(m))
        for f in files
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"ROS imports in a ROS-free layer: {offenders}"


def test_detector_catches_a_ros_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import rclpy\nfrom geometry_msgs.msg import Pose\n")
    assert {m for m in _imported_modules(bad) if _is_ros(m)} == {"rclpy", "geometry_msgs"}

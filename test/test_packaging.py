"""Packaging that installs on a ROS 2 Jazzy machine: rosdep keys, version ranges, min pins."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET

from packaging.requirements import Requirement
from ros_helpers import REPO

#: Non-ROS rosdep keys as ros/rosdistro rosdep/python.yaml defines them for Ubuntu noble
#: (checked at rosdistro commit 000730dc5f916eb05b15d3f183bd1c17bf1b4722). Not listed there,
#: so never to be used here: python3-casadi-pip, python3-control-pip, python3-mcap-pip,
#: python3-rosbags-pip, python3-dask, python3-pyarrow-pip, python3-pymavlink; python3-numba
#: stops at focal.
ROSDEP_KEYS_ON_NOBLE = {
    "python3-numpy",
    "python3-scipy",
    "python3-opencv",
    "python3-yaml",
    "python3-matplotlib",
    "python3-tqdm",
    "python3-pytest",
    "python3-hypothesis",
    "python3-filterpy-pip",
    "casadi-pip",
    "python-control-pip",
}
#: ROS 2 Jazzy packages (resolved by rosdep from the distribution, not python.yaml).
ROS_PACKAGES = {
    "rclpy",
    "launch",
    "launch_ros",
    "builtin_interfaces",
    "std_msgs",
    "std_srvs",
    "lifecycle_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "nav_msgs",
    "visualization_msgs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "rcl_interfaces",
    "ament_index_python",
}


def _depends() -> dict[str, list[str]]:
    root = ET.parse(REPO / "package.xml").getroot()
    out: dict[str, list[str]] = {}
    for element in root:
        if element.tag.endswith("depend"):
            out.setdefault(element.tag, []).append(element.text or "")
    return out


def test_every_package_xml_key_is_a_ros_package_or_a_real_rosdep_key():
    keys = [k for values in _depends().values() for k in values]
    unknown = [k for k in keys if k not in ROS_PACKAGES | ROSDEP_KEYS_ON_NOBLE]
    assert unknown == []
    assert {"launch", "launch_ros", "std_srvs", "lifecycle_msgs"} <= set(_depends()["exec_depend"])


def test_every_message_package_the_code_imports_is_an_exec_depend():
    imported = set()
    for path in (REPO / "spherical_vpc_ros").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                top = node.module.split(".")[0]
                if top.endswith(("_msgs", "_srvs")) or top in ("rclpy", "launch", "launch_ros"):
                    imported.add(top)
    launch_file = (REPO / "launch" / "avoidance_demo.launch.py").read_text()
    imported |= {"launch", "launch_ros"} if "launch_ros" in launch_file else set()
    assert imported <= set(_depends()["exec_depend"]), imported - set(_depends()["exec_depend"])


def _setup_requirements() -> list[Requirement]:
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == (
            "RUNTIME_REQUIRES"
        ):
            return [Requirement(ast.literal_eval(e)) for e in node.value.elts]  # type: ignore[attr-defined]
    raise AssertionError("setup.py has no RUNTIME_REQUIRES")


def _pins(name: str) -> dict[str, str]:
    pins = {}
    for line in (REPO / name).read_text().splitlines():
        line = line.split("#")[0].strip()
        if "==" in line:
            package, version = line.split("==")
            pins[package.lower().split("[")[0]] = version
    return pins


def test_setup_ranges_admit_the_min_pins_the_apt_versions_and_the_pinned_versions():
    ranges = _setup_requirements()
    minimum, pinned = _pins("requirements-min.txt"), _pins("requirements.txt")
    noble_apt = {"numpy": "1.26.4", "scipy": "1.11.4", "pyyaml": "6.0.1", "matplotlib": "3.6.3"}
    for requirement in ranges:
        name = requirement.name.lower()
        assert name in minimum, f"{name} has no minimum pin in requirements-min.txt"
        # the lower bound is what test-min tests, and the pinned venv is inside the range
        assert requirement.specifier.contains(minimum[name]), (name, minimum[name])
        assert requirement.specifier.contains(pinned[name]), (name, pinned[name])
        lower = [s.version for s in requirement.specifier if s.operator == ">="]
        assert lower == [minimum[name]], (name, lower)
        if name in noble_apt:
            assert requirement.specifier.contains(noble_apt[name])


def test_min_pins_cover_every_runtime_requirement_and_opencv_is_the_noble_one():
    minimum = _pins("requirements-min.txt")
    assert minimum["opencv-python-headless"].startswith("4.6.0")
    assert set(minimum) - {"opencv-python-headless"} == {
        r.name.lower() for r in _setup_requirements()
    }

"""The ROS 2 launch file builds its nodes from the graph description (launch stubbed: this
machine has no `launch` package; the stubs record what the file asks launch to start)."""

from __future__ import annotations

import importlib.util
import sys
import types

import pytest
from ros_helpers import REPO


class _Configuration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


def _load_launch_file(monkeypatch):
    started: list[dict] = []
    launch = types.ModuleType("launch")
    launch.LaunchDescription = list
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = lambda name, **kw: (name, kw.get("default_value"))
    actions.OpaqueFunction = lambda function: function
    substitutions = types.ModuleType("launch.substitutions")
    substitutions.LaunchConfiguration = _Configuration
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = lambda **kw: started.append(kw) or kw
    for name, module in {
        "launch": launch,
        "launch.actions": actions,
        "launch.substitutions": substitutions,
        "launch_ros": launch_ros,
        "launch_ros.actions": ros_actions,
    }.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(
        "avoidance_demo_launch", REPO / "launch" / "avoidance_demo.launch.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, started


def _context(description, **given):
    defaults = {name: default for name, default in description[:-1]}
    return {**defaults, **given}


def test_sim_false_profile_mavros_starts_the_five_nodes_on_wall_time(monkeypatch, tmp_path):
    module, started = _load_launch_file(monkeypatch)
    description = module.generate_launch_description()
    run = description[-1]
    run(_context(description, sim="false", profile="mavros", record="false", out=str(tmp_path)))
    names = [n["name"] for n in started]
    assert names == [
        "state_estimator",
        "feature_detector",
        "sphere_projector",
        "vpc_avoider",
        "lateral_controller",
    ]
    for node in started:
        assert node["parameters"][-1]["use_sim_time"] is False
        assert any(p.endswith("profiles/mavros.yaml") for p in node["parameters"][:-1])
    remaps = dict(started[3]["remappings"])
    assert remaps["autopilot/velocity_setpoint"] == "/mavros/setpoint_velocity/cmd_vel"


def test_the_default_is_the_simulated_demo_and_a_profile_needs_sim_false(monkeypatch, tmp_path):
    module, started = _load_launch_file(monkeypatch)
    description = module.generate_launch_description()
    run = description[-1]
    run(_context(description, record="false", out=str(tmp_path)))
    assert started[0]["name"] == "sim" and started[1]["parameters"][-1]["use_sim_time"] is True
    with pytest.raises(RuntimeError, match="sim:=false"):
        run(_context(description, profile="mavros", out=str(tmp_path)))

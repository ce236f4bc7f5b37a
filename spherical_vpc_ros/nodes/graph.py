"""The node graph description (``config/graph.yaml``) turned into process command lines.

Shared by the project launcher (:mod:`.launcher`) and the ROS 2 launch file, so both start
the same nodes with the same parameter files, remaps and sim-time setting.
"""

from __future__ import annotations

import sys
from collections.abc import MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from spherical_vpc_ros.core.vpc.settings import VpcSettings
from spherical_vpc_ros.sim.report import default_scenario_dir
from spherical_vpc_ros.sim.scenario import Scenario
from spherical_vpc_ros.sim.sensors import avoider_settings

FEATURE_TOPICS = {"virtual": "/sim/virtual_feature", "camera": "/camera/feature"}


def config_dir() -> Path:
    """The package's ``config`` directory (source tree or installed share)."""
    return default_scenario_dir().parent


def local_dds_environment(env: MutableMapping[str, str]) -> None:
    """What a graph on one machine needs in ``env``, where not set already: discovery
    kept to this host, and the package's FastDDS profile (shared-memory segments that hold
    a whole image: the default 512 KB would fragment 1280×720 frames)."""
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    profile = config_dir() / "fastdds_profile.xml"
    if profile.exists():
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))


@dataclass(frozen=True)
class NodeLaunch:
    """One node process."""

    name: str
    executable: str
    module: str
    params: tuple[Path, ...]
    remap: dict[str, str] = field(default_factory=dict)
    use_sim_time: bool = True
    overrides: dict[str, Any] = field(default_factory=dict)

    def ros_args(self) -> list[str]:
        """The ``--ros-args`` part, as ``ros2 run`` would pass it."""
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        for path in self.params:
            args += ["--params-file", str(path)]
        args += ["-p", f"use_sim_time:={'true' if self.use_sim_time else 'false'}"]
        for key, value in self.overrides.items():
            args += ["-p", f"{key}:={value}"]
        for source, target in self.remap.items():
            args += ["-r", f"{source}:={target}"]
        return args

    def command(self) -> list[str]:
        """Command line running the node module with this interpreter."""
        return [sys.executable, "-m", self.module, *self.ros_args()]


def scenario_vpc_parameters(settings: VpcSettings, path: Path) -> Path:
    """Write the scenario's VPC settings as a vpc_avoider parameter file (overrides)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"vpc_avoider": {"ros__parameters": settings.to_dict()}}))
    return path


def graph_description(graph_file: Path | None = None) -> dict[str, Any]:
    """config/graph.yaml (or ``graph_file``) as read."""
    return dict(yaml.safe_load((graph_file or config_dir() / "graph.yaml").read_text()))


def profile_names(graph_file: Path | None = None) -> list[str]:
    """The deployments the graph description names (``sim`` first)."""
    return list(graph_description(graph_file).get("profiles") or {"sim": {}})


def profile_nodes(
    profile: str, *, bag_dir: Path | None = None, graph_file: Path | None = None
) -> list[NodeLaunch]:
    """The processes of a deployment without the simulator (e.g. ``mavros``): the graph's
    nodes minus ``skip``, with the profile's sim time, parameter files and remaps."""
    config = config_dir()
    description = graph_description(graph_file)
    profiles = description.get("profiles") or {}
    if profile not in profiles or profile == "sim":
        raise ValueError(
            f"profile {profile!r}: onboard profiles are {sorted(set(profiles) - {'sim'})}"
        )
    spec = profiles[profile] or {}
    skip = set(spec.get("skip") or ())
    extra = tuple(config / p for p in spec.get("params") or ())
    entries = [e for e in description["nodes"] if e["name"] not in skip]
    if bag_dir is not None:
        entries.insert(0, description["record"])
    out = []
    for entry in entries:
        remap = dict(entry.get("remap") or {})
        remap.update((spec.get("remap") or {}).get(entry["name"]) or {})
        params = tuple(config / p for p in entry["params"] if "{" not in p) + extra
        overrides: dict[str, Any] = {}
        if entry["name"] == "bag_recorder":
            overrides = _recorder_overrides(entry, bag_dir)
        out.append(_launch(entry, params, remap, bool(spec.get("use_sim_time", True)), overrides))
    return out


def _launch(
    entry: dict[str, Any],
    params: tuple[Path, ...],
    remap: dict[str, str],
    use_sim_time: bool,
    overrides: dict[str, Any],
) -> NodeLaunch:
    """A graph.yaml node entry with its resolved parameter files, remaps and overrides."""
    return NodeLaunch(
        entry["name"], entry["executable"], entry["module"], params, remap, use_sim_time, overrides
    )


def _recorder_overrides(entry: dict[str, Any], bag_dir: Path | None) -> dict[str, Any]:
    typed = [f"{topic}:{msgtype}" for topic, msgtype in entry["topics"].items()]
    return {"output": str(bag_dir), "typed_topics": "[" + ",".join(f"'{t}'" for t in typed) + "]"}


def graph_nodes(
    scenario: Scenario,
    scenario_path: Path,
    work_dir: Path,
    *,
    bag_dir: Path | None,
    real_time_factor: float = 1.0,
    graph_file: Path | None = None,
) -> list[NodeLaunch]:
    """The processes to start for ``scenario`` (the recorder last, if ``bag_dir``)."""
    config = config_dir()
    description = graph_description(graph_file)
    vpc_file = scenario_vpc_parameters(  # with the camera's coverage (24a) filled in
        avoider_settings(scenario), work_dir / "params" / "vpc_avoider.scenario.yaml"
    )
    camera = scenario.sensor.rig[0]
    projector_file = work_dir / "params" / "sphere_projector.scenario.yaml"
    projector_file.write_text(
        yaml.safe_dump(
            {
                "sphere_projector": {
                    "ros__parameters": {
                        "mount": {
                            "azimuth": camera.mount_azimuth,
                            "elevation": camera.mount_elevation,
                        }
                    }
                }
            }
        )
    )
    substitutions = {
        "{feature_topic}": FEATURE_TOPICS[scenario.sensor.mode],
        "{scenario_vpc_params}": str(vpc_file),
    }

    def fill(text: str) -> str:
        for key, value in substitutions.items():
            text = text.replace(key, value)
        return text

    entries = list(description["nodes"])
    if bag_dir is not None:  # started first, so that it is subscribed before anything flies
        entries.insert(0, description["record"])
    out = []
    for entry in entries:
        params = tuple(Path(fill(p)) if fill(p) != p else config / p for p in entry["params"])
        overrides: dict[str, Any] = {}
        if entry["name"] == "sim":
            overrides = {
                "scenario": str(scenario_path),
                "real_time_factor": real_time_factor,
                "min_mocap_subscribers": 2 if bag_dir is not None else 1,
            }
        if entry["name"] == "sphere_projector":  # the mount of the camera the sim renders
            params = (*params, projector_file)
        if entry["name"] == "bag_recorder":
            overrides = _recorder_overrides(entry, bag_dir)
        remap = {k: fill(v) for k, v in (entry.get("remap") or {}).items()}
        out.append(_launch(entry, params, remap, bool(entry.get("use_sim_time", True)), overrides))
    return out

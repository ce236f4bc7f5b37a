"""Exact replay of a recorded ``vpc_avoider`` through the ROS-free core.

Every control step of the node publishes its provenance (``vpc/provenance``: the step
time and the header stamps of the state and feature it held) and, latched, the topics those
came from and the settings of each revision (``vpc/provenance_inputs``). Replay looks each
input up by its exact stamp, steps a fresh :class:`VpcAvoider` with exactly what the node
had, in the node's order, and compares every recorded command (``vpc/setpoint``,
``vpc/thrust``) with the one the core gives now. Unchanged code and settings reproduce
every command bit for bit; a change shows at its first affected step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from spherical_vpc_ros.bag.reader import messages, topic_counts
from spherical_vpc_ros.core.message_fields import (
    feature_from_vector,
    seconds_to_nanoseconds,
    stamp_nanoseconds,
    state_from_odometry_fields,
)
from spherical_vpc_ros.core.vpc.avoider import VpcAvoider
from spherical_vpc_ros.core.vpc.settings import VpcSettings

#: Order of the entries of one ``vpc/provenance`` message.
STEP, STEP_TIME_NS, STATE_NS, FEATURE_NS, REVISION = range(5)
#: Command components compared (names as in the report).
COMPONENTS = ("yaw_rate", "forward", "lateral", "v_down", "thrust")


class ReplayError(RuntimeError):
    """The bag cannot be replayed exactly (no provenance, inputs missing, ...)."""


@dataclass
class AvoiderReplay:
    """Outcome of an exact replay."""

    steps: int = 0  # control steps compared
    matched: int = 0  # within the tolerance on every component
    max_abs_diff: float = 0.0
    first_mismatch_step: int | None = None
    first_mismatch: dict[str, Any] = field(default_factory=dict)
    missing_inputs: int = 0  # provenance names a message the bag does not hold
    missing_commands: int = 0  # a step whose command the bag does not hold
    revisions: int = 1
    first_step_in_mode: dict[str, int] = field(default_factory=dict)  # as replayed
    state_topic: str = ""
    feature_topic: str = ""

    @property
    def match_fraction(self) -> float:
        """Fraction of the compared steps that reproduce the recorded command."""
        return self.matched / self.steps if self.steps else 0.0

    @property
    def ok(self) -> bool:
        """Every step reproduced and every input found."""
        return (
            self.steps > 0
            and self.matched == self.steps
            and self.missing_inputs == 0
            and self.missing_commands <= 1  # the last command may follow the bag's end
        )

    def summary_line(self) -> str:
        """The last line of the command-line report."""
        first = "none" if self.first_mismatch_step is None else str(self.first_mismatch_step)
        return (
            f"match_fraction={self.match_fraction:.6g} max_abs_diff={self.max_abs_diff:.3g} "
            f"first_mismatch_step={first}"
        )


def _one_topic(bag: Path, suffix: str, namespace: str | None) -> str:
    topics = [t for t in topic_counts(bag) if t.endswith(suffix)]
    if namespace is not None:
        topics = [t for t in topics if t == f"{namespace.rstrip('/')}/{suffix}"]
    if not topics:
        raise ReplayError(
            f"{bag}: no {suffix} topic; record vpc/provenance and vpc/provenance_inputs "
            "(the avoider publishes them) to replay exactly"
        )
    if len(topics) > 1:
        raise ReplayError(f"{bag}: several avoiders ({topics}); choose one with --namespace")
    return topics[0]


def _merged(recorded: dict[str, Any], overrides: dict[str, dict[str, Any]]) -> VpcSettings:
    sections = {name: dict(values) for name, values in recorded.items()}
    for name, values in overrides.items():
        sections.setdefault(name, {}).update(values)
    return VpcSettings.from_dict(sections)


def replay_avoider(
    bag: Path,
    overrides: dict[str, dict[str, Any]] | None = None,
    *,
    tolerance: float = 1e-9,
    namespace: str | None = None,
) -> AvoiderReplay:
    """Replay ``bag``'s avoider with its recorded settings, ``overrides`` applied on top
    (sections of vpc_avoider parameters, e.g. from :func:`overrides_from_files`)."""
    overrides = overrides or {}
    inputs_topic = _one_topic(bag, "vpc/provenance_inputs", namespace)
    base = inputs_topic[: -len("vpc/provenance_inputs")]
    revisions: dict[int, VpcSettings] = {}
    sources: dict[str, str] = {}
    for _, _, msg in messages(bag, [inputs_topic]):
        record = yaml.safe_load(msg.data)
        revisions[int(record["settings_revision"])] = _merged(record["settings"], overrides)
        sources = {"state": record["state_topic"], "feature": record["feature_topic"]}
    if not revisions:
        raise ReplayError(f"{bag}: {inputs_topic} holds no message")
    wanted = [sources["state"], sources["feature"], f"{base}vpc/provenance"]
    wanted += [f"{base}vpc/setpoint", f"{base}vpc/thrust"]
    states: dict[int, Any] = {}
    features: dict[int, Any] = {}
    setpoints: dict[int, Any] = {}
    thrusts: dict[int, float] = {}
    rows: list[list[int]] = []
    for topic, _, msg in messages(bag, wanted):
        if topic == sources["state"]:
            states[stamp_nanoseconds(msg.header.stamp)] = msg
        elif topic == sources["feature"]:
            features[stamp_nanoseconds(msg.header.stamp)] = msg
        elif topic.endswith("vpc/provenance"):
            rows.append([int(v) for v in msg.data])
        elif topic.endswith("vpc/setpoint"):
            setpoints[stamp_nanoseconds(msg.header.stamp)] = msg.twist
        else:
            thrusts[stamp_nanoseconds(msg.header.stamp)] = float(msg.wrench.force.z)
    rows.sort(key=lambda row: row[STEP])
    result = AvoiderReplay(
        revisions=len(revisions), state_topic=sources["state"], feature_topic=sources["feature"]
    )
    revision = min(revisions)
    settings = revisions[revision]
    avoider = VpcAvoider(settings)
    for row in rows:
        if row[REVISION] != revision and row[REVISION] in revisions:
            revision, settings = row[REVISION], revisions[row[REVISION]]
            avoider.settings = settings  # as the node applies a parameter change
            avoider.solver.update_settings(settings)
        now = row[STEP_TIME_NS] * 1e-9
        if row[STATE_NS] < 0:  # the node held: no (fresh) state
            command = (0.0, 0.0, 0.0, 0.0, settings.model.hover_thrust_n)
            mode = "held"
        else:
            state_msg = states.get(row[STATE_NS])
            feature_msg = features.get(row[FEATURE_NS]) if row[FEATURE_NS] >= 0 else None
            if state_msg is None or (row[FEATURE_NS] >= 0 and feature_msg is None):
                result.missing_inputs += 1
                continue
            state = replace(state_from_odometry_fields(state_msg), time_s=now)
            feature = feature_from_vector(feature_msg) if feature_msg is not None else None
            out = avoider.step(state, feature)
            mode = out.mode.value
            result.first_step_in_mode.setdefault(mode, row[STEP])
            command = (
                out.yaw_rate_cmd,
                out.forward_speed_ref,
                out.lateral_speed_ref,
                out.v_down_ref,
                out.thrust_n,
            )
        _compare(result, row[STEP], mode, command, setpoints, thrusts, now, tolerance)
    return result


def _compare(
    result: AvoiderReplay,
    step: int,
    mode: str,
    command: tuple[float, ...],
    setpoints: dict[int, Any],
    thrusts: dict[int, float],
    now: float,
    tolerance: float,
) -> None:
    stamp = seconds_to_nanoseconds(now)  # the command's stamp, as the node gives it
    twist, thrust = setpoints.get(stamp), thrusts.get(stamp)
    if twist is None or thrust is None:
        result.missing_commands += 1
        return
    recorded = (
        -twist.angular.z,
        twist.linear.x,
        -twist.linear.y,
        -twist.linear.z,
        thrust,
    )
    diffs = {
        name: abs(a - b) if math.isfinite(a) and math.isfinite(b) else math.inf
        for name, a, b in zip(COMPONENTS, command, recorded, strict=True)
    }
    worst = max(diffs.values())
    result.steps += 1
    result.max_abs_diff = max(result.max_abs_diff, worst)
    if worst <= tolerance:
        result.matched += 1
    elif result.first_mismatch_step is None:
        result.first_mismatch_step = step
        result.first_mismatch = {
            "time_s": now,
            "mode": mode,
            "component": max(diffs, key=lambda k: diffs[k]),
            "recorded": dict(zip(COMPONENTS, recorded, strict=True)),
            "replayed": dict(zip(COMPONENTS, command, strict=True)),
        }


def overrides_from_files(files: list[Path]) -> dict[str, dict[str, Any]]:
    """VPC sections of vpc_avoider parameter files (later files override earlier ones)."""
    sections: dict[str, dict[str, Any]] = {}
    for path in files:
        parameters = yaml.safe_load(path.read_text())["vpc_avoider"]["ros__parameters"]
        for section, values in parameters.items():
            if isinstance(values, dict):  # the VPC sections; node-level values are skipped
                sections.setdefault(section, {}).update(values)
    return sections

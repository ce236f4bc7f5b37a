"""The shipped RViz config and Foxglove layout name only topics the graph has."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import yaml
from ros_helpers import REPO

GRAPH = yaml.safe_load((REPO / "config" / "graph.yaml").read_text())


def _walk(value: Any) -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for key, item in value.items():
            yield key, item
            yield from _walk(item)
    elif isinstance(value, list):
        for item in value:
            yield from _walk(item)


def _rviz_topics() -> set[str]:
    config = yaml.safe_load((REPO / "config" / "rviz" / "demo.rviz").read_text())
    return {item["Value"] for key, item in _walk(config) if key == "Topic"}


def _foxglove_topics() -> set[str]:
    layout = json.loads((REPO / "config" / "foxglove" / "demo_layout.json").read_text())
    topics: set[str] = set()
    for key, item in _walk(layout):
        if key == "topics":
            topics |= set(item)
        elif key == "value" and isinstance(item, str) and item.startswith("/"):
            topics.add(item.split(".")[0])  # message path: /topic.field
        elif key == "imageTopic":
            topics.add(item)
    return topics


def test_every_topic_the_rviz_config_shows_is_in_the_graph():
    topics = _rviz_topics()
    assert {"/vpc/markers", "/sim/markers", "/vpc/predicted_path"} <= topics
    assert topics <= set(GRAPH["record"]["topics"]), topics - set(GRAPH["record"]["topics"])


def test_every_topic_the_foxglove_layout_shows_is_in_the_graph():
    topics = _foxglove_topics()
    assert {"/vpc/markers", "/vpc/cost", "/vpc/mode", "/sim/range"} <= topics
    assert topics <= set(GRAPH["record"]["topics"]), topics - set(GRAPH["record"]["topics"])


def test_the_foxglove_layout_panels_exist_in_the_layout_tree():
    layout = json.loads((REPO / "config" / "foxglove" / "demo_layout.json").read_text())
    placed = {
        v for k, v in _walk(layout["layout"]) if k in ("first", "second") and isinstance(v, str)
    }
    assert placed == set(layout["configById"])

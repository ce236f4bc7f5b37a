"""The one rosbags type store of the project: ROS 2 Jazzy's message definitions."""

from __future__ import annotations

from functools import cache

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore


@cache
def jazzy_typestore() -> Typestore:
    """The Jazzy type store, built once per process (CDR (de)serialisation, definitions)."""
    return get_typestore(Stores.ROS2_JAZZY)

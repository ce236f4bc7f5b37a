"""Shared fixtures: hypothesis profile; an rclpy context on this run's private DDS domain."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=60, deadline=None)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def ros_node():
    """A test-side rclpy node on the same private domain as the nodes under test."""
    from ros_helpers import DOMAIN_ID

    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy

    rclpy.init()
    node = rclpy.create_node("svpc_test_peer")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()

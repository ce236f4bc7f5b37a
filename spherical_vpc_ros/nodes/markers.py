"""RViz markers (visualization_msgs/Marker) from world-frame NED points of the core.

Every marker is in the world frame (ENU at the interface, REP-103), carries a lifetime so
that a marker nobody refreshes disappears by itself (a lost object, the end of AVOID),
and is identified by a namespace with id 0 so each refresh replaces the previous one.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from numpy.typing import ArrayLike
from rclpy.duration import Duration
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from spherical_vpc_ros.core.frames import ned_to_enu

Rgba = tuple[float, float, float, float]

BEARING_RGBA: Rgba = (1.0, 0.2, 0.1, 1.0)
PREDICTED_BEARING_RGBA: Rgba = (1.0, 0.6, 0.1, 0.6)
REFERENCE_RGBA: Rgba = (0.1, 0.8, 0.2, 0.8)
PATH_RGBA: Rgba = (0.1, 0.4, 1.0, 1.0)
SAFETY_RGBA: Rgba = (1.0, 0.0, 0.0, 0.25)
OBJECT_RGBA: Rgba = (0.2, 0.2, 0.2, 1.0)


def _point_enu(position_ned: ArrayLike) -> Point:
    x, y, z = (float(v) for v in ned_to_enu(np.asarray(position_ned, dtype=np.float64)))
    return Point(x=x, y=y, z=z)


def _marker(
    kind: int, namespace: str, stamp: Time, frame_id: str, rgba: Rgba, lifetime_s: float
) -> Marker:
    marker = Marker()
    marker.header.stamp, marker.header.frame_id = stamp, frame_id
    marker.ns, marker.id, marker.type, marker.action = namespace, 0, kind, Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    marker.lifetime = Duration(seconds=lifetime_s).to_msg()
    return marker


def arrow(
    namespace: str,
    start_ned: ArrayLike,
    end_ned: ArrayLike,
    stamp: Time,
    frame_id: str,
    rgba: Rgba,
    lifetime_s: float,
    shaft_diameter_m: float = 0.02,
) -> Marker:
    """An ARROW from ``start_ned`` to ``end_ned``."""
    marker = _marker(Marker.ARROW, namespace, stamp, frame_id, rgba, lifetime_s)
    marker.points = [_point_enu(start_ned), _point_enu(end_ned)]
    marker.scale.x = shaft_diameter_m
    marker.scale.y = 2.5 * shaft_diameter_m  # head diameter
    marker.scale.z = 5.0 * shaft_diameter_m  # head length
    return marker


def line_strip(
    namespace: str,
    points_ned: Iterable[ArrayLike],
    stamp: Time,
    frame_id: str,
    rgba: Rgba,
    lifetime_s: float,
    width_m: float = 0.02,
) -> Marker:
    """A LINE_STRIP through ``points_ned``."""
    marker = _marker(Marker.LINE_STRIP, namespace, stamp, frame_id, rgba, lifetime_s)
    marker.points = [_point_enu(p) for p in points_ned]
    marker.scale.x = width_m
    return marker


def sphere(
    namespace: str,
    center_ned: ArrayLike,
    diameter_m: float,
    stamp: Time,
    frame_id: str,
    rgba: Rgba,
    lifetime_s: float,
) -> Marker:
    """A SPHERE of ``diameter_m`` at ``center_ned``."""
    marker = _marker(Marker.SPHERE, namespace, stamp, frame_id, rgba, lifetime_s)
    marker.pose.position = _point_enu(center_ned)
    marker.scale.x = marker.scale.y = marker.scale.z = diameter_m
    return marker

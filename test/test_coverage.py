"""Sensor coverage boxes of a camera rig (core.coverage) and the visibility of the encounter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_vpc_ros.core.camera import CameraModel, mount_rotation
from spherical_vpc_ros.core.coverage import (
    CoverageBox,
    box_for,
    boxes_from_flat,
    camera_box,
    flat_from_boxes,
    rig_coverage,
)
from spherical_vpc_ros.core.errors import ConfigError
from spherical_vpc_ros.core.sphere import features_to_bearing

DEG = math.radians


def test_a_level_pinhole_box_follows_the_pinhole_formula():
    """Image columns of a level pinhole camera are lines of constant azimuth, so the box is
    ±hfov/2 wide; at azimuth w the image edge sits atan(tan(vfov/2)·cos w) off the horizon."""
    camera = CameraModel.pinhole(640, 480, DEG(90.0), R_body_cam=mount_rotation(0.0))
    box = camera_box(camera, margin=0.0)
    assert box is not None
    w = DEG(45.0)
    h = math.atan(0.75 * math.cos(w))  # tan(vfov/2) = (480/2)/f, f = 320 px
    assert box.gamma_min == pytest.approx(-w, abs=1e-9)
    assert box.gamma_max == pytest.approx(w, abs=1e-9)
    assert box.sigma_min == pytest.approx(math.pi / 2 - h, abs=DEG(0.1))
    assert box.sigma_max == pytest.approx(math.pi / 2 + h, abs=DEG(0.1))
    with_margin = camera_box(camera, margin=DEG(8.0))
    assert with_margin is not None
    assert with_margin.gamma_max == pytest.approx(w - DEG(8.0), abs=1e-9)


@pytest.mark.parametrize(
    "camera",
    [
        CameraModel.pinhole(640, 480, DEG(70.0), R_body_cam=mount_rotation(DEG(135.0), DEG(10.0))),
        CameraModel.fisheye(1280, 1024, DEG(200.0), R_body_cam=mount_rotation(DEG(-60.0))),
    ],
    ids=["pinhole_aft_right_tilted", "fisheye_200"],
)
def test_every_point_of_a_box_is_imaged(camera):
    box = camera_box(camera, margin=0.0)
    assert box is not None
    rng = np.random.default_rng(4)
    sigma = rng.uniform(box.sigma_min, box.sigma_max, 2000)
    gamma = rng.uniform(box.gamma_min, box.gamma_max, 2000)
    seen = camera.project_body(features_to_bearing(np.column_stack([sigma, gamma]))).valid
    assert seen.all()
    # and the box is not trivially small: a few degrees beyond it the camera stops seeing.
    outside = features_to_bearing([[math.pi / 2, box.gamma_max + DEG(4.0)]])
    assert not camera.project_body(outside).valid[0] or box.gamma_max - box.gamma_min > DEG(170)


def test_front_and_rear_fisheyes_cover_every_azimuth_but_two_narrow_cameras_do_not():
    fisheyes = [
        CameraModel.fisheye(1280, 1024, DEG(200.0), R_body_cam=mount_rotation(a))
        for a in (0.0, math.pi)
    ]
    (merged,) = rig_coverage(fisheyes)
    assert merged.full_circle
    assert merged.contains(DEG(90.0), DEG(179.0)) and merged.contains(DEG(90.0), DEG(91.0))
    narrow = [
        CameraModel.pinhole(640, 480, DEG(90.0), R_body_cam=mount_rotation(a))
        for a in (0.0, math.pi)
    ]
    front, rear = sorted(rig_coverage(narrow), key=lambda b: abs(b.gamma_min))
    assert not front.full_circle and not rear.full_circle
    assert rear.contains(DEG(90.0), DEG(-175.0)) and not front.contains(DEG(90.0), DEG(90.0))


def test_a_box_across_the_back_contains_clips_and_measures_on_the_circle():
    rear = CoverageBox(DEG(60.0), DEG(120.0), DEG(135.0), DEG(225.0))
    assert rear.contains(DEG(90.0), DEG(-170.0))  # −170° is 190° on the box's arc
    assert not rear.contains(DEG(90.0), DEG(100.0))
    sigma, gamma = rear.clip(DEG(30.0), DEG(100.0))
    assert (sigma, gamma) == pytest.approx((DEG(60.0), DEG(135.0)))  # nearer end
    assert rear.clip(DEG(90.0), DEG(-100.0))[1] == pytest.approx(DEG(225.0))
    assert rear.depth(DEG(90.0), DEG(180.0)) == pytest.approx(DEG(30.0))
    assert rear.depth(DEG(90.0), DEG(130.0)) == pytest.approx(-DEG(5.0))
    front = CoverageBox(DEG(60.0), DEG(120.0), DEG(-40.0), DEG(40.0))
    assert box_for([front, rear], DEG(90.0), DEG(-160.0)) is rear
    assert box_for([front, rear], DEG(90.0), DEG(60.0)) is front  # nearest
    assert box_for([], 1.0, 0.0) is None


@pytest.mark.parametrize(
    ("sigma_deg", "gamma_deg", "side"),
    [
        (90.0, 35.0, 1),  # 5° from γ_max, 30° from either σ edge
        (90.0, -38.0, -1),  # 2° from γ_min
        (90.0, 47.0, 1),  # beyond γ_max
        (90.0, -175.0, -1),  # beyond the arc, nearer γ_min (135° away, γ_max 140°)
        (62.0, 30.0, 0),  # 2° from σ_min, 10° from γ_max: a σ edge
        (125.0, 38.0, 0),  # beyond σ_max by 5°, 2° inside γ_max
        (90.0, 15.0, 1),  # 25° from γ_max, 30° from the σ edges
        (90.0, 0.0, 0),  # the middle: nearer the σ edges (30° vs 40°)
    ],
)
def test_the_nearest_edge_of_a_box_in_azimuth(sigma_deg, gamma_deg, side):
    front = CoverageBox(DEG(60.0), DEG(120.0), DEG(-40.0), DEG(40.0))
    assert front.azimuth_edge_side(DEG(sigma_deg), DEG(gamma_deg)) == side
    ring = CoverageBox(DEG(60.0), DEG(120.0), -math.pi, math.pi)
    assert ring.azimuth_edge_side(DEG(sigma_deg), DEG(gamma_deg)) == 0  # every azimuth


def test_flat_form_round_trips_and_refuses_bad_boxes():
    boxes = (CoverageBox(0.5, 2.5, -1.0, 1.0), CoverageBox(1.0, 2.0, 2.0, 4.0))
    assert boxes_from_flat(flat_from_boxes(boxes)) == boxes
    for bad in ([0.5, 2.5, -1.0], [2.5, 0.5, -1.0, 1.0], [0.5, 2.5, 1.0, -1.0], [0, 4, 0, 1]):
        with pytest.raises(ConfigError):
            boxes_from_flat(bad)

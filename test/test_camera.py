"""Pixel ↔ bearing for real cameras, the mount, and the paper's approximation (1)–(2)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from spherical_vpc_ros.core.angles import angle_diff
from spherical_vpc_ros.core.camera import CameraModel, mount_rotation, paper_pixel_to_features
from spherical_vpc_ros.core.derotation import level_features_to_pixel, pixel_to_level_features
from spherical_vpc_ros.core.errors import GeometryError
from spherical_vpc_ros.core.sphere import bearing_to_features

K = np.array([[420.0, 0.0, 322.5], [0.0, 418.0, 238.0], [0.0, 0.0, 1.0]])
PLUMB_BOB = CameraModel(
    640,
    480,
    K,
    np.array([-0.28, 0.09, 0.001, -0.0005, -0.01]),
    "plumb_bob",
    mount_rotation(3 * math.pi / 4),
)
FISHEYE = CameraModel(
    640,
    480,
    K,
    np.array([0.05, -0.01, 0.003, -0.0008]),
    "equidistant",
    mount_rotation(3 * math.pi / 4, 0.1, 0.05),
)


def _grid(camera, margin=30, n=9):
    u = np.linspace(margin, camera.width - margin, n)
    v = np.linspace(margin, camera.height - margin, n)
    return np.array([[a, b] for a in u for b in v])


@pytest.mark.parametrize("camera", [PLUMB_BOB, FISHEYE], ids=["plumb_bob", "equidistant"])
def test_pixel_sphere_pixel_round_trip(camera):
    pixels = _grid(camera)
    bearings = camera.pixel_to_bearing_body(pixels)
    assert np.allclose(np.linalg.norm(bearings, axis=1), 1.0)
    back = camera.project_body(bearings)
    assert back.valid.all()
    assert np.abs(back.pixels - pixels).max() < 1e-6


@pytest.mark.parametrize("camera", [PLUMB_BOB, FISHEYE], ids=["plumb_bob", "equidistant"])
def test_projection_agrees_with_opencv(camera):
    rng = np.random.default_rng(3)
    rays_cam = np.column_stack([rng.uniform(-0.5, 0.5, (50, 2)), np.ones(50)])
    ours = camera.project_camera(rays_cam)
    zero = np.zeros(3)
    if camera.model == "equidistant":
        ref, _ = cv2.fisheye.projectPoints(
            rays_cam.reshape(-1, 1, 3), zero, zero, camera.K, camera.distortion
        )
    else:
        ref, _ = cv2.projectPoints(rays_cam, zero, zero, camera.K, camera.distortion)
    ok = ours.valid
    assert ok.sum() > 10
    assert np.allclose(ours.pixels[ok], ref.reshape(-1, 2)[ok], atol=1e-9)


def test_mount_points_optical_axis_at_azimuth():
    for azimuth in (0.0, math.pi / 2, 3 * math.pi / 4, -2.0):
        R = mount_rotation(azimuth)
        s = bearing_to_features(R @ [0, 0, 1])
        assert s[0] == pytest.approx(math.pi / 2)
        assert float(angle_diff(s[1], azimuth)) == pytest.approx(0.0, abs=1e-12)
        # Image right is towards increasing azimuth, image down towards body +z (down).
        assert bearing_to_features(R @ [0.1, 0, 1])[1] > s[1] - 1e-12 or azimuth > 3
        assert np.allclose(R @ [0, 1, 0], [0, 0, 1])
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)


def test_points_behind_or_outside_are_invalid_not_nan():
    camera = CameraModel.pinhole(640, 480, math.radians(90))
    result = camera.project_body([[1, 0, 0], [-1, 0, 0], [1, 5, 0]])
    assert result.valid.tolist() == [True, False, False]
    with pytest.raises(GeometryError):
        camera.pixel_to_bearing_body([[-5, 10]])
    with pytest.raises(GeometryError):
        camera.pixel_to_bearing_body([[np.nan, 10]])


def test_bad_camera_parameters_raise():
    with pytest.raises(GeometryError):
        CameraModel(640, 480, K, np.zeros(3), "plumb_bob")
    with pytest.raises(GeometryError):
        CameraModel(640, 480, K, np.zeros(5), "kannala")  # type: ignore[arg-type]
    with pytest.raises(GeometryError):
        CameraModel(0, 480, K)


def test_paper_approximation_is_first_order_near_centre_and_diverges_off_axis():
    """Eqs. (1)–(2) vs the exact mapping: error grows like the offset cubed (2nd order in
    angle), so the approximation is good near the centre and wrong near the corners."""
    camera = CameraModel.pinhole(
        640, 480, math.radians(90), R_body_cam=mount_rotation(3 * math.pi / 4)
    )
    f, w, h = camera.focal_px, camera.width, camera.height
    errors = []
    offsets = [2, 8, 32, 128, 230]
    for d in offsets:
        pixel = np.array([[w / 2 + d, h / 2 + d]])
        exact = pixel_to_level_features(camera, pixel, 0.0, 0.0)[0]
        approx = paper_pixel_to_features(
            pixel, focal_px=f, width=w, height=h, mount_azimuth=3 * math.pi / 4
        )[0]
        err = max(abs(exact[0] - approx[0]), abs(float(angle_diff(exact[1], approx[1]))))
        errors.append(err)
    errors = np.array(errors)
    # First-order agreement: the error is o(offset/f) near the centre.
    assert errors[0] < 1e-6 and errors[1] < 1e-4
    assert np.all(errors[:-1] / (np.array(offsets[:-1]) / f) < 0.2)
    # ... and second-order growth: quadrupling the offset multiplies the error by ≳ 16.
    assert errors[2] / errors[1] > 12
    assert errors[-1] > math.radians(2)  # corners: several degrees off


@pytest.mark.parametrize("camera", [PLUMB_BOB, FISHEYE], ids=["plumb_bob", "equidistant"])
def test_level_features_round_trip_with_attitude(camera):
    pixels = _grid(camera, margin=60, n=5)
    roll, pitch = 0.12, -0.08
    features = pixel_to_level_features(camera, pixels, roll, pitch)
    back = level_features_to_pixel(camera, features, roll, pitch)
    assert back.valid.all()
    assert np.abs(back.pixels - pixels).max() < 1e-6


def test_fisheye_back_projection_agrees_with_opencv_inside_the_hemisphere():
    """cv2.fisheye is an independent oracle wherever it applies (θ < 90°)."""
    pixels = _grid(FISHEYE, margin=20, n=7)
    ours = FISHEYE.pixel_to_bearing_camera(pixels)
    normalized = cv2.fisheye.undistortPoints(
        pixels.reshape(-1, 1, 2), FISHEYE.K, FISHEYE.distortion
    ).reshape(-1, 2)
    ref = np.column_stack([normalized, np.ones(len(normalized))])
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    assert np.abs(ours - ref).max() < 1e-9


def test_a_200_degree_fisheye_sees_behind_its_image_plane():
    """Equidistant r = f·θ written out: a ray 100° off the axis lands f·100° from the centre,
    at the image edge, and comes back as the same ray."""
    camera = CameraModel.fisheye(1280, 720, math.radians(200.0))
    f = camera.K[0, 0]
    theta = math.radians(99.0)
    ray = np.array([[math.sin(theta), 0.0, math.cos(theta)]])  # z < 0: behind the plane
    projection = camera.project_camera(ray)
    assert projection.valid[0]
    assert projection.pixels[0, 0] == pytest.approx(640.0 + f * theta, abs=1e-9)
    assert projection.pixels[0, 1] == pytest.approx(360.0, abs=1e-9)
    back = camera.pixel_to_bearing_camera(projection.pixels)
    assert np.abs(back - ray).max() < 1e-9
    # Beyond the image edge (here 100° horizontally): not visible.
    beyond = np.array([[math.sin(math.radians(101)), 0.0, math.cos(math.radians(101))]])
    assert not camera.project_camera(beyond).valid[0]
    # Straight behind (180° off the axis) is outside any lens modelled here.
    assert not camera.project_camera([[0.0, 0.0, -1.0]]).valid[0]


def test_fisheye_distortion_round_trip_far_off_axis():
    camera = CameraModel.fisheye(
        1000, 1000, math.radians(190.0), distortion=(-0.02, 0.002, -0.0002, 0.0)
    )
    radius, angle = np.meshgrid(np.linspace(0.0, 495.0, 12), np.linspace(0, 2 * np.pi, 13))
    pixels = 500.0 + np.column_stack(
        [(radius * np.cos(angle)).ravel(), (radius * np.sin(angle)).ravel()]
    )
    rays = camera.pixel_to_bearing_camera(pixels)
    assert (rays[:, 2] < 0).any()  # some pixels look behind the image plane
    back = camera.project_camera(rays)
    assert back.valid.all()
    assert np.abs(back.pixels - pixels).max() < 1e-6

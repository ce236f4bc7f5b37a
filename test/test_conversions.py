"""Message ↔ numpy conversions at the node boundary (rclpy messages, no DDS)."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from spherical_vpc_ros.nodes.conversions import (
    array_to_image,
    image_from_cdr,
    image_to_array,
    seconds_to_stamp,
)


@pytest.mark.parametrize(
    ("encoding", "shape", "dtype"),
    [
        ("mono8", (48, 64), np.uint8),
        ("mono16", (48, 64), np.uint16),
        ("bgr8", (48, 64, 3), np.uint8),
        ("32FC1", (48, 64), np.float32),
    ],
)
def test_raw_image_decodes_like_rclpy(encoding, shape, dtype):
    rng = np.random.default_rng(3)
    pixels = (rng.random(shape) * 200).astype(dtype)
    msg = array_to_image(pixels, encoding, seconds_to_stamp(12.25), "camera_optical_frame")
    decoded = image_from_cdr(serialize_message(msg))
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (12, 250_000_000)
    assert decoded.header.frame_id == "camera_optical_frame"
    assert decoded.encoding == encoding
    np.testing.assert_array_equal(image_to_array(decoded), pixels)
    np.testing.assert_array_equal(image_to_array(msg), pixels)  # the rclpy message too


def test_row_padding_is_honoured():
    pixels = np.arange(6 * 5, dtype=np.uint8).reshape(6, 5)
    padded = np.zeros((6, 8), np.uint8)
    padded[:, :5] = pixels
    msg = array_to_image(padded, "mono8", seconds_to_stamp(0.0), "c")
    msg.width = 5  # step stays 8: three bytes of padding per row
    np.testing.assert_array_equal(image_to_array(image_from_cdr(serialize_message(msg))), pixels)


@pytest.mark.parametrize(
    "serialized",
    [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 7],
    ids=["empty", "header only", "truncated"],
)
def test_malformed_raw_image_is_a_value_error(serialized):
    with pytest.raises(ValueError, match="malformed sensor_msgs/Image"):
        image_from_cdr(serialized)


def test_inconsistent_sizes_are_refused():
    msg = array_to_image(np.zeros((4, 4), np.uint8), "mono8", seconds_to_stamp(0.0), "c")
    msg.height = 5  # more rows than data
    with pytest.raises(ValueError, match="inconsistent"):
        image_to_array(image_from_cdr(serialize_message(msg)))

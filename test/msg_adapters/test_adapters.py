import array

import numpy as np
import pytest

from msg_adapters import (
    JointSelector,
    any_image_to_array,
    array_to_compressed,
    array_to_float64_multiarray,
    array_to_image,
    array_to_joint_state,
    camera_info_from_intrinsics,
    camera_info_to_intrinsics,
    float64_multiarray_to_array,
    image_to_array,
    intrinsics_from_fovy,
    ns_to_stamp,
    rclpy_types,
    rosbags_types,
    stamp_to_ns,
)

TYPES = {"rclpy": rclpy_types(), "rosbags": rosbags_types()}


@pytest.fixture(params=sorted(TYPES))
def types(request):
    return TYPES[request.param]


def rgb(h=6, w=5):
    return np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)


def test_rgb8_round_trip(types):
    a = rgb()
    msg = array_to_image(a, types, stamp_ns=1_500_000_000)
    assert (msg.height, msg.width, msg.step, msg.encoding) == (6, 5, 15, "rgb8")
    assert stamp_to_ns(msg.header.stamp) == 1_500_000_000
    np.testing.assert_array_equal(image_to_array(msg), a)


@pytest.mark.parametrize(
    "encoding,convert",
    [
        ("bgr8", lambda a: a[:, :, ::-1]),
        ("rgba8", lambda a: np.concatenate([a, np.full(a.shape[:2] + (1,), 255, np.uint8)], 2)),
        ("bgra8", lambda a: np.concatenate([a[:, :, ::-1], np.full(a.shape[:2] + (1,), 7, np.uint8)], 2)),
    ],
)
def test_colour_encodings_read_as_rgb(types, encoding, convert):
    a = rgb()
    msg = array_to_image(convert(a), types, encoding=encoding)
    np.testing.assert_array_equal(image_to_array(msg), a)
    np.testing.assert_array_equal(image_to_array(msg, to_rgb=False), convert(a))


def test_mono8(types):
    g = np.arange(30, dtype=np.uint8).reshape(6, 5)
    msg = array_to_image(g, types, encoding="mono8")
    out = image_to_array(msg)
    assert out.shape == (6, 5, 3)
    np.testing.assert_array_equal(out[:, :, 1], g)


def test_row_padding_is_stripped():
    t = rclpy_types()
    a = rgb(4, 3)
    padded = np.zeros((4, 16), np.uint8)
    padded[:, :9] = a.reshape(4, 9)
    msg = t.Image(height=4, width=3, encoding="rgb8", step=16, data=array.array("B", padded.tobytes()))
    np.testing.assert_array_equal(image_to_array(msg), a)


@pytest.mark.parametrize(
    "field,kwargs,match",
    [
        ("encoding", dict(encoding="yuv422"), "encoding: expected one of"),
        ("step", dict(step=5), "step: expected at least 9"),
        ("data", dict(data=b"\x00" * 10), "data: expected 36 bytes"),
    ],
)
def test_bad_images_name_the_field(field, kwargs, match):
    t = rclpy_types()
    fields = dict(height=4, width=3, encoding="rgb8", step=9, data=b"\x00" * 36)
    fields.update(kwargs)
    msg = t.Image(**{k: (array.array("B", v) if k == "data" else v) for k, v in fields.items()})
    with pytest.raises(ValueError, match=match):
        image_to_array(msg)


def test_wrong_size_is_rejected(types):
    msg = array_to_image(rgb(6, 5), types)
    with pytest.raises(ValueError, match="image size: expected 64x64"):
        image_to_array(msg, expected_size=(64, 64))


def test_array_checks():
    t = rclpy_types()
    with pytest.raises(ValueError, match="dtype uint8"):
        array_to_image(np.zeros((2, 2, 3), np.float32), t)
    with pytest.raises(ValueError, match=r"shape \(H, W, 3\)"):
        array_to_image(np.zeros((2, 2, 4), np.uint8), t)


@pytest.mark.parametrize("fmt", ["png", "jpeg"])
def test_compressed_round_trip(types, fmt):
    a = np.zeros((16, 16, 3), np.uint8)
    a[:, :8, 0] = 255  # red left half, so a channel swap would show
    msg = array_to_compressed(a, types, fmt=fmt)
    assert msg.format == f"rgb8; {fmt} compressed bgr8"
    out = any_image_to_array(msg)
    assert out.shape == a.shape
    assert np.abs(out.astype(int) - a).mean() < (1 if fmt == "png" else 6)


def test_corrupt_compressed_image():
    t = rosbags_types()
    msg = t.CompressedImage(header=array_to_image(rgb(), t).header, format="jpeg", data=np.arange(20, dtype=np.uint8))
    with pytest.raises(ValueError, match="data: could not decode 20 bytes"):
        any_image_to_array(msg)


def test_camera_info(types):
    k = intrinsics_from_fovy(84, 84, 45.0)
    assert k[0, 0] == pytest.approx(42 / np.tan(np.radians(22.5)))
    assert (k[0, 2], k[1, 2]) == (42.0, 42.0)
    msg = camera_info_from_intrinsics(k, 84, 84, types)
    assert (msg.width, msg.height, msg.distortion_model) == (84, 84, "plumb_bob")
    np.testing.assert_allclose(camera_info_to_intrinsics(msg), k)


def test_joint_state_selection_and_reorder(types):
    msg = array_to_joint_state(["b", "c", "a"], np.array([2.0, 3.0, 1.0]), types)
    np.testing.assert_array_equal(JointSelector(["a", "b"])(msg), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"missing \['z'\]"):
        JointSelector(["a", "z"])(msg)


def test_joint_state_nan(types):
    msg = array_to_joint_state(["a", "b"], np.array([np.nan, 1.0]), types)
    with pytest.raises(ValueError, match="position: expected finite values"):
        JointSelector(["a", "b"])(msg)


def test_joint_state_length_mismatch():
    t = rclpy_types()
    msg = t.JointState(name=["a", "b"], position=[1.0])
    with pytest.raises(ValueError, match="position: expected 2 values"):
        JointSelector(["a"])(msg)


def test_float64_multiarray(types):
    msg = array_to_float64_multiarray(np.array([0.5, -1.0]), types)
    np.testing.assert_array_equal(float64_multiarray_to_array(msg, 2), [0.5, -1.0])
    with pytest.raises(ValueError, match="commands: expected 3 values, got 2"):
        float64_multiarray_to_array(msg, 3, name="commands")
    nan = array_to_float64_multiarray(np.array([np.nan, 0.0]), types)
    with pytest.raises(ValueError, match="expected finite"):
        float64_multiarray_to_array(nan, 2)


def test_stamps(types):
    s = ns_to_stamp(3_000_000_123, types.Time)
    assert (s.sec, s.nanosec) == (3, 123)
    assert stamp_to_ns(s) == 3_000_000_123
    with pytest.raises(ValueError, match="non-negative"):
        ns_to_stamp(-1, types.Time)

"""Another camera's look on frames (data/camera_look.py)."""

import numpy as np
import pytest

from vgsd_ros.data.camera_look import CameraLook, random_looks, shift_frames


def _frames() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(20, 200, size=(3, 8, 10, 3), dtype=np.uint8)


def test_shift_moves_content_and_repeats_the_edge():
    f = _frames()
    s = shift_frames(f, 2, -1)  # two right, one up
    np.testing.assert_array_equal(s[:, :-1, 2:], f[:, 1:, :-2])
    np.testing.assert_array_equal(s[:, :-1, 0], f[:, 1:, 0])  # the left edge repeated into the new columns
    np.testing.assert_array_equal(s[:, -1], s[:, -2])  # the bottom row repeated
    np.testing.assert_array_equal(CameraLook(shift=(2, -1))(f[0]), s[0])  # one frame as a batch's
    with pytest.raises(ValueError, match="under the frame's 10 x 8"):
        shift_frames(f, 10, 0)


def test_gain_and_exposure_scale_channels_and_saturate():
    f = _frames()
    out = CameraLook(gain=(1.5, 1.0, 0.5), exposure=2.0)(f).astype(int)
    np.testing.assert_array_equal(out[..., 0], np.minimum(np.rint(f[..., 0] * 3.0), 255))
    np.testing.assert_array_equal(out[..., 2], f[..., 2])
    assert CameraLook()(f) is f  # the robot's own camera: the frames as they are


def test_bad_looks_and_frames_are_refused():
    with pytest.raises(ValueError, match="positive finite gains"):
        CameraLook(gain=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="positive finite gains"):
        CameraLook(exposure=float("nan"))
    with pytest.raises(ValueError, match="uint8"):
        CameraLook(exposure=0.5)(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ValueError, match="colour and exposure in"):
        random_looks(np.random.default_rng(0), 2, shift=1, colour=1.0, exposure=0.1)


def test_random_looks_stay_in_their_ranges():
    looks = random_looks(np.random.default_rng(0), 200, shift=3, colour=0.1, exposure=0.2)
    shifts = np.array([lk.shift for lk in looks])
    assert shifts.min() == -3 and shifts.max() == 3
    gains = np.array([lk.gain for lk in looks])
    assert 0.9 <= gains.min() < 0.92 and 1.08 < gains.max() <= 1.1
    assert all(0.8 <= lk.exposure <= 1.2 for lk in looks)

"""Video priors: read in any image encoding, encoded once, reused from the feature file."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from msg_adapters import array_to_compressed, array_to_image
from vgsd_ros.data.bag_reader import read_prior
from vgsd_ros.data.bag_writer import BagWriter
from vgsd_ros.data.feature_cache import encoded_prior
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.encoders import load_encoder
from vgsd_ros.pipeline import load_prior_for

TOPIC = "camera/image_raw"


def video(seed: int = 0, episodes: int = 2, T: int = 4) -> np.ndarray:
    """Frames with structure (a bright square moving across a dark field), episodes × T × 32 × 32 × 3."""
    rng = np.random.default_rng(seed)
    out = np.full((episodes, T, 32, 32, 3), 30, np.uint8)
    for e in range(episodes):
        colour = rng.integers(100, 256, 3)
        for t in range(T):
            out[e, t, 8:16, 4 + 5 * t : 12 + 5 * t] = colour
    return out


def write_video(path, frames, encoding="rgb8", storage="mcap", labels=("open", "close")):
    """A bag holding only the camera topic and episode markers, as a video has (no joint_states)."""
    t = 0
    with BagWriter(path, storage) as bag:
        for ep, label in zip(frames, labels):
            t += 1_000_000_000
            bag.write("/episode", bag.types.String(data=label), t)
            for f in ep:
                t += 80_000_000
                if encoding == "jpeg":
                    msg = array_to_compressed(f, bag.types, fmt="png", stamp_ns=t)  # lossless, to compare
                elif encoding == "bgr8":
                    msg = array_to_image(np.ascontiguousarray(f[..., ::-1]), bag.types, encoding="bgr8", stamp_ns=t)
                elif encoding == "mono8":
                    msg = array_to_image(cv2.cvtColor(f, cv2.COLOR_RGB2GRAY), bag.types, encoding="mono8", stamp_ns=t)
                else:
                    msg = array_to_image(f, bag.types, stamp_ns=t)
                bag.write("/camera/image_raw", msg, t)
    return path


class CountingEncoder:
    """The real EfficientNet-Lite0, counting the frames it is asked to encode."""

    def __init__(self):
        self.encoder = load_encoder("efficientnet-lite0")
        self.frames = 0

    def __call__(self, frames):
        self.frames += len(frames)
        return self.encoder(frames)


def encode_bag(path, cache, counter, identity=None):
    return encoded_prior(
        [path],
        lambda b: read_prior(b, topic=TOPIC),
        counter,
        identity or counter.encoder.identity,
        reading=f"topic={TOPIC}",
        cache_dir=cache,
    )


def test_frames_are_encoded_once_and_read_back_from_the_feature_file(tmp_path):
    bag = write_video(tmp_path / "video", video())
    counter = CountingEncoder()
    first = encode_bag(bag, tmp_path / "cache", counter)
    assert counter.frames == 8 and len(list((tmp_path / "cache").glob("*.npz"))) == 1
    again = encode_bag(bag, tmp_path / "cache", counter)
    assert counter.frames == 8  # nothing encoded the second time
    assert again.labels == first.labels == ["open", "close"] and again.kind == "features"
    for a, b in zip(first.episodes, again.episodes):
        assert a.shape == (4, 1280)
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.concatenate(again.stamps_ns), np.concatenate(first.stamps_ns))


def test_another_bag_or_encoder_or_a_damaged_file_encodes_again(tmp_path):
    counter = CountingEncoder()
    encode_bag(write_video(tmp_path / "a", video(0)), tmp_path / "cache", counter)
    encode_bag(write_video(tmp_path / "b", video(1)), tmp_path / "cache", counter)  # re-recorded: new bytes
    assert counter.frames == 16
    encode_bag(tmp_path / "a", tmp_path / "cache", counter, identity=counter.encoder.identity + "|other")
    assert counter.frames == 24
    for f in (tmp_path / "cache").glob("*.npz"):
        f.write_bytes(b"damaged")
    encode_bag(tmp_path / "a", tmp_path / "cache", counter)
    assert counter.frames == 32


@pytest.mark.parametrize("encoding,storage", [("bgr8", "sqlite3"), ("jpeg", "mcap"), ("mono8", "mcap")])
def test_every_image_encoding_gives_the_rgb_features(tmp_path, encoding, storage):
    frames = video()
    if encoding == "mono8":  # grey in, grey out: compare with the grey frames as RGB
        frames = np.repeat(
            np.stack([[cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in ep] for ep in frames])[..., None], 3, -1
        )
    counter = CountingEncoder()
    ref = encode_bag(write_video(tmp_path / "rgb", frames), tmp_path / "cache", counter)
    other = encode_bag(
        write_video(tmp_path / encoding, video() if encoding != "mono8" else video(), encoding, storage),
        tmp_path / "cache",
        counter,
    )
    for a, b in zip(ref.episodes, other.episodes):
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_load_prior_for_a_video_bag_gives_features_and_a_state_bag_positions(tmp_path, monkeypatch):
    bag = write_video(tmp_path / "video", video())
    monkeypatch.setenv("VGSD_CACHE_DIR", str(tmp_path / "cache"))
    cfg = VGSDConfig(env="kitchen", observation_topic=TOPIC)
    prior = load_prior_for(cfg, [bag])
    assert prior.kind == "features" and [e.shape for e in prior.episodes] == [(4, 1280), (4, 1280)]
    with pytest.raises(ValueError, match="no observation topic 'joint_states'"):
        load_prior_for(VGSDConfig(), [bag])

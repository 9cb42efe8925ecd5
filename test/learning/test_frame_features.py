"""The projection of encoder features that a video run's models read, and the shared scaling."""

import numpy as np
import pytest
import torch

from vgsd_ros.learning.frame_features import FEATURES_FILE, FeatureProjection, FrameObserver, coded_like_the_prior
from vgsd_ros.learning.normalizer import ObsNormalizer


def features(n=200, seed=0):
    """Points spread along two directions of a 10-D space (variance 25 and 4), plus a little noise."""
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.normal(size=(10, 10)))[0]
    coords = np.zeros((n, 10))
    coords[:, 0] = rng.normal(0, 5, n)
    coords[:, 1] = rng.normal(0, 2, n)
    coords[:, 2:] = rng.normal(0, 0.01, (n, 8))
    return coords @ basis.T + 3.0, basis


def test_projection_keeps_the_top_components():
    x, basis = features()
    p = FeatureProjection.fit(x, 2, "enc")
    assert p.dim == 2 and p.components.shape == (10, 2)
    # the two directions the points spread along, up to sign
    np.testing.assert_allclose(np.abs(p.components.T @ basis[:, :2]), np.eye(2), atol=0.02)
    y = p(x)
    assert y.dtype == np.float32 and y.shape == (200, 2)
    np.testing.assert_allclose(y.mean(0), 0, atol=1e-4)
    np.testing.assert_allclose(y.std(0), (x @ basis[:, :2]).std(0), rtol=1e-3)  # the spreads kept, not whitened


def test_projection_zero_keeps_everything_and_too_many_is_an_error():
    x, _ = features(20)
    np.testing.assert_allclose(FeatureProjection.fit(x, 0, "enc")(x), x - x.mean(0), atol=1e-5)
    with pytest.raises(ValueError, match="feature_dim: expected at most 10"):
        FeatureProjection.fit(x, 11, "enc")


def test_projection_saved_with_the_run_and_read_back(tmp_path):
    x, _ = features()
    p = FeatureProjection.fit(x, 3, "efficientnet-lite0|abc|size=42|crop=None")
    p.save(tmp_path)
    q = FeatureProjection.load(tmp_path)
    assert q.encoder == p.encoder
    np.testing.assert_array_equal(q(x), p(x))
    with pytest.raises(FileNotFoundError, match=FEATURES_FILE):
        FeatureProjection.load(tmp_path / "elsewhere")
    (tmp_path / FEATURES_FILE).write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a vgsd_ros feature projection"):
        FeatureProjection.load(tmp_path)


def test_shared_scaling_keeps_relative_scales():
    x = np.stack([np.random.default_rng(0).normal(0, 4, 500), np.random.default_rng(1).normal(0, 1, 500)], 1)
    per_dim, shared = ObsNormalizer(2), ObsNormalizer(2)
    per_dim.fit(x)
    shared.fit(x, shared=True)
    z_per, z_shared = per_dim(torch.as_tensor(x, dtype=torch.float32)), shared(torch.as_tensor(x, dtype=torch.float32))
    np.testing.assert_allclose(z_per.std(0).numpy(), [1, 1], rtol=0.01)
    ratio = z_shared.std(0).numpy()
    assert ratio[0] / ratio[1] == pytest.approx(x[:, 0].std() / x[:, 1].std(), rel=1e-3)
    assert (z_shared.pow(2).mean(0).sum() / 2).item() == pytest.approx(1.0, rel=0.01)  # mean variance 1


def test_frames_are_coded_as_the_prior_was_before_the_encoder():
    """With a JPEG prior the observer JPEG-codes each camera frame at the prior's quality first;
    the codec travels with the run's projection, and a run saved before it had one reads "" (raw)."""
    import cv2

    frames = np.random.default_rng(0).integers(0, 255, (2, 16, 16, 3), dtype=np.uint8)
    np.testing.assert_array_equal(coded_like_the_prior(frames, ""), frames)
    coded = coded_like_the_prior(frames, "jpeg:50")
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(frames[1, :, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 50])
    np.testing.assert_array_equal(coded[1], cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1])
    assert np.abs(coded.astype(int) - frames).mean() > 5  # random pixels lose much to JPEG

    class Flatten:  # an "encoder" that passes the pixels on, so the observer's input shows
        identity = "flat"

        def __call__(self, f):
            return np.asarray(f, np.float32).reshape(len(f), -1)

    projection = FeatureProjection(
        np.zeros(16 * 16 * 3, np.float32), np.eye(16 * 16 * 3, dtype=np.float32), "flat", "jpeg:50"
    )
    np.testing.assert_array_equal(FrameObserver(Flatten(), projection)(frames[1]), coded[1].reshape(-1))


def test_frame_codec_saved_with_the_projection(tmp_path):
    p = FeatureProjection.fit(features()[0], 3, "enc", "jpeg:90")
    p.save(tmp_path)
    assert FeatureProjection.load(tmp_path).frame_codec == "jpeg:90"
    payload = torch.load(tmp_path / FEATURES_FILE, weights_only=True)
    del payload["frame_codec"]  # as written before the codec was recorded
    torch.save(payload, tmp_path / FEATURES_FILE)
    assert FeatureProjection.load(tmp_path).frame_codec == ""

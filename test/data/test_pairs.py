"""Prior pairs (data/pairs.py)."""

import numpy as np
import pytest

from vgsd_ros.data.pairs import EpisodeIndex, sample_episode_pairs, sample_future_pairs


def test_future_pairs_stay_in_their_episode():
    eps = [np.full((10, 1), i, np.float32) + np.arange(10)[:, None] / 100 for i in range(5)]
    b = sample_future_pairs(EpisodeIndex(eps), 500, 3, np.random.default_rng(0))
    assert np.all(np.floor(b.x) == np.floor(b.x_future))
    assert np.all((b.offset >= 0) & (b.offset <= 3))
    assert np.all(b.x_future >= b.x)
    k = sample_future_pairs(EpisodeIndex(eps), 500, 3, np.random.default_rng(0), step=4)
    t = np.round((k.x % 1) * 100)  # each frame's time in its episode
    np.testing.assert_allclose(np.round((k.x_step % 1) * 100), np.minimum(t + 4, 9))
    assert np.all(np.floor(k.x_step) == np.floor(k.x))


def test_episode_pairs_are_two_frames_of_one_episode_in_either_order():
    eps = [np.full((10, 1), i, np.float32) + np.arange(10)[:, None] / 100 for i in range(5)]
    a, b, ep = sample_episode_pairs(EpisodeIndex(eps), 2000, np.random.default_rng(0))
    assert np.all(np.floor(a) == np.floor(b)) and np.all(np.floor(a[:, 0]) == ep)
    assert np.all(a != b)  # never the frame itself
    assert (b > a).mean() == pytest.approx(0.5, abs=0.05)  # the past as often as the future
    ta = np.round((a % 1) * 100)
    assert set(np.unique(ta)) == set(range(10))

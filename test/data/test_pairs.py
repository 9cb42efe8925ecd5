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


def _episodes_and_views(n_views: int):
    """Episodes whose frames say (episode, time) and views that add 1000·view to them."""
    eps = [np.full((10, 1), i, np.float32) + np.arange(10)[:, None] / 100 for i in range(5)]
    views = [[e + 1000 * v for e in eps] for v in range(1, n_views + 1)]
    return eps, views


def test_pairs_come_from_every_view_and_stay_in_their_episode():
    eps, views = _episodes_and_views(3)
    index = EpisodeIndex(eps, views)
    np.testing.assert_array_equal(index.frames, np.concatenate(eps).astype(np.float32))  # the recording
    a, b, ep = sample_episode_pairs(index, 4000, np.random.default_rng(0))
    va, vb = np.floor(a[:, 0] / 1000), np.floor(b[:, 0] / 1000)
    # each frame of a pair through its own view, every view as often
    assert np.bincount(va.astype(int)).tolist() == pytest.approx([1000] * 4, rel=0.1)
    assert (va != vb).mean() == pytest.approx(0.75, abs=0.03)
    assert np.all(np.floor(a[:, 0] % 1000) == ep) and np.all(np.floor(b[:, 0] % 1000) == ep)
    f = sample_future_pairs(index, 2000, 3, np.random.default_rng(1), step=2)
    view = np.floor(f.x[:, 0] / 1000)
    # one view per pair: its past, future and step frames through the same camera
    for other in (f.x_future, f.x_past, f.x_step):
        np.testing.assert_array_equal(np.floor(other[:, 0] / 1000), view)
    assert set(np.unique(view)) == {0, 1, 2, 3}


def test_no_views_draws_as_before_and_bad_views_are_refused():
    eps, views = _episodes_and_views(1)
    plain = sample_future_pairs(EpisodeIndex(eps), 100, 3, np.random.default_rng(5))
    np.testing.assert_array_equal(
        plain.x, sample_future_pairs(EpisodeIndex(eps, []), 100, 3, np.random.default_rng(5)).x
    )
    with pytest.raises(ValueError, match="view 0 does not hold the episodes' shapes"):
        EpisodeIndex(eps, [[e[:5] for e in eps]])
    with pytest.raises(ValueError, match="non-finite"):
        EpisodeIndex(eps, [[np.full_like(e, np.nan) for e in eps]])

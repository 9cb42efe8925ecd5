"""The phase-2 replay (data/replay.py)."""

import numpy as np
import pytest

from vgsd_ros.data.replay import EpisodeReplay


def test_replay_sample_shapes():
    r = EpisodeReplay(1000, 10, 2, 2)
    for z in range(3):
        r.add_episode(np.random.rand(11, 2).astype(np.float32), np.random.rand(10, 2), z)
    b = r.sample(16, 3, 4, np.random.default_rng(0))
    assert b["obs_seq"].shape == (16, 4, 2) and b["future_seq"].shape == (16, 3, 2)
    # history windows end at each x_{t+i}, the earliest states clipped to x_0
    r.add_episode(np.repeat(np.arange(11, dtype=np.float32)[:, None], 2, 1), np.zeros((10, 2)), 0)
    h = r.sample(64, 3, 4, np.random.default_rng(1), history=5)
    assert h["history_seq"].shape == (64, 4, 5, 2)
    mine = h["episode"] == 3
    ends = h["obs_seq"][mine, :, 0]
    np.testing.assert_array_equal(h["history_seq"][mine, :, -1, 0], ends)
    np.testing.assert_array_equal(h["history_seq"][mine, :, 0, 0], np.maximum(ends - 4, 0))
    with pytest.raises(ValueError, match="expected 11 observations"):
        r.add_episode(np.zeros((5, 2)), np.zeros((10, 2)), 0)


def test_a_saved_replay_keeps_each_episodes_robot_and_reads_replays_saved_before_fleets(tmp_path):
    replay = EpisodeReplay(30, 10, 2, 2)
    for i in range(4):  # room for 3: the oldest goes
        replay.add_episode(np.full((11, 2), i, np.float32), np.zeros((10, 2)), skill=i, source=i % 2)
    replay.save(tmp_path / "replay.npz")
    back = EpisodeReplay.load(tmp_path / "replay.npz", room_steps=0, max_steps=100)
    np.testing.assert_array_equal(back.skill[:3], [1, 2, 3])
    np.testing.assert_array_equal(back.source[:3], [1, 0, 1])
    with np.load(tmp_path / "replay.npz") as z:  # as a replay saved before sources were kept
        np.savez(tmp_path / "old.npz", **{k: z[k] for k in z.files if k != "source"})
    old = EpisodeReplay.load(tmp_path / "old.npz", room_steps=0, max_steps=100)
    np.testing.assert_array_equal(old.source[:3], [0, 0, 0])

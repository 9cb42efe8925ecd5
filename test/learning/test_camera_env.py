"""The kitchen as a video run's policy sees it: encoded camera frames, then the joints."""

import numpy as np
import pytest

from vgsd_ros.envs.kitchen import Kitchen
from vgsd_ros.learning.camera_env import CameraEnv
from vgsd_ros.learning.checkpoint import load_checkpoint
from vgsd_ros.learning.frame_features import FrameObserver


@pytest.mark.xdist_group("video_run")
def test_observation_is_the_frames_features_then_the_joints(video_run):
    run = video_run
    agent, _ = load_checkpoint(run)
    observer = FrameObserver.for_run(run, agent.cfg)
    env = CameraEnv(Kitchen(), observer, width=48, height=48)
    try:
        obs = env.reset(seed=3)
        assert obs.shape == (8 + 9,) and env.obs_dim == 17 and env.frame.shape == (48, 48, 3)
        np.testing.assert_allclose(obs[:8], observer(env.frame), rtol=1e-5)
        np.testing.assert_allclose(obs[8:], env.joint_positions())
        before = obs
        for _ in range(3):
            obs = env.step(np.full(9, 0.5))
        assert not np.allclose(obs[8:], before[8:])  # the arm moved, and its joints say so
        assert not np.allclose(obs[:8], before[:8])  # and so does what the camera sees
        assert all(v > 0 for v in env.seconds.values())
    finally:
        env.close()


def test_the_shipped_kitchen_checkpoint_loads_with_its_projection(repo):
    run = repo / "checkpoints" / "kitchen"
    agent, meta = load_checkpoint(run)
    observer = FrameObserver.for_run(run, agent.cfg)
    assert meta["observation"] == "features" and meta["frame_size"] == [84, 84]
    assert (observer.dim, agent.reward_dim, agent.obs_dim) == (64, 64, 73)
    frame = np.zeros((84, 84, 3), np.uint8)
    action = agent.act(np.concatenate([observer(frame), np.zeros(9)]), agent.live_skills[0])
    assert action.shape == (9,) and np.isfinite(action).all()

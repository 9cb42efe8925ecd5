"""The kitchen as a video run's policy sees it: encoded camera frames, then the joints."""

import numpy as np

from test_video_skills import write_video_bag
from vgsd_ros.cli import main
from vgsd_ros.envs.kitchen import Kitchen
from vgsd_ros.learning.camera_env import CameraEnv
from vgsd_ros.learning.checkpoint import load_checkpoint
from vgsd_ros.learning.frame_features import FrameObserver


def test_observation_is_the_frames_features_then_the_joints(tmp_path):
    prior = write_video_bag(tmp_path / "prior", range(3), compressed=False)
    run = tmp_path / "run"
    assert main(["pretrain", "--config", "config/kitchen.yaml", "--prior", str(prior), "--out", str(run), "--quiet",
                 "--set", "pretrain_steps=5", "--set", "num_skills=2", "--set", "feature_dim=8",
                 "--set", f"feature_cache={tmp_path / 'cache'}"]) == 0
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

"""Prior data generators: scripted experts recorded as rosbags."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vgsd_ros.data.episodes_bag import write_state_episodes
from vgsd_ros.data.pointmass_experts import modes, rollout_expert
from vgsd_ros.envs.pointmass import PointMass


def pointmass_prior_episodes(
    dist: str, episodes: int, seed: int = 0
) -> tuple[list[np.ndarray], list[str]]:
    """``episodes`` expert trajectories, cycling through the modes of ``dist``."""
    env = PointMass(seed=seed)
    rng = np.random.default_rng(seed)
    ms = modes(dist)
    paths, labels = [], []
    for i in range(episodes):
        mode = ms[i % len(ms)]
        paths.append(rollout_expert(env, mode, rng))
        labels.append(mode.label)
    return paths, labels


def write_pointmass_prior(
    dist: str, episodes: int, out: str | Path, *, storage: str = "mcap", seed: int = 0
) -> Path:
    paths, labels = pointmass_prior_episodes(dist, episodes, seed)
    return write_state_episodes(out, paths, labels, PointMass.joint_names, PointMass.control_period, storage=storage)

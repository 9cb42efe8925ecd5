"""Prior data generators: scripted experts recorded as rosbags."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vgsd_ros.data.episodes_bag import write_state_episodes
from vgsd_ros.data.pointmass_experts import MOVERS, glide_path, modes, rollout_expert
from vgsd_ros.envs.pointmass import PointMass


def pointmass_prior_episodes(
    dist: str, episodes: int, seed: int = 0, mover: str = "robot"
) -> tuple[list[np.ndarray], list[str]]:
    """``episodes`` expert trajectories, cycling through the modes of ``dist`` (a random layout's
    drawn from ``seed``), moved by the robot itself or by a free mover (``MOVERS``)."""
    if mover not in MOVERS:
        raise ValueError(f"mover: expected one of {', '.join(MOVERS)}, got {mover!r}")
    env = PointMass(seed=seed)
    rng = np.random.default_rng(seed)
    ms = modes(dist, seed)
    paths, labels = [], []
    for i in range(episodes):
        mode = ms[i % len(ms)]
        if mover == "robot":
            paths.append(rollout_expert(env, mode, rng))
        else:
            paths.append(glide_path(mode, rng, env.episode_length, env.control_period))
        labels.append(mode.label)
    return paths, labels


def write_pointmass_prior(
    dist: str, episodes: int, out: str | Path, *, storage: str = "mcap", seed: int = 0, mover: str = "robot"
) -> Path:
    paths, labels = pointmass_prior_episodes(dist, episodes, seed, mover)
    return write_state_episodes(out, paths, labels, PointMass.joint_names, PointMass.control_period, storage=storage)

"""Deterministic rollouts of every skill, with the intrinsic reward along them."""

from __future__ import annotations

import numpy as np

from vgsd_ros.envs.base import Env
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.train import collect_episode


def rollout_skills(agent: VGSDAgent, env: Env, episodes_per_skill: int, seed: int = 123) -> tuple[dict[int, list[np.ndarray]], dict[int, list[float]]]:
    """``episodes_per_skill`` noise-free episodes of each skill: paths and mean intrinsic rewards."""
    rng = np.random.default_rng(seed)
    paths: dict[int, list[np.ndarray]] = {}
    rewards: dict[int, list[float]] = {}
    for z in range(agent.num_skills):
        for _ in range(episodes_per_skill):
            obs, _ = collect_episode(env, agent, z, explore=False, rng=rng)
            paths.setdefault(z, []).append(obs)
            rewards.setdefault(z, []).append(float(agent.episode_rewards(obs, z).mean()))
    return paths, rewards

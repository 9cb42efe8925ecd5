"""Deterministic rollouts of every skill, with the intrinsic reward along them where there is one."""

from __future__ import annotations

import numpy as np

from vgsd_ros.envs.base import Env
from vgsd_ros.learning.learner import DDPGLearner
from vgsd_ros.learning.train import collect_episode


def rollout_skills(
    agent: DDPGLearner, env: Env, episodes_per_skill: int, seed: int = 123
) -> tuple[dict[int, list[np.ndarray]], dict[int, list[float]]]:
    """``episodes_per_skill`` noise-free episodes of each of the learner's ``eval_skills()``
    (keyed by the skill, as ``act`` and the ``skill`` topic take it): paths, and mean intrinsic
    rewards for a VGSD agent."""
    rng = np.random.default_rng(seed)
    paths: dict[int, list[np.ndarray]] = {}
    rewards: dict[int, list[float]] = {}
    for z in agent.eval_skills():
        for _ in range(episodes_per_skill):
            obs, _ = collect_episode(env, agent, z, explore=False, rng=rng)
            paths.setdefault(z, []).append(obs)
            along = agent.episode_rewards(obs, z)
            if along is not None:
                rewards.setdefault(z, []).append(float(along.mean()))
    return paths, rewards

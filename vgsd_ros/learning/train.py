"""Phase 2 in process: skill acquisition with the intrinsic reward, no task reward."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.base import Env
from vgsd_ros.learning.agent import VGSDAgent

Logger = Callable[[str, dict[str, float], int], None]


def collect_episode(env: Env, agent: VGSDAgent, skill: int, explore: bool, rng: np.random.Generator, uniform: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One episode under ``skill``: observations (T+1) × D and actions T × A."""
    obs = [env.reset(seed=int(rng.integers(2**31)))]
    actions = []
    for _ in range(env.episode_length):
        if uniform:
            a = rng.uniform(-1.0, 1.0, size=env.action_spec.dim)
        else:
            a = agent.act(obs[-1], skill, explore=explore)
        actions.append(a)
        obs.append(env.step(a))
    return np.stack(obs), np.stack(actions)


def train_skills(
    agent: VGSDAgent,
    env: Env,
    prior: EpisodeIndex,
    steps: int,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
    start_step: int = 0,
) -> EpisodeReplay:
    """Collect episodes under skills drawn uniformly, update DDPG, adapt V on agent data."""
    cfg = agent.cfg
    torch.manual_seed(cfg.seed + 1)
    rng = np.random.default_rng(cfg.seed + 1)
    replay = EpisodeReplay(min(cfg.replay_size, steps + env.episode_length), env.episode_length, agent.obs_dim, agent.action_dim)
    step, updates = 0, 0
    while step < steps:
        skill = agent.init_meta(rng)
        obs, act = collect_episode(env, agent, skill, explore=True, rng=rng, uniform=start_step + step < cfg.seed_frames)
        replay.add_episode(obs, act, skill)
        step += env.episode_length
        if progress:
            progress(env.episode_length)
        if start_step + step < cfg.seed_frames:
            continue
        for _ in range(env.episode_length // cfg.update_every):
            m = agent.update(replay, rng)
            updates += 1
            if cfg.value_adaptation and updates % cfg.adapt_every == 0:
                m.update(agent.value_step(prior, rng, replay))
        if log:
            log("train", m, start_step + step)
    return replay

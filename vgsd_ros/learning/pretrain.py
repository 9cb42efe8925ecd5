"""Phase 1: skills, then the skill-conditioned value model, from prior episodes."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig

Logger = Callable[[str, dict[str, float], int], None]


def pretrain(
    cfg: VGSDConfig,
    episodes: Sequence[np.ndarray],
    action_dim: int,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
) -> VGSDAgent:
    """Train q_enc/q_dec for ``pretrain_steps``, then V with the skills frozen for as many steps.

    The skills are fixed before the value model learns, so the skill labels of its pairs do not
    drift under it.
    """
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    index = EpisodeIndex(episodes)
    agent = VGSDAgent(cfg, index.obs_dim, action_dim)
    agent.fit_normalizer(index)
    for step in range(cfg.pretrain_steps):
        m = agent.skill_step(index, rng)
        if log and step % 100 == 0:
            log("pretrain", m, step)
        if progress:
            progress(1)
    live = agent.find_live_skills(index)
    if log:
        log("pretrain", {"live_skills": len(live)}, cfg.pretrain_steps)
    for step in range(cfg.pretrain_steps):
        m = agent.value_step(index, rng)
        if log and step % 100 == 0:
            log("pretrain", m, cfg.pretrain_steps + step)
        if progress:
            progress(1)
    return agent

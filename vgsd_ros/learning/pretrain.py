"""Phase 1: skills, then the skill-conditioned value model, from prior episodes."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.finite import check_finite_metrics

Logger = Callable[[str, dict[str, float], int], None]


def train_skills_on_prior(
    agent: VGSDAgent,
    index: EpisodeIndex,
    rng: np.random.Generator,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[int]:
    """Train q_enc/q_dec for ``pretrain_steps``, copying live codes into dead ones
    ``skill_splits`` times on the way, then merging the skills that part no behaviours; returns
    the live skills."""
    cfg, discovery = agent.cfg, agent.discovery
    split_at = {cfg.pretrain_steps * (r + 1) // (cfg.skill_splits + 1) for r in range(cfg.skill_splits)}
    for step in range(cfg.pretrain_steps):
        if step in split_at:
            dead = discovery.split_into_dead_skills(index, cfg.seed + step)
            if log:
                log("pretrain", {"skills_split": len(dead)}, step)
        m = discovery.skill_step(index, rng)
        check_finite_metrics(m, "pretrain (skills)", step)
        if log and step % 100 == 0:
            log("pretrain", m, step)
        if progress:
            progress(1)
    if cfg.skill_gap > 0:
        for skill, into, ratio in discovery.merge_inseparable_skills(index):
            if log:
                log("pretrain", {"merged_skill": skill, "into": into, "gap_ratio": ratio}, cfg.pretrain_steps)
        for skill, new, ratio in discovery.split_along_gaps(index, rng):
            if log:
                log("pretrain", {"split_skill": skill, "into": new, "gap_ratio": ratio}, cfg.pretrain_steps)
    return discovery.find_live_skills(index)


def pretrain(
    cfg: VGSDConfig,
    episodes: Sequence[np.ndarray],
    action_dim: int,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
    obs_dim: int | None = None,
    learner: type[VGSDAgent] = VGSDAgent,
    views: Sequence[Sequence[np.ndarray]] = (),
) -> VGSDAgent:
    """The skills (``train_skills_on_prior``), then V with the skills frozen for as many steps.

    The skills are fixed before the value model learns, so the skill labels of its pairs do not
    drift under it. ``learner``: VGSD's class, or one of its ablations (learning/ablations.py).
    ``views``: the episodes as other cameras saw them (``augment_views``), drawn from beside them
    by the skill model alone: which skill a video shows must not depend on its camera, but the
    value model scores the robot's own camera in phase 2: learnt on the other cameras too, phase 2
    achieved 4, 3, 3 kitchen tasks on three seeds instead of 5, 3, 3 (docs/kitchen_camera.md).
    """
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    index = EpisodeIndex(episodes, views)
    # the policy may observe more than the prior shows (its joints after a video's features)
    agent = learner(cfg, obs_dim or index.obs_dim, action_dim, reward_dim=index.obs_dim)
    agent.fit_normalizer(index)
    live = train_skills_on_prior(agent, index, rng, log, progress)
    if log:
        log("pretrain", {"live_skills": len(live)}, cfg.pretrain_steps)
    value_index = EpisodeIndex(episodes) if views else index
    for step in range(cfg.pretrain_steps):
        m = agent.value_training.value_step(value_index, rng)
        check_finite_metrics(m, "pretrain (value model)", step)
        if log and step % 100 == 0:
            log("pretrain", m, cfg.pretrain_steps + step)
        if progress:
            progress(1)
    return agent

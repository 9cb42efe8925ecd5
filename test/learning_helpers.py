"""Small agents and priors the learning tests share."""

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig


def small_cfg(**kw) -> VGSDConfig:
    return VGSDConfig(**{"num_skills": 4, "hidden": 32, "repr_dim": 8, "pretrain_batch": 32, "batch_size": 32, **kw})


def agent_on_a_line_prior(cfg: VGSDConfig) -> tuple[VGSDAgent, EpisodeIndex]:
    """A fresh agent for PointMass and a prior of four straight runs to (0.5, 0), its normaliser fitted."""
    torch.manual_seed(0)
    agent = VGSDAgent(cfg, 2, 2)
    index = EpisodeIndex([np.linspace(0, 0.5, 51)[:, None] * np.array([[1.0, 0.0]]) for _ in range(4)])
    agent.fit_normalizer(index)
    return agent, index


def pretrained_on_cardinal() -> tuple[VGSDAgent, EpisodeIndex]:
    """An agent briefly pretrained on 8 cardinal PointMass episodes, for phase 2 with a short
    seed phase (300 steps, updates after 100), and its prior: what the actor tests start from."""
    from vgsd_ros.data.prior import pointmass_prior_episodes
    from vgsd_ros.learning.pretrain import pretrain

    torch.manual_seed(0)
    cfg = VGSDConfig(pretrain_steps=30, train_steps=300, seed_frames=100, batch_size=32)
    episodes, _ = pointmass_prior_episodes("cardinal", 8)
    return pretrain(cfg, episodes, 2), EpisodeIndex(episodes)

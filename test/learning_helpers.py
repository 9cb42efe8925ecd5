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

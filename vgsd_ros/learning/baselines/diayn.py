"""DIAYN (Eysenbach et al. 2019): skills that a discriminator q(z | x') can tell apart.

Reward ``log q(z | x_{t+1}) − log p(z)`` with p(z) uniform over K; no prior data is used
(observations are not normalised with the prior's statistics either). Hyperparameters follow
URLB's diayn.yaml (discriminator as wide as the critic, its learning rate the actor's), with
VGSD's skill relabelling in the DDPG batch: the reward is a function of x' and z alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import relabel_skills
from vgsd_ros.learning.learner import Batch, DDPGLearner
from vgsd_ros.learning.nets import adam, mlp


@dataclass(frozen=True)
class DIAYNSettings:
    disc_lr: float = 3e-4
    disc_steps: int = 4  # discriminator updates per episode
    disc_batch: int = 256


class DIAYN(DDPGLearner):
    """K skills rewarded for being told apart by q(z | x')."""

    def __init__(
        self, cfg: VGSDConfig, prior: EpisodeIndex, action_dim: int, settings: DIAYNSettings = DIAYNSettings()
    ) -> None:
        # the prior only tells the observation size; DIAYN never reads its states
        super().__init__(cfg, None, action_dim, num_policies=cfg.num_skills, obs_dim=prior.obs_dim)
        self.settings = settings
        self.disc = mlp(self.obs_dim, cfg.hidden, cfg.num_skills)
        self.disc_opt = adam(self.disc.parameters(), settings.disc_lr)
        self.every_skill = torch.ones(self.num_skills, dtype=torch.bool)  # relabelling draws from all K

    def batch_condition(self, batch: Batch, rng: np.random.Generator) -> torch.Tensor:
        return relabel_skills(torch.as_tensor(batch.rows["skill"]), self.every_skill, self.cfg.skill_relabel)

    def rewards(self, batch: Batch, skill: torch.Tensor) -> torch.Tensor:
        logp = F.log_softmax(self.disc(batch.obs_seq[:, 1:]), -1)  # B × n × K
        n = batch.obs_seq.shape[1] - 1
        return logp.gather(-1, skill[:, None, None].expand(-1, n, 1)).squeeze(-1) + math.log(self.num_skills)

    def learn_aux(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        s = self.settings
        for _ in range(s.disc_steps):
            ep = rng.integers(replay.size, size=s.disc_batch)
            t = rng.integers(1, replay.T + 1, size=s.disc_batch)
            logits = self.disc(self.normalizer(torch.as_tensor(replay.obs[ep, t])))
            target = torch.as_tensor(replay.skill[ep])
            loss = F.cross_entropy(logits, target)
            self.disc_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.disc_opt.step()
        return {"disc_loss": loss.item(), "disc_acc": (logits.argmax(-1) == target).float().mean().item()}

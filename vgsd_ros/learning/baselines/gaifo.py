"""GAIfo (Torabi et al. 2018): imitation from observation with a state-transition discriminator.

D(x, x') is trained to tell prior transitions (label 1) from the agent's (label 0); the policy's
reward is ``−log(1 − D(x_t, x_{t+1}))`` (GAIL's form), computed on the current discriminator at
each update. One policy: for the comparison it is rolled out K times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.learner import Batch, DDPGLearner
from vgsd_ros.learning.nets import adam, mlp


@dataclass(frozen=True)
class GAIfoSettings:
    disc_lr: float = 3e-4
    disc_steps: int = 4  # discriminator updates per episode
    disc_batch: int = 256
    grad_penalty: float = 1.0  # zero-centred gradient penalty on prior data (Mescheder et al. 2018), keeps D smooth


def prior_transitions(prior: EpisodeIndex, batch: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``batch`` random (x_t, x_{t+1}) pairs from the prior episodes."""
    ep = rng.integers(len(prior.lengths), size=batch)
    t = (rng.random(batch) * (prior.lengths[ep] - 1)).astype(np.int64)
    i = prior.starts[ep] + t
    return prior.frames[i].reshape(batch, -1), prior.frames[i + 1].reshape(batch, -1)


class GAIfo(DDPGLearner):
    """One policy rewarded for transitions the discriminator takes for prior ones."""

    def __init__(
        self, cfg: VGSDConfig, prior: EpisodeIndex, action_dim: int, settings: GAIfoSettings = GAIfoSettings()
    ) -> None:
        super().__init__(cfg, prior, action_dim, num_policies=1)
        self.settings = settings
        self.disc = mlp(2 * prior.obs_dim, cfg.hidden, 1)
        self.disc_opt = adam(self.disc.parameters(), settings.disc_lr)

    def meta_condition(self, skills: torch.Tensor) -> torch.Tensor:
        return torch.zeros_like(skills)  # one policy, whatever skill it is asked for

    def logit(self, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        return self.disc(torch.cat([x, x_next], -1)).squeeze(-1)

    def rewards(self, batch: Batch, cond: torch.Tensor) -> torch.Tensor:
        return F.softplus(self.logit(batch.obs_seq[:, :-1], batch.obs_seq[:, 1:]))  # −log(1 − sigmoid(logit))

    def learn_aux(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        s = self.settings
        n = self.normalizer
        for _ in range(s.disc_steps):
            px, pn = (n(torch.as_tensor(a)) for a in prior_transitions(prior, s.disc_batch, rng))
            ep = rng.integers(replay.size, size=s.disc_batch)
            t = rng.integers(replay.T, size=s.disc_batch)
            ax, an = n(torch.as_tensor(replay.obs[ep, t])), n(torch.as_tensor(replay.obs[ep, t + 1]))
            px.requires_grad_(True)
            pn.requires_grad_(True)
            real, fake = self.logit(px, pn), self.logit(ax, an)
            loss = F.binary_cross_entropy_with_logits(real, torch.ones_like(real)) + F.binary_cross_entropy_with_logits(
                fake, torch.zeros_like(fake)
            )
            grads = torch.autograd.grad(real.sum(), [px, pn], create_graph=True)
            penalty = sum(g.pow(2).sum(-1) for g in grads).mean()
            total = loss + s.grad_penalty * penalty
            self.disc_opt.zero_grad(set_to_none=True)
            total.backward()
            self.disc_opt.step()
        return {
            "disc_loss": loss.item(),
            "disc_prior_acc": (real > 0).float().mean().item(),
            "disc_agent_acc": (fake < 0).float().mean().item(),
        }

"""Discrete skills from prior data: q_enc(x_t) and q_dec(x_{t+k}) over K skills."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from vgsd_ros.learning.nets import mlp


class SkillModel(nn.Module):
    def __init__(self, obs_dim: int, num_skills: int, hidden: int) -> None:
        super().__init__()
        # reads the first obs_dim values of a state: a robot's observation may carry its own
        # joints after what the prior video shows (learning/camera_env.py)
        self.in_dim = obs_dim
        self.num_skills = num_skills
        self.encoder = mlp(obs_dim, hidden, num_skills)
        self.decoder = mlp(obs_dim, hidden, num_skills)
        # merged_into[k]: the skill code k's probability counts for (itself unless merged)
        self.register_buffer("merged_into", torch.arange(num_skills))

    def _probabilities(self, logits: torch.Tensor) -> torch.Tensor:
        p = torch.softmax(logits, dim=-1)
        return torch.zeros_like(p).index_add_(-1, self.merged_into, p)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """q_enc(z | x): skill probabilities of the current state."""
        return self._probabilities(self.encoder(x[..., : self.in_dim]))

    def decode(self, x_future: torch.Tensor) -> torch.Tensor:
        """q_dec(z | x_{t+k}): skill probabilities of a future state."""
        return self._probabilities(self.decoder(x_future[..., : self.in_dim]))

    @torch.no_grad()
    def merge_skills(self, sources: Sequence[int], target: int) -> None:
        """From now on the probability of each code in ``sources`` counts for ``target``."""
        for k in sources:
            self.merged_into[self.merged_into == k] = target

    @torch.no_grad()
    def unmerge(self, skills: Sequence[int]) -> None:
        """Codes ``skills`` count for themselves again (to be reused for skills of their own)."""
        for k in skills:
            self.merged_into[k] = k

    @torch.no_grad()
    def skill_of(self, x: torch.Tensor) -> torch.Tensor:
        """The most likely skill q_enc reads in each state."""
        return self.encode(x).argmax(dim=-1)

    @torch.no_grad()
    def split_skills(
        self, sources: Sequence[int], targets: Sequence[int], generator: torch.Generator | None = None
    ) -> None:
        """Give each skill of ``targets`` a copy of the code of the same place in ``sources``,
        slightly perturbed, in q_enc and q_dec alike; the two share the source's probability.

        A code no state reads gets no gradient (its softmax output is ~0 for every input), so
        InfoNCE alone never brings it back; a copy starts where the source is, and the pair
        separate wherever that lowers the loss, e.g. on the two branches after a fork.
        """
        for net in (self.encoder, self.decoder):
            head = net[-1]
            for src, dst in zip(sources, targets):
                noise = torch.randn(head.weight.shape[1], generator=generator) * 0.1 * head.weight[src].abs().mean()
                head.weight[dst] = head.weight[src] + noise
                head.bias[src] -= math.log(2.0)
                head.bias[dst] = head.bias[src]

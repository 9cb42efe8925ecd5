"""Discrete skills from prior data: q_enc(x_t) and q_dec(x_{t+k}) over K skills."""

from __future__ import annotations

import torch
from torch import nn

from vgsd_ros.learning.nets import mlp


class SkillModel(nn.Module):
    def __init__(self, obs_dim: int, num_skills: int, hidden: int) -> None:
        super().__init__()
        self.num_skills = num_skills
        self.encoder = mlp(obs_dim, hidden, num_skills)
        self.decoder = mlp(obs_dim, hidden, num_skills)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """q_enc(z | x): skill probabilities of the current state."""
        return torch.softmax(self.encoder(x), dim=-1)

    def decode(self, x_future: torch.Tensor) -> torch.Tensor:
        """q_dec(z | x_{t+k}): skill probabilities of a future state."""
        return torch.softmax(self.decoder(x_future), dim=-1)

    @torch.no_grad()
    def skill_of(self, x: torch.Tensor) -> torch.Tensor:
        """The most likely skill q_enc reads in each state."""
        return self.encode(x).argmax(dim=-1)

"""The skill-conditioned value model V(x_t, z, x_{t+k}) = phi(x_t, z)ᵀ psi(x_{t+k}) on unit vectors."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vgsd_ros.learning.nets import mlp, one_hot


class ValueModel(nn.Module):
    def __init__(self, obs_dim: int, num_skills: int, hidden: int, repr_dim: int) -> None:
        super().__init__()
        self.in_dim = obs_dim  # reads the first obs_dim values of a state (SkillModel.in_dim)
        self.num_skills = num_skills
        self.phi_net = mlp(obs_dim + num_skills, hidden, repr_dim)
        self.psi_net = mlp(obs_dim, hidden, repr_dim)

    def phi(self, x: torch.Tensor, skill: torch.Tensor) -> torch.Tensor:
        return F.normalize(
            self.phi_net(torch.cat([x[..., : self.in_dim], one_hot(skill, self.num_skills)], -1)), dim=-1
        )

    def psi(self, x_future: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.psi_net(x_future[..., : self.in_dim]), dim=-1)

    def value(self, x: torch.Tensor, skill: torch.Tensor, x_future: torch.Tensor) -> torch.Tensor:
        """Cosine similarity in [-1, 1]: how well x_future continues the prior's skill from x."""
        return self.similarity(self.phi(x, skill), self.psi(x_future))

    @staticmethod
    def similarity(phi: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
        """phiᵀpsi of unit vectors (the value, from its two embeddings)."""
        return (phi * psi).sum(-1)

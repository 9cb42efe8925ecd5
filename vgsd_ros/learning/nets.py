"""Building blocks shared by every model."""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn


def mlp(in_dim: int, hidden: int, out_dim: int, layers: int = 2, layernorm_trunk: bool = True) -> nn.Sequential:
    """MLP with URLB's trunk (Linear → LayerNorm → Tanh) then ReLU layers, then a linear head."""
    mods: list[nn.Module] = [nn.Linear(in_dim, hidden)]
    mods += [nn.LayerNorm(hidden), nn.Tanh()] if layernorm_trunk else [nn.ReLU()]
    for _ in range(layers - 1):
        mods += [nn.Linear(hidden, hidden), nn.ReLU()]
    mods.append(nn.Linear(hidden, out_dim))
    return nn.Sequential(*mods)


def adam(params: Iterable[nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam as every model here uses it: the fused kernel, one pass over all parameters a step
    instead of a few small ops per tensor (on CPU about half the cost of a critic's step)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def one_hot(skill: torch.Tensor, num_skills: int) -> torch.Tensor:
    return nn.functional.one_hot(skill.long(), num_skills).float()


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)

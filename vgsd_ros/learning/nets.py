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


class LazyAdam:
    """Adam as every model here uses it: the fused kernel, one pass over all parameters a step
    instead of a few small ops per tensor (on CPU about half the cost of a critic's step), built
    at its first use (``zero_grad``, ``step``, ``param_groups``, …, passed through).

    A process's first torch optimiser imports ``torch._dynamo``, 2–4 s on this 2-core machine; a
    process that only acts with a loaded model (a policy or reward node, an evaluation) never
    steps one, so it never pays that: loading a checkpoint took 2.3 s, now 0.05."""

    def __init__(self, params: Iterable[nn.Parameter], lr: float) -> None:
        self._params, self._lr = list(params), lr
        self._optimizer: torch.optim.Adam | None = None

    @property
    def optimizer(self) -> torch.optim.Adam:
        if self._optimizer is None:
            self._optimizer = torch.optim.Adam(self._params, lr=self._lr, fused=True)
        return self._optimizer

    def __getattr__(self, name: str):
        if name.startswith("_"):  # copy and pickle look these up before __init__ has run
            raise AttributeError(name)
        return getattr(self.optimizer, name)


def adam(params: Iterable[nn.Parameter], lr: float) -> LazyAdam:
    return LazyAdam(params, lr)


def one_hot(skill: torch.Tensor, num_skills: int) -> torch.Tensor:
    return nn.functional.one_hot(skill.long(), num_skills).float()


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)

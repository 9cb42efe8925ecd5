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


class FusedAdam:
    """Adam with torch.optim.Adam's defaults (betas 0.9, 0.999, eps 1e-8, no weight decay), one
    fused kernel over all parameters a step: the kernel ``torch.optim.Adam(fused=True)`` runs (on
    CPU about half the cost of a critic's step against a few small ops per tensor), called here
    directly. Why not through ``torch.optim``: a process's first torch optimiser imports
    ``torch._dynamo``, 2–4 s on this 2-core machine, paid by every process that trains (a
    pretraining, each benchmark cell, a trainer node) and, built up front, by every one that
    only loads a model to act.

    The interface is the part of ``torch.optim.Optimizer`` the models here use: ``zero_grad``,
    ``step`` and ``param_groups`` (its ``lr`` may be set between steps)."""

    BETAS = (0.9, 0.999)
    EPS = 1e-8

    def __init__(self, params: Iterable[nn.Parameter], lr: float) -> None:
        self.params = list(params)
        self.param_groups = [{"params": self.params, "lr": lr}]
        # per parameter: first and second moment, and its step count (a float tensor, as the kernel reads it)
        self.state: dict[nn.Parameter, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self.params:
            if set_to_none:
                p.grad = None
            elif p.grad is not None:
                p.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        params = [p for p in self.params if p.grad is not None]
        if not params:
            return
        for p in params:
            if p not in self.state:
                self.state[p] = (torch.zeros_like(p), torch.zeros_like(p), torch.zeros((), dtype=torch.float32))
        exp_avg, exp_avg_sq, steps = (list(m) for m in zip(*(self.state[p] for p in params)))
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            params,
            [p.grad for p in params],
            exp_avg,
            exp_avg_sq,
            [],
            steps,
            amsgrad=False,
            lr=float(self.param_groups[0]["lr"]),
            beta1=self.BETAS[0],
            beta2=self.BETAS[1],
            weight_decay=0.0,
            eps=self.EPS,
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


def adam(params: Iterable[nn.Parameter], lr: float) -> FusedAdam:
    return FusedAdam(params, lr)


def one_hot(skill: torch.Tensor, num_skills: int) -> torch.Tensor:
    return nn.functional.one_hot(skill.long(), num_skills).float()


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)

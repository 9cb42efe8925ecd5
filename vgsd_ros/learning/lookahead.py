"""Lookahead through a learned dynamics model: the command that earns the most intrinsic reward
one step ahead (optionally plus the critic's value after it), which the actor regresses onto and
phase 2 explores around, and the pieces of the skills' plan over the reward's horizon
(``switch_pairs``, ``imagine``; ``VGSDAgent.plan_sequences``), which the skills act by
(``act_by: lookahead``).

Why: on PointMass the phase-1 reward, maximised one step at a time over the snapped commands,
reproduces every mode of every shipped prior on every seed tried
(``benchmarks/greedy_reward.py``), while DDPG's critic, even fitted to the one-step reward alone,
does not resolve the command's effect finely enough to pick the right one. The reward is known
exactly as a function of the next state, so the actor is taught through a model of that state.
Where modes share a start or turn a corner (detour), one step ahead is not enough, and the skills
plan over the reward's horizon (``--plan`` in the same script).
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from vgsd_ros.learning.nets import mlp


class DynamicsModel(nn.Module):
    """x_{t+1} from (x_t, a_t) on normalised states, as x_t plus a learned step."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = mlp(obs_dim + action_dim, hidden, obs_dim, layernorm_trunk=False)

    def forward(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return x + self.net(torch.cat([x, action], -1))

    def loss(self, x: torch.Tensor, action: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
        return (self(x, action) - x_next).pow(2).sum(-1).mean()


def candidate_commands(action_dim: int, levels: int, max_grid: int = 256, generator: torch.Generator | None = None) -> torch.Tensor:
    """The commands the lookahead compares: a grid of ``levels`` values per axis in [−1, 1]
    (PointMass's own levels at 5) where it has at most ``max_grid`` points, else ``max_grid``
    uniform samples (a many-jointed arm)."""
    if levels ** action_dim <= max_grid:
        values = torch.linspace(-1.0, 1.0, levels).tolist()
        return torch.tensor(list(itertools.product(values, repeat=action_dim)), dtype=torch.float32)
    return torch.rand(max_grid, action_dim, generator=generator) * 2 - 1


def best_commands(scores: torch.Tensor, commands: torch.Tensor) -> torch.Tensor:
    """Per row of ``scores`` (B × M, one column per command), the command that scores highest."""
    return commands[scores.argmax(1)]


def switch_pairs(count: int, max_pairs: int = 1024, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The (first, second) command indices a plan may switch between: every pair of ``count``
    commands where there are at most ``max_pairs`` (PointMass's 25: 625), else ``max_pairs``
    uniform pairs (the arm's 256 samples), so a plan costs the same on any robot."""
    if count * count <= max_pairs:
        return torch.arange(count).repeat_interleave(count), torch.arange(count).repeat(count)
    return torch.randint(count, (max_pairs,), generator=generator), torch.randint(count, (max_pairs,), generator=generator)


def imagine(dynamics: DynamicsModel, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The states the model predicts from ``x`` (N × D, normalised; or D, for every row) under
    the action sequences ``actions`` (N × H × A): N × H × D, x_{t+1} first."""
    states, state = [], x.expand(len(actions), -1)
    for i in range(actions.shape[1]):
        state = dynamics(state, actions[:, i])
        states.append(state)
    return torch.stack(states, 1)

"""The planner: commands chosen through a learned dynamics model for the VGSD intrinsic reward.

Phase 2's teacher: the skills act by the DDPG actor (one forward pass), which regresses onto the
planner's commands at states of its own episodes (``plan_labels``; or, with ``plan_labels: 0``,
onto the one-step lookahead on replay rows). Acting by the planner itself (``act_by:
lookahead``) is an opt-in, at tens of milliseconds a command.

Why a teacher: on PointMass the phase-1 reward, maximised through the simulator one step at a
time, reproduces every mode of the shipped priors (``probes/greedy_reward.py``), while
DDPG's critic does not resolve a command's effect on it finely enough to pick the right one; the
reward is known exactly as a function of the next state, so the actor is taught through a model
of that state. Where modes share a start or turn a corner (detour), one step ahead is not
enough, and the planner looks over the reward's horizon with one change of command allowed
(``--plan`` in the same script). docs/method.md has the measurements.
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


def imagine(dynamics: DynamicsModel, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The states the model predicts from ``x`` (N × D, normalised; or D, for every row) under
    the action sequences ``actions`` (N × H × A): N × H × D, x_{t+1} first."""
    states, state = [], x.expand(len(actions), -1)
    for i in range(actions.shape[1]):
        state = dynamics(state, actions[:, i])
        states.append(state)
    return torch.stack(states, 1)


class Planner:
    """The skills' planner through the learned dynamics model, for one agent's intrinsic reward.

    Phase 2 uses it as the actor's teacher: the actor regresses onto its commands (in the
    teacher's own episodes and at ``plan_labels`` states of the others, or the one-step lookahead
    on replay rows), so that what acts is one forward pass of the actor. ``act_by: lookahead``
    acts by it instead (opt-in: about 16 ms a command on one core, ``vgsd bench``, against
    0.2 ms for the actor).
    """

    def __init__(self, agent) -> None:  # a VGSDAgent: its reward, value model and DDPG
        self.agent = agent

    @property
    def steps(self) -> int:
        """How many steps ahead a plan looks: ``plan_horizon``, or k where that is 0."""
        return self.agent.cfg.plan_horizon or self.agent.cfg.reward_horizon

    @property
    def switch_steps(self) -> list[int]:
        """The steps where a plan may change command: ``plan_switches`` of them, evenly spaced."""
        H, n = self.steps, self.agent.cfg.plan_switches
        return sorted({H * i // (n + 1) for i in range(1, n + 1)} - {0})

    def plan(self, window: torch.Tensor, skill: torch.Tensor, one_step: bool = False) -> torch.Tensor:
        """The command for one normalised window of the last k states (k × D, oldest first):
        over ``steps`` (``plan_batch``), or one step (``lookahead``)."""
        a = self.agent
        if self.steps > 1 and not one_step:
            return self.plan_batch(window[None], skill.reshape(1))[0]
        critic_window = window[-a.critic_history:].reshape(1, -1) if a.critic_history > 1 else None
        return self.lookahead(window[-1:], window[:1], skill.reshape(1), critic_window)[0]

    @torch.no_grad()
    def plan_batch(self, windows: torch.Tensor, skills: torch.Tensor) -> torch.Tensor:
        """For each normalised window of the last k states (B × k × D) and skill (B), the first
        command of the best plan over ``steps``: each candidate command held, or held until one of
        ``switch_steps`` and then another held (from the ``plan_first_candidates`` first commands
        that earned the most up to the switch), scored by the causal intrinsic reward of the
        modelled states summed over the horizon.

        One step at a time the k-step reward cannot see a corner coming, nor pay for setting off
        from a start several modes share (PointMass detour); two segments round a corner within
        the horizon.
        """
        a = self.agent
        commands, H, k = a.commands, self.steps, a.cfg.reward_horizon
        B, M, D = len(windows), len(commands), a.obs_dim
        # x_{t+1−k} of each planned step lies in the recent window (steps ≤ k), the same for
        # every plan of a row: phi is computed once per step and broadcast over the plans
        past = windows[:, windows.shape[1] - k:][:, :H]
        past_phi = a.value.phi(past.reshape(B * H, D), skills.repeat_interleave(H)).reshape(B, H, -1)
        z = skills[:, None, None]

        def rewards(states: torch.Tensor, first_step: int) -> torch.Tensor:  # B × N × S × D → B × N × S
            phi = past_phi[:, None, first_step:first_step + states.shape[2]]
            return a.reward_of_terms(phi, z, a.value.psi(states), a.skills.encode(states))

        held = imagine(a.dynamics, windows[:, -1].repeat_interleave(M, 0), commands[:, None].expand(M, H, -1).repeat(B, 1, 1)).reshape(B, M, H, D)
        held_reward = rewards(held, 0)  # B × M × H
        rows = torch.arange(B)[:, None]
        totals, firsts = [held_reward.sum(-1)], [torch.arange(M).expand(B, M)]
        N = min(a.cfg.plan_first_candidates, M)
        for switch in self.switch_steps:
            # the N first commands that earn the most up to the switch, each followed by every
            # command held to the horizon: N·M plans instead of M² (the arm's 256 commands)
            top = held_reward[:, :, :switch].sum(-1).topk(N, dim=1).indices  # B × N
            start = held[rows, top, switch - 1]  # where each has led: B × N × D
            second = commands[None, None, :, None].expand(B, N, M, H - switch, -1).reshape(B * N * M, H - switch, -1)
            turned = imagine(a.dynamics, start[:, :, None].expand(B, N, M, D).reshape(B * N * M, D), second).reshape(B, N * M, H - switch, D)
            before = held_reward[rows, top, :switch].sum(-1).repeat_interleave(M, 1)
            totals.append(before + rewards(turned, switch).sum(-1))
            firsts.append(top.repeat_interleave(M, 1))
        best = torch.cat(totals, 1).argmax(1, keepdim=True)
        return commands[torch.cat(firsts, 1).gather(1, best)[:, 0]]

    @torch.no_grad()
    def lookahead(self, x: torch.Tensor, past: torch.Tensor, skill: torch.Tensor, window: torch.Tensor | None) -> torch.Tensor:
        """For each row (normalised x_t, x_{t+1−k}, z, and the critic's window up to x_t), the
        candidate command whose modelled x_{t+1} earns the highest causal intrinsic reward, plus,
        with ``lookahead: value``, gamma times the target critic's value of the policy there."""
        return self.lookahead_from_phi(x, self.agent.value.phi(past, skill), skill, window)

    @torch.no_grad()
    def lookahead_from_phi(self, x: torch.Tensor, past_phi: torch.Tensor, skill: torch.Tensor, window: torch.Tensor | None) -> torch.Tensor:
        """``lookahead`` given phi(x_{t+1−k}, z) of each row (B × R) instead of x_{t+1−k}."""
        a = self.agent
        commands = a.commands
        B, M, D = len(x), len(commands), a.obs_dim
        # B × M: every row against every command (phi of each row once, broadcast over them)
        x_next = a.dynamics(x[:, None].expand(B, M, D), commands.expand(B, M, -1))
        score = a.reward_of_terms(past_phi[:, None], skill[:, None], a.value.psi(x_next), a.skills.encode(x_next))
        if a.cfg.lookahead == "value":
            # the critic's window after the step: the oldest state out, the modelled one in
            w = x_next if window is None else torch.cat([window[:, None, D:].expand(B, M, -1), x_next], -1)
            w, zz = w.reshape(B * M, -1), skill.repeat_interleave(M)
            actor_input = w if a.policy_history > 1 else x_next.reshape(B * M, D)
            q1, q2 = a.ddpg.critic_target(w, zz, a.ddpg.actor(actor_input, zz))
            score = score + a.cfg.gamma * torch.min(q1, q2).reshape(B, M)
        return best_commands(score, commands)

"""Skill-conditioned DDPG (URLB's core): a one-hot skill is concatenated to the observation."""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import torch
from torch import nn

from vgsd_ros.learning.nets import adam, mlp, one_hot, soft_update

if TYPE_CHECKING:
    from vgsd_ros.learning.config import VGSDConfig

#: an extrinsic reward of raw next states, each followed by the replay's extra values beside it
#: (EpisodeReplay's extra_dim: a task's state the policy does not see), B × n × (D + E) → B × n (phase 3)
TaskReward = Callable[[torch.Tensor], torch.Tensor]


#: URLB's target smoothing clip and target network rate
STDDEV_CLIP = 0.3
CRITIC_TAU = 0.01
#: the pull on pre-tanh actions past ±2 (not in URLB; see DDPG.update)
ACTION_L2 = 1.0


@contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """``module``'s parameters need no gradient inside: the actor's step differentiates through
    the critic to the action only, and the critic's own weight gradients would be thrown away."""
    module.requires_grad_(False)
    try:
        yield
    finally:
        module.requires_grad_(True)


class Actor(nn.Module):
    """The skill enters as a one-hot input beside the observation (URLB's meta)."""

    def __init__(self, obs_dim: int, num_skills: int, action_dim: int, *, hidden: int) -> None:
        super().__init__()
        self.num_skills, self.action_dim = num_skills, action_dim
        self.net = mlp(obs_dim + num_skills, hidden, action_dim)
        # 1 for the inputs the actor reads, 0 for those it ignores (``actor_inputs``); None: all.
        # Not saved: the learner sets it from its config, so the weights' keys are the same either way
        self.register_buffer("input_mask", None, persistent=False)

    def pre_tanh(self, obs: torch.Tensor, skill: torch.Tensor) -> torch.Tensor:
        if self.input_mask is not None:
            obs = obs * self.input_mask
        return self.net(torch.cat([obs, one_hot(skill, self.num_skills)], -1))

    def forward(self, obs: torch.Tensor, skill: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.pre_tanh(obs, skill))

    def skill_columns(self) -> torch.Tensor:
        """A copy of the first layer's weights on the one-hot skill input (hidden × K)."""
        return self.net[0].weight[:, -self.num_skills :].detach().clone()

    @torch.no_grad()
    def set_skill_code(self, skill: int, code: torch.Tensor, columns: torch.Tensor) -> None:
        """Make ``skill`` act as the input ``code`` (K weights, one per skill, in place of its
        one-hot) would under the first-layer skill weights ``columns`` (``skill_columns``).
        Exact: the skill input enters the network through that one linear layer only."""
        if code.shape != (self.num_skills,):
            raise ValueError(f"set_skill_code: expected {self.num_skills} weights, got shape {tuple(code.shape)}")
        self.net[0].weight[:, self.net[0].in_features - self.num_skills + skill] = columns @ code.to(columns.dtype)


class Critic(nn.Module):
    """Twin Q heads; the target is the minimum of the two."""

    def __init__(self, obs_dim: int, num_skills: int, action_dim: int, *, hidden: int) -> None:
        super().__init__()
        self.num_skills = num_skills
        in_dim = obs_dim + num_skills + action_dim
        self.q1 = mlp(in_dim, hidden, 1)
        self.q2 = mlp(in_dim, hidden, 1)

    def forward(
        self, obs: torch.Tensor, skill: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.cat([obs, one_hot(skill, self.num_skills), action], -1)
        return self.q1(h).squeeze(-1), self.q2(h).squeeze(-1)


class DDPG(nn.Module):
    def __init__(
        self,
        obs_dim: int,
        num_skills: int,
        action_dim: int,
        *,
        hidden: int,
        actor_lr: float,
        critic_lr: float,
        gamma: float,
        nstep: int,
        stddev: float,
        critic_tau: float = CRITIC_TAU,
        stddev_clip: float = STDDEV_CLIP,
        action_l2: float = ACTION_L2,
    ) -> None:
        super().__init__()
        self.actor = Actor(obs_dim, num_skills, action_dim, hidden=hidden)
        self._critic_shape = (obs_dim, num_skills, action_dim)
        self._critic_options = {"hidden": hidden}
        self.critic_lr = critic_lr
        self.critic = Critic(*self._critic_shape, **self._critic_options)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = adam(self.actor.parameters(), actor_lr)
        self.critic_opt = adam(self.critic.parameters(), critic_lr)
        self.gamma, self.nstep, self.tau = gamma, nstep, critic_tau
        self.stddev, self.stddev_clip = stddev, stddev_clip
        self.action_l2 = action_l2
        self.learn_actor = True  # False: update steps train the critic alone (phase 3's warm-up)

    @classmethod
    def from_config(cls, cfg: VGSDConfig, obs_dim: int, num_skills: int, action_dim: int) -> "DDPG":
        """The DDPG core every learner shares, with ``cfg``'s (a VGSDConfig) phase-2 settings."""
        return cls(
            obs_dim,
            num_skills,
            action_dim,
            hidden=cfg.policy_width,
            actor_lr=cfg.lr,
            critic_lr=cfg.lr,
            gamma=cfg.gamma,
            nstep=cfg.nstep,
            stddev=cfg.stddev,
        )

    def reset_critic(self) -> None:
        """A new critic of the same shape, its target and optimiser: values learnt from nothing
        (phase 3 from learned skills with ``finetune_keep: actor``)."""
        self.critic = Critic(*self._critic_shape, **self._critic_options)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.critic_opt = adam(self.critic.parameters(), self.critic_lr)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, skill: torch.Tensor, explore: bool) -> torch.Tensor:
        mu = self.actor(obs, skill)
        return self.explore(mu) if explore else mu

    def explore(self, action: torch.Tensor) -> torch.Tensor:
        """``action`` plus the exploration noise (Gaussian, ``stddev``), kept in [−1, 1]."""
        return (action + torch.randn_like(action) * self.stddev).clamp(-1.0, 1.0)

    def regression_loss(
        self, obs: torch.Tensor, skill: torch.Tensor, action: torch.Tensor, weights: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The actor's squared error to commands ``action`` (summed over its dimensions, each times
        its ``weights`` where given, mean over rows)."""
        # inside tanh's range: a target of ±1 would drive the pre-tanh action without bound
        # into tanh's flat tail, where it could hardly move again (see action_l2)
        error = (self.actor(obs, skill) - action.clamp(-0.9, 0.9)).pow(2)
        return (error if weights is None else error * weights).sum(-1).mean()

    def update(
        self,
        obs: torch.Tensor,
        skill: torch.Tensor,
        action: torch.Tensor,
        reward_seq: torch.Tensor,
        next_obs: torch.Tensor,
        *,
        imitate: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
        imitate_alpha: float = 0.0,
        imitate_weights: torch.Tensor | None = None,
    ) -> dict[str, float]:
        """One critic and one actor step on n-step returns (reward_seq: B × n). ``imitate``
        (demonstrations' actor inputs, skills, commands) and ``imitate_alpha`` > 0 give TD3+BC's
        actor step: the critic term scaled to alpha / mean |Q| plus the squared error to those
        commands (``demo_bc``), on the command dimensions ``imitate_weights`` weighs 1 (all where
        None; a 0 leaves that command to the critic alone)."""
        discounts = self.gamma ** torch.arange(reward_seq.shape[1], dtype=reward_seq.dtype)
        ret = (reward_seq * discounts).sum(1)
        with torch.no_grad():
            noise = (torch.randn_like(action) * self.stddev).clamp(-self.stddev_clip, self.stddev_clip)
            next_action = (self.actor(next_obs, skill) + noise).clamp(-1.0, 1.0)
            tq1, tq2 = self.critic_target(next_obs, skill, next_action)
            target = ret + self.gamma ** reward_seq.shape[1] * torch.min(tq1, tq2)
        q1, q2 = self.critic(obs, skill, action)
        critic_loss = (q1 - target).pow(2).mean() + (q2 - target).pow(2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        if not self.learn_actor:
            soft_update(self.critic_target, self.critic, self.tau)
            return {"critic_loss": critic_loss.item(), "q": q1.mean().item()}

        extra: dict[str, float] = {}
        pre = self.actor.pre_tanh(obs, skill)
        with frozen(self.critic):
            pq1, pq2 = self.critic(obs, skill, torch.tanh(pre))
        # A pull on pre-tanh actions beyond ±2 (tanh 0.96) keeps the actor out of tanh's flat
        # tails, where an early, still-noisy critic would otherwise pin it for good; inside that
        # range it costs nothing, so it does not bias the policy towards standing still.
        tail = (pre.abs() - 2.0).clamp_min(0.0).pow(2).mean()
        q = torch.min(pq1, pq2)
        if imitate is not None and imitate_alpha > 0:
            # TD3+BC (Fujimoto & Gu 2021): dividing by the batch's mean |Q| keeps the critic
            # term's weight against the imitation term whatever the reward's scale
            imitated = imitate[2].shape[-1] if imitate_weights is None else imitate_weights.sum().clamp_min(1.0)
            imitation = self.regression_loss(*imitate, imitate_weights) / imitated  # per imitated dimension
            actor_loss = (
                -imitate_alpha * q.mean() / q.abs().mean().detach().clamp_min(1e-6) + imitation + self.action_l2 * tail
            )
            extra["imitation_loss"] = imitation.item()
        else:
            actor_loss = -q.mean() + self.action_l2 * tail
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        soft_update(self.critic_target, self.critic, self.tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q": q1.mean().item()} | extra


def relabel_skills(skill: torch.Tensor, live: torch.Tensor, fraction: float) -> torch.Tensor:
    """A random skill among the ``live`` ones (a K-mask) for ``fraction`` of a batch. Where the
    reward is a function of the states and z alone and z does not change the dynamics, every
    transition is valid data for every skill, so every skill learns from every episode."""
    if fraction <= 0:
        return skill
    choices = torch.nonzero(live).flatten()
    relabel = torch.rand(len(skill)) < fraction
    return torch.where(relabel, choices[torch.randint(len(choices), skill.shape)], skill)

"""The DDPG core every baseline shares with VGSD: normalised inputs, the same actor and critic,
n-step updates, the same seed phase; a baseline only says what the policy is conditioned on and
what its reward is."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import DDPG, TaskReward
from vgsd_ros.learning.normalizer import ObsNormalizer


class DDPGLearner(nn.Module):
    """A skill- or goal-conditioned DDPG learner with a method-specific reward.

    The actor sees ``[x, c]`` (``c``: ``cond_dim`` conditioning values, e.g. a goal) and a
    one-hot over ``num_policies`` (the skill; 1 for goal-conditioned and single policies).
    Subclasses give ``meta_condition`` / ``batch_condition`` (what the policy is conditioned on
    when acting and for each sampled transition), ``policy_input`` and ``rewards`` (its reward for
    each of the n steps), and may add their own ``learn_aux``.
    """

    def __init__(
        self,
        cfg: VGSDConfig,
        prior: EpisodeIndex | None,
        action_dim: int,
        *,
        num_policies: int,
        cond_dim: int = 0,
        obs_dim: int | None = None,
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.obs_dim = obs_dim if obs_dim is not None else prior.obs_dim
        self.action_dim, self.num_policies, self.cond_dim = action_dim, num_policies, cond_dim
        self.num_skills = cfg.num_skills  # the K behaviours the comparison rolls out
        self.normalizer = ObsNormalizer(self.obs_dim)
        if prior is not None:
            self.normalizer.fit(prior.frames.reshape(len(prior.frames), -1))
        self.ddpg = DDPG.from_config(cfg, self.obs_dim + cond_dim, num_policies, action_dim)

    # ----- what subclasses define -----
    def meta_condition(self, skills: torch.Tensor) -> torch.Tensor:
        """What the policy is conditioned on under ``init_meta``'s values (one per row)."""
        return skills

    def batch_condition(
        self, replay: EpisodeReplay, b: dict[str, np.ndarray], rng: np.random.Generator
    ) -> torch.Tensor:
        """What each sampled transition is trained for (default: its episode's skill or goal)."""
        return self.meta_condition(torch.as_tensor(b["skill"]))

    def policy_input(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor's input and its one-hot index, for normalised states ``x`` under ``cond``."""
        return x, cond

    def rewards(self, obs_seq: torch.Tensor, raw_seq: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """B × n rewards for the steps into x_{t+1} … x_{t+n}, from x_t … x_{t+n}
        (``obs_seq`` normalised, ``raw_seq`` raw; B × n+1 × D)."""
        raise NotImplementedError

    def learn_aux(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """The method's own model updates (discriminators, embeddings), once per episode."""
        return {}

    # ----- the shared meta interface -----
    def init_meta(self, rng: np.random.Generator) -> int:
        return int(rng.integers(self.num_skills))

    def eval_skills(self) -> list[int]:
        return list(range(self.num_skills))

    @property
    def act_history(self) -> int:
        return 1

    def episode_rewards(self, obs: np.ndarray, skill: int) -> None:
        """None: a baseline's reward is its own (a discriminator's, a goal distance), not comparable
        with VGSD's intrinsic reward, so evaluation reports none for it."""
        return None

    @torch.no_grad()
    def act(self, obs: np.ndarray, skill: int, explore: bool = False) -> np.ndarray:
        x = self.normalizer(torch.as_tensor(obs, dtype=torch.float32)[None])
        inp, pol = self.policy_input(x, self.meta_condition(torch.tensor([skill])))
        return self.ddpg.act(inp, pol, explore)[0].numpy().astype(np.float64)

    def learn(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        metrics = self.learn_aux(replay, prior, rng)
        for _ in range(replay.T // self.cfg.update_every):
            metrics.update(self.update(replay, rng))
        return metrics

    def update(
        self, replay: EpisodeReplay, rng: np.random.Generator, task_reward: TaskReward | None = None
    ) -> dict[str, float]:
        """One DDPG update on the method's reward, or on ``task_reward`` (phase 3; no relabelling)."""
        n = self.cfg.nstep
        b = replay.sample(self.cfg.batch_size, n, self.cfg.reward_horizon, rng)
        raw = torch.as_tensor(b["obs_seq"])
        obs_seq = self.normalizer(raw)
        with torch.no_grad():
            if task_reward is not None:
                cond = self.meta_condition(torch.as_tensor(b["skill"]))
                rew = task_reward(raw[:, 1:])
            else:
                cond = self.batch_condition(replay, b, rng)
                rew = self.rewards(obs_seq, raw, cond)
        inp, pol = self.policy_input(obs_seq[:, 0], cond)
        next_inp, _ = self.policy_input(obs_seq[:, n], cond)
        metrics = self.ddpg.update(inp, pol, torch.as_tensor(b["action"]), rew, next_inp)
        metrics["reward"] = rew.mean().item()
        return metrics


class ScratchDDPG(DDPGLearner):
    """Phase 3's reference: one DDPG policy that starts from nothing (no skills, no prior)."""

    def __init__(self, cfg: VGSDConfig, obs_dim: int, action_dim: int) -> None:
        super().__init__(cfg.updated({"num_skills": 1}), None, action_dim, num_policies=1, obs_dim=obs_dim)

"""The intrinsic reward (the paper's r = w_v·phi(x, z)ᵀpsi(x_{t+k}) + matching term), read for
one transition, an episode or a replay batch, and the cache of its per-state terms."""

from __future__ import annotations

import numpy as np
import torch

from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.nets import one_hot
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.reward_cache import FrozenRewardCache
from vgsd_ros.learning.skill_model import SkillModel
from vgsd_ros.learning.value_model import ValueModel


class IntrinsicReward:
    """The reward part of ``VGSDAgent``: it reads the agent's normaliser, skill model (q_enc) and
    value model (phi, psi), and keeps their per-state terms of each replay while they are frozen
    (``cached``; off where the value model learns in phase 2, as the adaptation ablation's does)."""

    def __init__(
        self, cfg: VGSDConfig, normalizer: ObsNormalizer, skills: SkillModel, value: ValueModel, cached: bool = True
    ) -> None:
        self.cfg, self.normalizer, self.skills, self.value = cfg, normalizer, skills, value
        self.num_skills = cfg.num_skills
        self.cached = cached
        self._caches: list[FrozenRewardCache] = []

    def compute_intr_reward(
        self, x: torch.Tensor, skill: torch.Tensor, x_future: torch.Tensor, x_next: torch.Tensor
    ) -> torch.Tensor:
        """r = w_v·phi(x_t, z)ᵀpsi(x_{t+k}) + sign·w_m·||z − q_enc(x_{t+1})||² on normalised inputs.

        The matching term is read on the state the action led to, so it credits that action.
        """
        return self.reward_of_terms(
            self.value.phi(x, skill), skill, self.value.psi(x_future), self.skills.encode(x_next)
        )

    def reward_of_terms(
        self, phi: torch.Tensor, skill: torch.Tensor, psi_future: torch.Tensor, q_next: torch.Tensor
    ) -> torch.Tensor:
        """``compute_intr_reward`` from its per-state terms: phi(x, z), psi(x_future) and q_enc(x_next)."""
        return self.cfg.value_weight * ValueModel.similarity(phi, psi_future) + self.match_term(skill, q_next)

    def match_term(self, skill: torch.Tensor, q_next: torch.Tensor) -> torch.Tensor:
        """The reward's matching part, −w_m·||z − q_enc(x_{t+1})||², from q_enc(x_{t+1}): a
        function of the next state alone. Algorithm 1 prints +; a matching reward must penalise
        the distance (docs/decisions.md)."""
        return -self.cfg.match_weight * (one_hot(skill, self.num_skills) - q_next).pow(2).sum(-1)

    @torch.no_grad()
    def state_reward_terms(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """phi(x, z) for every skill (N × K × R), psi(x) (N × R) and q_enc(x) (N × K) of raw states N × D."""
        x = self.normalizer(raw)
        N, K = len(x), self.num_skills
        phi = self.value.phi(x.repeat_interleave(K, 0), torch.arange(K).repeat(N)).reshape(N, K, -1)
        return phi, self.value.psi(x), self.skills.encode(x)

    def frozen_reward_cache(self, replay: EpisodeReplay) -> FrozenRewardCache | None:
        """``replay``'s per-state reward terms, brought up to date; None where they are not kept
        (``cached`` off: the value model learns in phase 2, so the terms would go stale)."""
        if not self.cached:
            return None
        # one cache per replay: the robot's own and the prior's demonstrations (prior_demos.py)
        cache = next((c for c in self._caches if c.replay is replay), None)
        if cache is None:
            cache = FrozenRewardCache(replay, self.num_skills, self.cfg.repr_dim)
            self._caches = self._caches[-1:] + [cache]  # at most two: an earlier replay is let go
        cache.sync(self.state_reward_terms)
        return cache

    def models_changed(self) -> None:
        """Drop the cached reward terms: the skill or value model has just changed."""
        self._caches = []

    @torch.no_grad()
    def reward_for(self, obs: np.ndarray, skill: int, obs_future: np.ndarray, obs_next: np.ndarray) -> float:
        """The intrinsic reward for one transition, on raw observations (the reward node's call)."""
        t = lambda a: self.normalizer(torch.as_tensor(np.asarray(a), dtype=torch.float32)[None])  # noqa: E731
        return float(self.compute_intr_reward(t(obs), torch.tensor([skill]), t(obs_future), t(obs_next))[0])

    @torch.no_grad()
    def episode_rewards(self, obs: np.ndarray, skill: int) -> np.ndarray:
        """The reward of each step of one episode (``obs``: T+1 raw observations), read as in
        training (``reward_timing``), with the k-step partner clipped at the episode's ends."""
        T, k = len(obs) - 1, self.cfg.reward_horizon
        x = self.normalizer(torch.as_tensor(np.asarray(obs), dtype=torch.float32))
        t = torch.arange(T)
        z = torch.full((T,), skill)
        if self.cfg.reward_timing == "causal":
            return self.compute_intr_reward(x[(t + 1 - k).clamp_min(0)], z, x[t + 1], x[t + 1]).numpy()
        return self.compute_intr_reward(x[t], z, x[(t + k).clamp_max(T)], x[t + 1]).numpy()

    @torch.no_grad()
    def batch_rewards(self, b: dict[str, np.ndarray], skill: torch.Tensor, replay: EpisodeReplay) -> torch.Tensor:
        """The n intrinsic rewards of each row of a batch ``b`` of ``replay`` under ``skill`` (B × n),
        read by ``reward_timing``; from the states' cached terms where they are kept."""
        cache = self.frozen_reward_cache(replay)
        n = b["obs_seq"].shape[1] - 1
        next_t = b["t"][:, None] + 1 + np.arange(n)
        causal = self.cfg.reward_timing == "causal"
        if cache is not None:
            # r_t for arriving at x_{t+1} from x_{t+1−k} (causal) or for x_{t+k} from x_t (forward)
            x_t, future_t = (b["past_t"], next_t) if causal else (next_t - 1, b["future_t"])
            phi, psi, q = cache.reward_terms(b["episode"], x_t, future_t, next_t, skill)
            return self.reward_of_terms(phi, skill[:, None], psi, q)
        obs_seq = self.normalizer(torch.as_tensor(b["obs_seq"]))
        B = len(skill)
        flat = lambda a: a.reshape(B * n, -1)  # noqa: E731
        nxt = obs_seq[:, 1:]
        if causal:
            # r_t rewards arriving at x_{t+1}: how well x_{t+1} continues the prior's skill
            # from x_{t+1−k}. Known when the action's result is, as the reward node does.
            past = self.normalizer(torch.as_tensor(b["past_seq"]))
            rew = self.compute_intr_reward(flat(past), skill.repeat_interleave(n), flat(nxt), flat(nxt))
        else:
            fut_seq = self.normalizer(torch.as_tensor(b["future_seq"]))
            rew = self.compute_intr_reward(flat(obs_seq[:, :n]), skill.repeat_interleave(n), flat(fut_seq), flat(nxt))
        return rew.reshape(B, n)

"""The intrinsic reward's per-state terms for every replay state, while the phase-1 models are frozen."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from vgsd_ros.data.replay import EpisodeReplay

#: raw states N × D → phi(x, z) for every skill (N × K × R), psi(x) (N × R) and q_enc(x) (N × K)
StateTerms = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


class FrozenRewardCache:
    """phi(x, z) for every skill z, psi(x) and q_enc(x) of each state of one ``EpisodeReplay``,
    computed once when its episode arrives.

    While the skill and value models do not learn (phase 2 of VGSD; not its adaptation ablation) a state's
    terms never change, so a DDPG batch's intrinsic reward is a gather and a dot product instead
    of three MLPs over its B·n states. Memory: K·R + R + K floats a replay state (K 8, R 64,
    30 000 steps: 70 MB).
    """

    def __init__(self, replay: EpisodeReplay, num_skills: int, repr_dim: int) -> None:
        self.replay = replay
        slots = (replay.capacity, replay.T + 1)
        self.phi = torch.zeros(*slots, num_skills, repr_dim)
        self.psi = torch.zeros(*slots, repr_dim)
        self.q = torch.zeros(*slots, num_skills)
        self.synced = 0  # how many of replay.added have their terms here

    def sync(self, terms: StateTerms) -> None:
        """Compute the terms of the episodes added since the last call."""
        replay = self.replay
        new = min(replay.added - self.synced, replay.size)
        if new > 0:
            slots = replay.recent_episodes(new)
            phi, psi, q = terms(torch.as_tensor(replay.obs[slots]).flatten(0, 1))
            shape = (len(slots), replay.T + 1)
            at = torch.as_tensor(slots)
            self.phi[at] = phi.reshape(*shape, *phi.shape[1:])
            self.psi[at] = psi.reshape(*shape, -1)
            self.q[at] = q.reshape(*shape, -1)
        self.synced = replay.added

    def phi_at(self, episode: np.ndarray, t: np.ndarray, skill: torch.Tensor) -> torch.Tensor:
        """phi(x, z) of the states at time ``t`` of replay slots ``episode`` (same shape), skills ``skill``."""
        return self.phi[torch.as_tensor(episode), torch.as_tensor(t), skill.long()]

    def reward_terms(
        self, episode: np.ndarray, x_t: np.ndarray, future_t: np.ndarray, next_t: np.ndarray, skill: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """phi(x, z), psi(x_future) and q_enc(x_next) of n rewards a row: replay slots ``episode``
        and skills ``skill`` (B), time indices B × n."""
        ep = torch.as_tensor(episode)[:, None]
        return (
            self.phi_at(ep, x_t, skill[:, None]),
            self.psi[ep, torch.as_tensor(future_t)],
            self.q[ep, torch.as_tensor(next_t)],
        )

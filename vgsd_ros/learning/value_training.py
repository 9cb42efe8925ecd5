"""Training the skill-conditioned value model (phi, psi) on prior pairs: the box of uniform
negatives and the InfoNCE value loss."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex, sample_future_pairs
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.losses import negatives_only_loss, same_ids, value_infonce_loss
from vgsd_ros.learning.nets import adam
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.value_model import ValueModel

#: future offsets Δ of the value's anchors and their past states are drawn uniformly from 1..this (a whole
#: episode of the shipped priors)
PAIR_HORIZON = 50
#: uniform states around the prior's box, negatives of every anchor: without them the value extrapolated a mode's
#: direction past its end and skills ran into the walls (docs/decisions.md)
NOISE_NEGATIVES = 256
#: how far (a fraction of the prior's range) that box reaches out
NOISE_MARGIN = 0.25
#: the negatives-only loss from uniform anchors (``value_loss``), beside the InfoNCE on the prior's
NOISE_ANCHOR_WEIGHT = 0.1


class ValueTraining:
    """The value part of ``VGSDAgent``: its value model and optimiser, and the box of uniform
    negatives (the agent's buffers ``noise_low``, ``noise_high``), on the agent's normalised
    prior; ``episode_skills`` gives each prior episode's skill (the skill model's), and
    ``models_changed`` is called whenever the value model changes."""

    def __init__(
        self,
        cfg: VGSDConfig,
        normalizer: ObsNormalizer,
        value: ValueModel,
        noise_box: tuple[torch.Tensor, torch.Tensor],
        episode_skills: Callable[[EpisodeIndex], np.ndarray],
        models_changed: Callable[[], None],
    ) -> None:
        self.cfg, self.normalizer, self.value = cfg, normalizer, value
        self.num_skills = cfg.num_skills
        self.noise_low, self.noise_high = noise_box
        self.reward_dim = len(self.noise_low)
        self.episode_skills, self.models_changed = episode_skills, models_changed
        self.optimizer = adam(value.parameters(), cfg.pretrain_lr)

    def fit_noise_box(self, z: torch.Tensor) -> None:
        """The uniform negatives' box around the normalised prior frames ``z``, widened by ``NOISE_MARGIN``."""
        low, high = z.min(0).values, z.max(0).values
        margin = NOISE_MARGIN * (high - low)
        self.noise_low.copy_(low - margin)
        self.noise_high.copy_(high + margin)

    @torch.no_grad()
    def widen_noise_box(self, states: np.ndarray) -> None:
        """Widen the uniform negatives' box to cover raw ``states`` (the agent's, in phase 2).

        The value model has no data on states the prior never visits; left alone there, it
        extrapolated a mode's direction past the mode's end, and skills ran on into the walls.
        """
        z = self.normalizer(torch.as_tensor(states, dtype=torch.float32).reshape(-1, self.normalizer.mean.numel()))
        z = z[:, : self.reward_dim]
        self.noise_low.copy_(torch.minimum(self.noise_low, z.min(0).values))
        self.noise_high.copy_(torch.maximum(self.noise_high, z.max(0).values))

    def noise_states(self, n: int) -> torch.Tensor:
        """Uniform states over the prior's box (normalised) widened by ``NOISE_MARGIN``."""
        return self.noise_low + (self.noise_high - self.noise_low) * torch.rand(n, self.reward_dim)

    def prior_batch(self, index: EpisodeIndex, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """Normalised x_t, episode ids, a past state x_{t−Δ'} (Δ' uniform in 1..PAIR_HORIZON),
        whether there is one, and the value's positive x_{t+k} (k = reward_horizon)."""
        b = sample_future_pairs(index, self.cfg.pretrain_batch, PAIR_HORIZON, rng, self.cfg.reward_horizon)
        n = lambda a: self.normalizer(torch.as_tensor(a))  # noqa: E731
        return n(b.x), torch.as_tensor(b.episode), n(b.x_past), torch.as_tensor(b.has_past), n(b.x_step)

    def value_loss(
        self, index: EpisodeIndex, rng: np.random.Generator, agent_futures: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Cosine InfoNCE on prior pairs, each labelled with the skill its episode expresses.

        ``agent_futures`` (normalised states the agent reached; the adaptation ablation's) join as
        negatives of every prior anchor and of every uniform anchor.
        """
        x, ep, xp, has_past, x_pos = self.prior_batch(index, rng)
        # The positive is the state k steps ahead, the pair the reward asks about; the label the
        # skill the pair's episode expresses: a skill is what the whole trajectory does. Read in
        # a future state instead, the last leg of a path that ends where another mode ends
        # (PointMass detour) took the other mode's label, and its skill had no value there.
        skill = torch.as_tensor(self.episode_skills(index))[ep]
        negatives = [agent_futures] if agent_futures is not None else []
        negatives.append(self.noise_states(NOISE_NEGATIVES))
        extra = self.value.psi(torch.cat(negatives))
        # a state before x_t is a negative of its own anchor: the value has a direction
        past = self.value.psi(xp)
        psi_future = self.value.psi(x_pos)
        loss = value_infonce_loss(
            self.value.phi(x, skill),
            psi_future,
            same_ids(ep),
            self.cfg.value_temperature,
            extra,
            1.0,
            past,
            has_past,
        )
        # From states the prior never visits, no future is likely: lower phi there for all.
        noise = self.noise_states(len(x))
        z = torch.as_tensor(rng.integers(self.num_skills, size=len(x)))
        futures = psi_future
        if agent_futures is not None:
            # Nor is reaching where the agent went. The adaptation pushes psi of the agent's
            # futures away from phi of the prior's anchors, and this term pushes phi off the
            # prior away from psi of the prior's futures: both into the same part of the
            # sphere, so phi(x)ᵀpsi(x) rose wherever the agent went off the prior (diagonal:
            # staying at the wall beyond a mode, from about 0 to +1.7–2.0 a step, nearly a
            # mode end's value), and skills ran on into the walls. ``extra`` starts with them.
            futures = torch.cat([futures, extra[: len(agent_futures)]])
        every = torch.ones(len(x), len(futures), dtype=torch.bool)
        return loss + NOISE_ANCHOR_WEIGHT * negatives_only_loss(
            self.value.phi(noise, z), futures, every, self.cfg.value_temperature
        )

    def value_step(self, index: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """One step of the value model on prior pairs (phase 1)."""
        loss = self.value_loss(index, rng)
        self.step(loss)
        return {"value_loss": loss.item()}

    def step(self, loss: torch.Tensor) -> None:
        self.models_changed()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()

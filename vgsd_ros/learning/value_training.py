"""Training the skill-conditioned value model (phi, psi) on prior pairs: the normaliser and the
box of uniform negatives, the InfoNCE value loss, and the agent-data adaptation (negatives only)."""

from __future__ import annotations

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex, sample_future_pairs
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.losses import negatives_only_loss, same_ids, value_infonce_loss
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.skill_model import SkillModel
from vgsd_ros.learning.value_model import ValueModel


class ValueTraining:
    """The value part of ``VGSDAgent``: its value model and optimiser, the normaliser it fits on
    the prior, and the noise box of uniform negatives (buffers ``noise_low``, ``noise_high``)."""

    cfg: VGSDConfig
    num_skills: int
    reward_dim: int
    obs_dim: int
    normalizer: ObsNormalizer
    skills: SkillModel
    value: ValueModel
    noise_low: torch.Tensor
    noise_high: torch.Tensor

    def fit_normalizer(self, index: EpisodeIndex) -> None:
        frames = index.frames.reshape(len(index.frames), -1)  # finite and within float32 (EpisodeIndex)
        self.normalizer.fit(frames, shared=self.cfg.obs_scaling == "shared")
        z = self.normalizer(torch.as_tensor(frames))
        low, high = z.min(0).values, z.max(0).values
        margin = self.cfg.noise_margin * (high - low)
        self.noise_low.copy_(low - margin)
        self.noise_high.copy_(high + margin)

    @torch.no_grad()
    def widen_noise_box(self, states: np.ndarray) -> None:
        """Widen the uniform negatives' box to cover raw ``states`` (the agent's, in phase 2).

        The value model has no data on states the prior never visits; left alone there, it
        extrapolated a mode's direction past the mode's end, and skills ran on into the walls.
        """
        z = self.normalizer(torch.as_tensor(states, dtype=torch.float32).reshape(-1, self.obs_dim))[
            :, : self.reward_dim
        ]
        self.noise_low.copy_(torch.minimum(self.noise_low, z.min(0).values))
        self.noise_high.copy_(torch.maximum(self.noise_high, z.max(0).values))

    def noise_states(self, n: int) -> torch.Tensor:
        """Uniform states over the prior's box (normalised) widened by ``noise_margin``."""
        return self.noise_low + (self.noise_high - self.noise_low) * torch.rand(n, self.reward_dim)

    def _prior_batch(self, index: EpisodeIndex, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """Normalised x_t, x_{t+Δ} (Δ uniform in 1..horizon), episode ids, a past state, whether
        there is one, and the value's positive (x_{t+k} or x_{t+Δ}, by ``value_future``)."""
        step = self.cfg.reward_horizon if self.cfg.value_future == "reward_horizon" else None
        b = sample_future_pairs(index, self.cfg.pretrain_batch, self.cfg.horizon, rng, step)
        n = lambda a: self.normalizer(torch.as_tensor(a))  # noqa: E731
        return n(b.x), n(b.x_future), torch.as_tensor(b.episode), n(b.x_past), torch.as_tensor(b.has_past), n(b.x_step)

    def value_loss(
        self, index: EpisodeIndex, rng: np.random.Generator, agent_futures: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Cosine InfoNCE on prior pairs, each labelled with the skill its future expresses.

        ``agent_futures`` (normalised states the agent reached) join as negatives of every prior
        anchor: the ``prior_anchors`` reading of the agent-data adaptation; with
        ``noise_agent_negatives``, of every uniform anchor too.
        """
        x, xf, ep, xp, has_past, x_pos = self._prior_batch(index, rng)
        # The positive is the state k steps ahead, the pair the reward asks about.
        if self.cfg.value_labels == "episode":
            # The skill the pair's episode expresses: a skill is what the whole trajectory does.
            # Read in a future state instead, the last leg of a path that ends where another
            # mode ends (PointMass detour) took the other mode's label, and its skill had no value there.
            skill = torch.as_tensor(self.cached_episode_skills(index))[ep]
        else:
            # the skill q_enc reads in a future up to ``horizon`` ahead ("from here the prior
            # moves into z"), so every skill is labelled from the start of its paths
            skill = self.skills.skill_of(xf)
        negatives = [agent_futures] if agent_futures is not None else []
        if self.cfg.noise_negatives > 0:
            negatives.append(self.noise_states(self.cfg.noise_negatives))
        extra = self.value.psi(torch.cat(negatives)) if negatives else None
        past = self.value.psi(xp) if self.cfg.past_negatives else None
        psi_future = self.value.psi(x_pos)
        loss = value_infonce_loss(
            self.value.phi(x, skill),
            psi_future,
            same_ids(ep),
            self.cfg.value_temperature,
            extra,
            self.cfg.adaptation_weight,
            past,
            has_past,
        )
        if self.cfg.noise_anchor_weight > 0:
            # From states the prior never visits, no future is likely: lower phi there for all.
            noise = self.noise_states(len(x))
            z = torch.as_tensor(rng.integers(self.num_skills, size=len(x)))
            futures = psi_future
            if self.cfg.noise_self_negatives:
                # Nor is staying there, or drifting among such states: without these pairs
                # phi(x)ᵀpsi(x) off the prior was free, and it came out as high as at a mode's
                # end, so skills ran on past their mode into the walls and stayed there.
                futures = torch.cat([psi_future, self.value.psi(noise)])
            if agent_futures is not None and self.cfg.noise_agent_negatives:
                # Nor is reaching where the agent went. The adaptation pushes psi of the agent's
                # futures away from phi of the prior's anchors, and this term pushes phi off the
                # prior away from psi of the prior's futures: both into the same part of the
                # sphere, so phi(x)ᵀpsi(x) rose wherever the agent went off the prior (diagonal:
                # staying at the wall beyond a mode, from about 0 to +1.7–2.0 a step, nearly a
                # mode end's value), and skills ran on into the walls. ``extra`` starts with them.
                futures = torch.cat([futures, extra[: len(agent_futures)]])
            every = torch.ones(len(x), len(futures), dtype=torch.bool)
            loss = loss + self.cfg.noise_anchor_weight * negatives_only_loss(
                self.value.phi(noise, z), futures, every, self.cfg.value_temperature
            )
        return loss

    def value_step(
        self, index: EpisodeIndex, rng: np.random.Generator, replay: EpisodeReplay | None = None
    ) -> dict[str, float]:
        mode = self.cfg.adaptation_negatives if replay is not None and replay.size > 1 else "none"
        agent = None
        if mode != "none":  # one sample of agent pairs serves both adaptation terms
            agent = replay.sample_pairs(self.cfg.pretrain_batch, self.cfg.horizon, rng, self.cfg.adapt_recent_episodes)
        agent_futures = (
            self.normalizer(torch.as_tensor(agent["x_future"])) if mode in ("prior_anchors", "both") else None
        )
        loss = self.value_loss(index, rng, agent_futures)
        out = {"value_loss": loss.item()}
        if mode in ("reached", "unreached", "both"):
            adapt = self.adaptation_loss(agent)
            out["adaptation_loss"] = adapt.item()
            loss = loss + self.cfg.adaptation_weight * adapt
        self._phase1_models_changed()
        self.value_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.value_opt.step()
        return out

    def adaptation_loss(self, b: dict[str, np.ndarray]) -> torch.Tensor:
        """Negatives only, from a sample of agent pairs ``b``: never a positive, so the agent's behaviour is never
        declared good. ``adaptation_negatives`` picks the reading of the paper:

        - ``unreached`` (the design's "futures the agent did not reach"): from agent
          states under z, the futures reached in episodes of other skills.
        - ``reached``: the futures the agent reached (its own and the batch's) are negatives
          from its states. This lowers the value of whatever the agent does, on the prior's
          paths too: in runs on PointMass the reward along each mode's path fell below that of
          stopping short of it.
        """
        x = self.normalizer(torch.as_tensor(b["x"]))
        xf = self.normalizer(torch.as_tensor(b["x_future"]))
        skill = torch.as_tensor(b["skill"])
        if self.cfg.adaptation_negatives in ("reached", "both"):
            is_negative = torch.ones(len(skill), len(skill), dtype=torch.bool)
        else:
            is_negative = skill[:, None] != skill[None, :]
        return negatives_only_loss(
            self.value.phi(x, skill), self.value.psi(xf), is_negative, self.cfg.value_temperature
        )

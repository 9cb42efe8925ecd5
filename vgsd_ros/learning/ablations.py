"""VGSD with one of its parts changed, for Table 1's ablations: the agent-data value adaptation
(the paper's "weakly adversarial" step, off by default) and a policy without its window's fill.
Each is a learner of its own, saved and loaded under its own name."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.losses import negatives_only_loss
from vgsd_ros.learning.value_training import PAIR_HORIZON


@dataclass(frozen=True)
class AdaptationSettings:
    # prior_anchors: the agent's futures are negatives of the prior's anchors | unreached: from agent states
    # under z, the futures reached in episodes of other skills | reached: every future the agent reached |
    # both: prior_anchors and reached (docs/method.md)
    negatives: str = "prior_anchors"
    weight: float = 1.0  # of the reached / unreached loss beside the value loss
    every: int = 2  # a value step every this many DDPG updates
    recent_episodes: int = 20  # adapt against what the policy does now, not its first steps


class AdaptingVGSD(VGSDAgent):
    """VGSD whose value model keeps learning in phase 2, with the agent's own futures as
    negatives only (never a positive, so the agent's behaviour is never declared good). The
    reward's terms change with it, so none are cached: 2.5–3.5× the time of VGSD's phase 2."""

    method = "vgsd-adaptation"

    def __init__(
        self,
        cfg: VGSDConfig,
        obs_dim: int,
        action_dim: int,
        reward_dim: int | None = None,
        settings: AdaptationSettings = AdaptationSettings(),
    ) -> None:
        super().__init__(cfg, obs_dim, action_dim, reward_dim, cached_rewards=False)
        if settings.negatives not in ("prior_anchors", "reached", "unreached", "both"):
            raise ValueError(
                f"adaptation negatives: expected prior_anchors, reached, unreached or both, got {settings.negatives!r}"
            )
        self.settings = settings

    def learn(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """VGSD's updates, with an adaptation step of the value model every ``every`` of them."""
        metrics = self.learn_aux(replay, prior, rng)
        for i in range(replay.T // self.cfg.update_every):
            metrics.update(self.update(replay, rng))
            if (i + 1) % self.settings.every == 0:
                metrics.update(self.adaptation_step(prior, rng, replay))
        return metrics

    def adaptation_step(self, index: EpisodeIndex, rng: np.random.Generator, replay: EpisodeReplay) -> dict[str, float]:
        """One value step on prior pairs with the agent's pairs as negatives (``negatives``)."""
        s, training = self.settings, self.value_training
        mode = s.negatives if replay.size > 1 else "none"
        agent = None
        if mode != "none":  # one sample of agent pairs serves both adaptation terms
            agent = replay.sample_pairs(self.cfg.pretrain_batch, PAIR_HORIZON, rng, s.recent_episodes)
        agent_futures = (
            self.normalizer(torch.as_tensor(agent["x_future"])) if mode in ("prior_anchors", "both") else None
        )
        loss = training.value_loss(index, rng, agent_futures)
        out = {"value_loss": loss.item()}
        if mode in ("reached", "unreached", "both"):
            adapt = self.adaptation_loss(agent)
            out["adaptation_loss"] = adapt.item()
            loss = loss + s.weight * adapt
        training.step(loss)
        return out

    def adaptation_loss(self, b: dict[str, np.ndarray]) -> torch.Tensor:
        """Negatives only, from a sample of agent pairs ``b``:

        - ``unreached`` (the design's "futures the agent did not reach"): from agent states under
          z, the futures reached in episodes of other skills.
        - ``reached``: the futures the agent reached (its own and the batch's) are negatives from
          its states. This lowers the value of whatever the agent does, on the prior's paths too:
          in runs on PointMass the reward along each mode's path fell below that of stopping short.
        """
        x = self.normalizer(torch.as_tensor(b["x"]))
        xf = self.normalizer(torch.as_tensor(b["x_future"]))
        skill = torch.as_tensor(b["skill"])
        if self.settings.negatives in ("reached", "both"):
            is_negative = torch.ones(len(skill), len(skill), dtype=torch.bool)
        else:
            is_negative = skill[:, None] != skill[None, :]
        return negatives_only_loss(
            self.value.phi(x, skill), self.value.psi(xf), is_negative, self.cfg.value_temperature
        )


class VGSDWithoutFill(VGSDAgent):
    """VGSD whose actor and critic do not read how much of their window of recent states is the
    episode's own: at an episode's start a robot that has not moved reads like one back where it began."""

    method = "vgsd-no-window-fill"

    def __init__(self, cfg: VGSDConfig, obs_dim: int, action_dim: int, reward_dim: int | None = None) -> None:
        super().__init__(cfg, obs_dim, action_dim, reward_dim, window_fill=False)


#: every VGSD learner by the name it is saved under
VGSD_LEARNERS: dict[str, type[VGSDAgent]] = {cls.method: cls for cls in (VGSDAgent, AdaptingVGSD, VGSDWithoutFill)}

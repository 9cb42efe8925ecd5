"""Goal-conditioned baselines: GCRL with hindsight relabelling, and DISCERN.

GCRL (Andrychowicz et al. 2017, HER): goal-conditioned DDPG, sparse reward
``-[|x_{t+1} − g| > goal_tolerance]``, goals relabelled with the "future" strategy. The prior
data has no actions, so it enters as goals: each episode's goal is a prior state, and a
fraction of each batch is relabelled with prior states (the mixture of agent and prior data).

DISCERN (Warde-Farley et al. 2019): the same agent, rewarded by a learned goal-achievement
embedding e(x) instead of a distance: e is trained so that an episode's final state picks its
own goal among decoys (the other goals in the batch), and the reward is
``max(0, cos(e(x_{t+1}), e(g)))``.

For the comparison, the K "skills" are K goals: the final states of K prior episodes drawn
without looking at their labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.learner import Batch, DDPGLearner
from vgsd_ros.learning.nets import adam, mlp


@dataclass(frozen=True)
class GoalSettings:
    goal_tolerance: float = 0.05  # m: HER's FetchReach uses 5 cm
    her_future: float = 0.5  # fraction relabelled with a future achieved state (HER: k=4 → 0.8)
    prior_goals: float = 0.3  # fraction relabelled with a random prior state; the rest keep their own
    # DISCERN's embedding
    embed_dim: int = 32
    embed_lr: float = 3e-4
    embed_temperature: float = 0.1
    embed_steps: int = 4  # embedding updates per episode
    embed_batch: int = 128


class GCRL(DDPGLearner):
    """Goal-conditioned DDPG + HER; a "skill" is an index into the goal bank (prior states)."""

    def __init__(
        self, cfg: VGSDConfig, prior: EpisodeIndex, action_dim: int, settings: GoalSettings = GoalSettings()
    ) -> None:
        super().__init__(cfg, prior, action_dim, num_policies=1, cond_dim=prior.obs_dim)
        self.settings = settings
        # goal bank: every prior state; the episode's int "skill" indexes it
        self.register_buffer("goals", torch.as_tensor(prior.frames.reshape(len(prior.frames), -1)))
        ends = prior.starts + prior.lengths - 1
        rng = np.random.default_rng(cfg.seed + 7)
        picked = rng.choice(len(ends), size=cfg.num_skills, replace=cfg.num_skills > len(ends))
        self.register_buffer("eval_goal_ids", torch.as_tensor(ends[picked]))

    def init_meta(self, rng: np.random.Generator) -> int:
        return int(rng.integers(len(self.goals)))

    def eval_skills(self) -> list[int]:
        return [int(i) for i in self.eval_goal_ids]

    def meta_condition(self, goal_ids: torch.Tensor) -> torch.Tensor:
        return self.goals[goal_ids.long()]

    def add_goal(self, goal: np.ndarray) -> int:
        """Put a raw state into the goal bank (a task's target, given to the learner); returns
        the "skill" that commands it."""
        goal = torch.as_tensor(np.asarray(goal, dtype=np.float32)).reshape(1, -1)
        if goal.shape[1] != self.goals.shape[1]:
            raise ValueError(f"goal: expected {self.goals.shape[1]} values (a state), got {goal.shape[1]}")
        self.goals = torch.cat([self.goals, goal])
        return len(self.goals) - 1

    def policy_input(self, x: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``[x, g]`` (the goal a raw state, normalised like x) and the one policy."""
        return torch.cat([x, self.normalizer(goal)], -1), torch.zeros(len(x), dtype=torch.long)

    def batch_condition(self, batch: Batch, rng: np.random.Generator) -> torch.Tensor:
        """Raw goals: HER's "future" (a state the episode reached after x_{t+1}), prior states, or the episode's own."""
        s, b, replay = self.settings, batch.rows, batch.source
        goal = self.meta_condition(torch.as_tensor(b["skill"])).clone()
        u = rng.random(len(goal))
        future = u < s.her_future
        if future.any():
            t = b["t"][future]
            goal[torch.as_tensor(future)] = torch.as_tensor(
                replay.obs[b["episode"][future], rng.integers(t + 1, replay.T + 1)]
            )
        from_prior = (u >= s.her_future) & (u < s.her_future + s.prior_goals)
        if from_prior.any():
            goal[torch.as_tensor(from_prior)] = self.goals[
                torch.as_tensor(rng.integers(len(self.goals), size=int(from_prior.sum())))
            ]
        return goal

    def rewards(self, batch: Batch, goal: torch.Tensor) -> torch.Tensor:
        """HER's sparse reward: 0 on reaching the goal, −1 otherwise."""
        return -((batch.raw_seq[:, 1:] - goal[:, None]).norm(dim=-1) > self.settings.goal_tolerance).float()


class DISCERN(GCRL):
    """GCRL whose reward is a learned goal-achievement similarity."""

    def __init__(
        self, cfg: VGSDConfig, prior: EpisodeIndex, action_dim: int, settings: GoalSettings = GoalSettings()
    ) -> None:
        super().__init__(cfg, prior, action_dim, settings)
        self.embed = mlp(prior.obs_dim, cfg.hidden, settings.embed_dim)
        self.embed_opt = adam(self.embed.parameters(), settings.embed_lr)

    def embedding(self, x: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.embed(x), dim=-1)

    def rewards(self, batch: Batch, goal: torch.Tensor) -> torch.Tensor:
        e_goal = self.embedding(self.normalizer(goal))
        return (self.embedding(batch.obs_seq[:, 1:]) * e_goal[:, None]).sum(-1).clamp_min(0.0)

    def learn_aux(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """Each sampled episode's final state must pick its own commanded goal among the batch's."""
        s = self.settings
        loss = torch.zeros(())
        for _ in range(s.embed_steps):
            ep = rng.integers(replay.size, size=min(s.embed_batch, replay.size))
            final = self.embedding(self.normalizer(torch.as_tensor(replay.obs[ep, -1])))
            goal_ids = torch.as_tensor(replay.skill[ep])
            goals = self.embedding(self.normalizer(self.goals[goal_ids]))
            logits = final @ goals.T / s.embed_temperature
            # episodes that were given the same goal are not decoys of each other
            same = (goal_ids[:, None] == goal_ids[None, :]) & ~torch.eye(len(ep), dtype=torch.bool)
            loss = F.cross_entropy(logits.masked_fill(same, float("-inf")), torch.arange(len(ep)))
            self.embed_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.embed_opt.step()
        return {"embed_loss": loss.item()}

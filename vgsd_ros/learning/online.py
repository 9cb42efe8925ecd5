"""Phase 2 over a live graph, episode by episode, without ROS: ``trainer_node`` picks a skill,
resets the sim and feeds what comes back (states, commands); this keeps the replay, learns after
each episode and says when to save. The in-process loop is ``train.train_skills``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.train import REPLAY_SIZE, episode_distances


@dataclass
class EpisodeResult:
    """What one finished episode did: ``kept`` False where it was dropped (``reason``)."""

    kept: bool
    metrics: dict[str, float] = field(default_factory=dict)
    save: bool = False  # a checkpoint is due
    finished: bool = False  # the run's steps are done
    reason: str = ""


class OnlineEpisodes:
    """One skill an episode: ``start_episode`` → ``begin`` (the sim's episode marker) → ``T + 1``
    states via ``add_state`` and ``T`` commands via ``add_command`` → ``finish``."""

    def __init__(
        self,
        agent: VGSDAgent,
        prior: EpisodeIndex,
        *,
        episode_length: int,
        action_dim: int,
        env_steps: int = 0,
        save_every_episodes: int = 20,
    ) -> None:
        cfg = agent.cfg
        self.agent, self.prior, self.T, self.action_dim = agent, prior, episode_length, action_dim
        self.replay = EpisodeReplay(REPLAY_SIZE, episode_length, agent.obs_dim, action_dim)
        self.rng = np.random.default_rng(cfg.seed + 2)
        self.env_steps = env_steps
        self.target_steps = env_steps + cfg.train_steps
        self.save_every_episodes = save_every_episodes
        self.episodes_done = 0
        self.skill = -1
        self.collecting = False
        self.states: list[np.ndarray] = []
        self.commands: list[np.ndarray] = []
        self.rewards: list[float] = []

    @property
    def complete(self) -> bool:
        """Whether the episode has all its states (the reset's and one after each command)."""
        return len(self.states) == self.T + 1

    def start_episode(self) -> int:
        """The next episode's skill. Commands are kept from here on: the answer to the first
        state can overtake the episode marker, and a late answer to the last episode's final
        state can come first (``finish`` keeps the last T)."""
        self.skill = self.agent.init_meta(self.rng)
        self.commands = []
        return self.skill

    def begin(self) -> None:
        """The sim's episode marker: the states from here are this episode's."""
        self.states, self.rewards = [], []
        self.collecting = True

    def add_state(self, obs: np.ndarray) -> None:
        if self.collecting and not self.complete:
            self.states.append(np.asarray(obs, dtype=np.float64))

    def add_command(self, action: np.ndarray) -> None:
        self.commands.append(np.asarray(action, dtype=np.float64))

    def add_reward(self, reward: float) -> None:
        if self.collecting:
            self.rewards.append(float(reward))

    def finish(self) -> EpisodeResult:
        """Store the complete episode, learn from the replay once the seed phase's worth of
        steps is in, and say whether a checkpoint is due."""
        self.collecting = False
        commands = self.commands[-self.T :]  # a stale command from before the reset comes first
        if len(commands) != self.T:
            return EpisodeResult(False, reason=f"episode dropped: {len(commands)} commands for {self.T} steps")
        obs = np.stack(self.states)
        self.replay.add_episode(obs, np.stack(commands), self.skill)
        self.env_steps += self.T
        self.episodes_done += 1
        cfg = self.agent.cfg
        metrics = {
            "live_intrinsic_reward": float(np.mean(self.rewards)) if self.rewards else 0.0,
            **episode_distances(obs, self.skill),
        }
        if self.replay.num_steps >= min(cfg.seed_frames, cfg.train_steps // 2):
            metrics.update(self.agent.learn(self.replay, self.prior, self.rng))
        finished = self.env_steps >= self.target_steps
        save = finished or self.episodes_done % self.save_every_episodes == 0
        return EpisodeResult(True, metrics, save=save, finished=finished)

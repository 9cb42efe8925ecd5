"""Phase 2 over live graphs, without ROS: one learner, fed by one robot or a fleet of them.

``trainer_node`` keeps a ``RobotEpisode`` for each robot, filled from that robot's topics
(its states and commands from its sim's reset on), and hands each complete
episode to ``OnlineLearner``, which stores it tagged by its robot, makes the updates one
episode is due and says when to save and when the run's steps are done. The in-process loop is
``train.train_skills``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from msg_adapters import weights_spec
from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.module_state import load_module_weights, module_weights
from vgsd_ros.learning.train import REPLAY_SIZE, episode_distances, exploration_stddev

IDLE, RESETTING, COLLECTING = "idle", "resetting", "collecting"
#: beside the actor's arrays in the weights the robots get: the exploration noise to act with
EXPLORATION_STDDEV = "exploration_stddev"


def actor_arrays(agent: VGSDAgent, env_step: int) -> dict[str, np.ndarray]:
    """What the robots' policies get after an update: the actor's weights and the exploration
    noise of phase 2's schedule at ``env_step`` (``train.exploration_stddev``), as in-process."""
    return {**module_weights(agent.actor), EXPLORATION_STDDEV: np.array(exploration_stddev(agent.cfg, env_step))}


def actor_arrays_spec(agent: VGSDAgent) -> dict[str, tuple[tuple[int, ...], str]]:
    """The names, shapes and dtypes a policy accepts in ``actor_arrays``' message."""
    return {**weights_spec(module_weights(agent.actor)), EXPLORATION_STDDEV: ((), "float64")}


def load_actor_arrays(agent: VGSDAgent, arrays: dict[str, np.ndarray]) -> None:
    """``actor_arrays`` into a policy's agent: its actor's weights, its exploration noise."""
    arrays = dict(arrays)
    agent.set_exploration(float(arrays.pop(EXPLORATION_STDDEV)))
    load_module_weights(agent.actor, arrays)


@dataclass
class EpisodeResult:
    """What one finished episode did: ``kept`` False where it was dropped (``reason``)."""

    kept: bool
    metrics: dict[str, float] = field(default_factory=dict)
    save: bool = False  # a checkpoint is due
    finished: bool = False  # the run's steps are done
    reason: str = ""


@dataclass
class CollectedEpisode:
    """One robot's complete episode, as ``RobotEpisode.take`` gives it to the learner."""

    robot: int
    skill: int
    obs: np.ndarray  # (T+1) × D
    commands: np.ndarray  # T × A


class RobotEpisode:
    """One robot's episode as its topics bring it in: ``start(skill)`` (the skill is published
    and the sim reset) → ``begin(first_stamp)`` (the reset's answer: the stamp of the episode's
    first state) → ``T + 1`` states via ``add_state`` and the commands via ``add_command`` →
    ``take`` once ``ready``.

    Messages of different topics can come in any order, so nothing here relies on it. States
    are told apart by their stamps (the sim's clock): those from ``first_stamp`` on are the
    episode's, one per stamp (a lockstep sim republishes a state that waits for its command).
    Commands are matched to the sim's steps by DDS source timestamps: in lockstep the sim takes
    a step for each command it receives and publishes the state it reached, so the T commands
    it stepped with are the last T published before the episode's last state, in order. The
    first of them can be an answer to the last episode's final state that reached the sim after
    its reset (it stepped with it all the same), so commands are kept across episodes. This
    needs the sim and the policy on one clock (one robot's computer), not the trainer.

    ``heard`` is when the robot last sent anything, so a robot that stopped can be told from one
    that is slow."""

    def __init__(self, index: int, name: str, episode_length: int) -> None:
        self.index, self.name, self.T = index, name, episode_length
        self.phase = IDLE
        self.skill = -1
        self.heard = -np.inf
        self.first_stamp: int | None = None
        self.states: list[tuple[int, int, np.ndarray]] = []  # (stamp, source timestamp, obs)
        self.commands: list[tuple[int, np.ndarray]] = []  # (source timestamp, command)

    @property
    def busy(self) -> bool:
        return self.phase != IDLE

    @property
    def complete(self) -> bool:
        """Whether the episode has all its states (the reset's and one after each step)."""
        return self.phase == COLLECTING and len(self.states) == self.T + 1

    @property
    def ready(self) -> bool:
        """Complete, and every command it stepped with is in: the last step's, sent after the
        state before the last, comes on a topic of its own and can come after the last state."""
        if not self.complete:
            return False
        before_last = self.states[-2][1]
        return any(before_last < t < self.states[-1][1] for t, _ in self.commands)

    def start(self, skill: int, now: float) -> None:
        """A new episode under ``skill``: the reset is asked for; states and commands are kept
        from here on, the episode's picked out by ``begin``."""
        self.skill, self.phase, self.heard = skill, RESETTING, now
        self.first_stamp = None
        self.states = []

    def begin(self, first_stamp: int, now: float) -> None:
        """The reset's answer: the episode's first state carries ``first_stamp``."""
        self.heard = now
        if self.phase != RESETTING:
            return
        self.first_stamp, self.phase = first_stamp, COLLECTING
        self.states = [s for s in self.states if s[0] >= first_stamp][: self.T + 1]

    def add_state(self, obs: np.ndarray, stamp: int, source_timestamp: int, now: float) -> None:
        self.heard = now
        if not self.busy or (self.states and stamp <= self.states[-1][0]):
            return  # idle, or a republished (or older) state
        if self.phase == COLLECTING and (stamp < self.first_stamp or self.complete):
            return
        if self.phase == RESETTING and len(self.states) > 4 * self.T:
            del self.states[0]  # the reset's answer is late: keep the newest only
        self.states.append((stamp, source_timestamp, np.asarray(obs, dtype=np.float64)))

    def add_command(self, action: np.ndarray, source_timestamp: int, now: float) -> None:
        self.heard = now
        self.commands.append((source_timestamp, np.asarray(action, dtype=np.float64)))
        if len(self.commands) > 2 * self.T + 8:  # enough for an episode and what came between two
            del self.commands[0]

    def _episode_commands(self) -> list[np.ndarray]:
        last = self.states[-1][1]
        return [a for t, a in sorted(self.commands, key=lambda c: c[0]) if t < last][-self.T :]

    def take(self) -> CollectedEpisode:
        """The complete episode, the robot idle again; a ValueError (the reason) if it is short of
        commands (the robot's first, or some were lost)."""
        self.phase = IDLE
        commands = self._episode_commands()
        if len(commands) != self.T:
            raise ValueError(f"episode dropped: {len(commands)} commands for {self.T} steps")
        obs = np.stack([s[2] for s in self.states])
        return CollectedEpisode(self.index, self.skill, obs, np.stack(commands))

    def drop(self) -> None:
        """Give up the episode under way (the robot went silent): the robot is idle again."""
        self.phase = IDLE


class OnlineLearner:
    """Phase 2's learner over live graphs: skills picked per episode, every robot's episodes in
    one replay (each tagged by its robot), the updates one episode of T steps is due after
    each, the run done after ``train_steps``."""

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
        self.steps_by_robot: dict[int, int] = {}

    @property
    def finished(self) -> bool:
        return self.env_steps >= self.target_steps

    def wants_episode(self, under_way: int) -> bool:
        """Whether one more episode is needed, with ``under_way`` others started or waiting to be learnt."""
        return self.env_steps + (under_way + 1) * self.T <= self.target_steps

    def next_skill(self) -> int:
        """The skill of the next episode, of whichever robot."""
        return self.agent.init_meta(self.rng)

    def add_episode(self, episode: CollectedEpisode) -> EpisodeResult:
        """Store the episode, learn from the replay once the seed phase's worth of steps is in,
        and say whether a checkpoint is due."""
        if self.finished:
            return EpisodeResult(False, reason="episode dropped: the run's steps are done")
        self.replay.add_episode(episode.obs, episode.commands, episode.skill, source=episode.robot)
        self.env_steps += self.T
        self.episodes_done += 1
        self.steps_by_robot[episode.robot] = self.steps_by_robot.get(episode.robot, 0) + self.T
        cfg = self.agent.cfg
        metrics = episode_distances(episode.obs, episode.skill)
        if self.replay.num_steps >= min(cfg.seed_frames, cfg.train_steps // 2):
            metrics.update(self.agent.learn(self.replay, self.prior, self.rng))
        save = self.finished or self.episodes_done % self.save_every_episodes == 0
        return EpisodeResult(True, metrics, save=save, finished=self.finished)

"""The learner every method is: a skill- or goal-conditioned DDPG policy on normalised inputs,
n-step updates and one seed phase. VGSD and each baseline say only what the policy is
conditioned on and what its reward is; a phase-2 update reads top to bottom in ``update``:
sample, reward, DDPG step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import DDPG, TaskReward
from vgsd_ros.learning.normalizer import ObsNormalizer

#: the batch fields that follow a row when the robot's rows and the demonstrations' are joined
_JOINED = ("action", "skill", "history_seq", "t")
#: the share of a demonstration's joint noise (``demo_joint_noise``) its corrected command undoes
#: in one step. Imitated alone on 3 seeds, noise 0.02 rad: half 3 of 6 tasks, all 4; noise 0.08
#: rad, half: 5 of 6 (docs/kitchen.md). Undoing part of a move each step still returns the arm
#: to the demonstrated path, as a servo's gain below one does, without overshooting it.
NOISE_CORRECTION = 0.5


@dataclass
class Batch:
    """One sample of transitions: ``rows`` as ``EpisodeReplay.sample`` gives them, the replay they
    come from, and x_t … x_{t+n} raw and normalised (B × n+1 × D)."""

    rows: dict[str, np.ndarray]
    source: EpisodeReplay
    raw_seq: torch.Tensor
    obs_seq: torch.Tensor


class DDPGLearner(nn.Module):
    """A skill- or goal-conditioned DDPG learner with a method-specific reward.

    The actor and critic see the last ``history`` normalised states (with ``window_fill``, how
    much of that window is the episode's own), ``c`` (``cond_dim`` conditioning values, e.g. a
    goal) and a one-hot over ``num_policies`` (the skill; 1 for goal-conditioned and single
    policies). Subclasses give ``meta_condition`` / ``batch_condition`` (what the policy is
    conditioned on when acting and for each sampled transition), ``policy_input`` and ``rewards``
    (its reward for each of the n steps), and may add their own ``learn_aux``; a learner with
    ``demos`` draws part of each phase-2 batch from them and imitates their commands (TD3+BC).
    """

    #: the name of the mean reward in a phase-2 update's metrics
    reward_name = "reward"

    def __init__(
        self,
        cfg: VGSDConfig,
        prior: EpisodeIndex | None,
        action_dim: int,
        *,
        num_policies: int,
        cond_dim: int = 0,
        obs_dim: int | None = None,
        history: int = 1,
        window_fill: bool = True,
        joints: int = 0,
    ) -> None:
        """``joints``: how many of the observation's last values are the robot's joint readings
        (what ``actor_inputs: joints`` reads)."""
        super().__init__()
        self.cfg = cfg
        self.obs_dim = obs_dim if obs_dim is not None else prior.obs_dim
        self.action_dim, self.num_policies, self.cond_dim = action_dim, num_policies, cond_dim
        self.num_skills = cfg.num_skills  # the K behaviours the comparison rolls out
        self.history = history
        # a single state has no padding to tell apart
        self.reads_fill = bool(window_fill and history > 1)
        self.normalizer = ObsNormalizer(self.obs_dim)
        if prior is not None:
            self.normalizer.fit(prior.frames.reshape(len(prior.frames), -1))
        self.ddpg = DDPG.from_config(cfg, self.obs_dim * history + self.reads_fill + cond_dim, num_policies, action_dim)
        self.joints = joints
        self.set_actor_inputs(cfg.actor_inputs)
        self.demos: EpisodeReplay | None = None  # demonstrations with commands and skills (demo_fraction)
        # J × A, the controller's commands per rad of each joint's move (Env.command_gains): the
        # corrective labels of ``demo_joint_noise``
        self.demo_command_gains: torch.Tensor | None = None
        # A: 1 for each command the actor imitates the demonstrations' in, 0 where they carry
        # nothing to imitate (a joint the video does not show: ``joint_reader_min_explained``); None: all
        self.demo_imitated: torch.Tensor | None = None

    # ----- what subclasses define -----
    def meta_condition(self, skills: torch.Tensor) -> torch.Tensor:
        """What the policy is conditioned on under ``init_meta``'s values (one per row)."""
        return skills

    def batch_condition(self, batch: Batch, rng: np.random.Generator) -> torch.Tensor:
        """What each sampled transition is trained for (default: its episode's skill or goal)."""
        return self.meta_condition(torch.as_tensor(batch.rows["skill"]))

    def policy_input(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor's input and its one-hot index, for normalised inputs ``x`` under ``cond``."""
        return x, cond

    def rewards(self, batch: Batch, cond: torch.Tensor) -> torch.Tensor:
        """B × n rewards for the steps into x_{t+1} … x_{t+n} of ``batch`` under ``cond``."""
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
        """How many recent states ``act`` reads."""
        return self.history

    def episode_rewards(self, obs: np.ndarray, skill: int) -> np.ndarray | None:
        """None: a baseline's reward is its own (a discriminator's, a goal distance), not comparable
        with VGSD's intrinsic reward, so evaluation reports none for it."""
        return None

    @property
    def actor(self) -> nn.Module:
        """The policy (``Actor``): what an actor process and a code search need of a learner."""
        return self.ddpg.actor

    @torch.no_grad()
    def critic_values(
        self, inputs: torch.Tensor, cond: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The twin critics' values of ``actions`` at normalised ``inputs`` (``episode_inputs``) under ``cond``."""
        inp, pol = self.policy_input(inputs, cond)
        return self.ddpg.critic(inp, pol, actions)

    # ----- what phase 3 changes -----
    def set_exploration(self, stddev: float) -> None:
        """The exploration noise of ``act(explore=True)`` and of the target smoothing."""
        self.ddpg.stddev = stddev

    def reset_critic(self) -> None:
        """A fresh critic (and its target and optimiser): values learnt from nothing."""
        self.ddpg.reset_critic()

    def set_actor_lr(self, lr: float) -> None:
        for group in self.ddpg.actor_opt.param_groups:
            group["lr"] = lr

    def set_actor_learning(self, learn: bool) -> None:
        """False: updates train the critic alone (phase 3's warm-up)."""
        self.ddpg.learn_actor = learn

    def set_actor_inputs(self, inputs: str) -> None:
        """What the actor reads (``actor_inputs``): ``all`` its input, or ``joints``, the joint
        readings of each state of its window (and the window's fill and the conditioning values)."""
        if inputs == "all":
            self.ddpg.actor.input_mask = None
            return
        if inputs != "joints":
            raise ValueError(f"actor_inputs: expected all or joints, got {inputs!r}")
        if not 0 < self.joints <= self.obs_dim:
            raise ValueError(
                f"actor_inputs: joints needs joint readings after what the prior shows in the observation; this "
                f"learner's {self.obs_dim} values are all the prior's (a state prior, or a method without a camera)"
            )
        state = torch.cat([torch.zeros(self.obs_dim - self.joints), torch.ones(self.joints)])
        rest = torch.ones(self.reads_fill + self.cond_dim)  # the window's fill and the conditioning values
        self.ddpg.actor.input_mask = torch.cat([state.repeat(self.history), rest])

    # ----- inputs: a window of recent states -----
    def window_fill(self, steps: np.ndarray) -> torch.Tensor:
        """How much of the window of recent states ending at each step of ``steps`` (any shape)
        is the episode's own, min(t + 1, h) / h, as a trailing input (… × 1). Padded with the
        first state at an episode's start, a window of a robot that has not yet moved reads like
        one of a robot back where it began; this tells them apart."""
        h = self.history
        return torch.as_tensor(np.minimum(np.asarray(steps) + 1, h) / h, dtype=torch.float32)[..., None]

    def window_input(self, obs: np.ndarray) -> torch.Tensor:
        """The normalised input (1 × h·D, and the window's fill) from raw ``obs``: one observation,
        D, or the recent ones, oldest first, n × D. The last h are read; the oldest is repeated
        where there are fewer (as training clips windows at an episode's start)."""
        h = self.history
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        window = obs[-h:] if len(obs) >= h else np.concatenate([np.repeat(obs[:1], h - len(obs), 0), obs])
        window = self.normalizer(torch.as_tensor(window)).reshape(1, -1)
        if not self.reads_fill:
            return window
        return torch.cat([window, self.window_fill(np.array([len(obs) - 1]))], 1)  # the episode's states so far

    @torch.no_grad()
    def episode_inputs(self, obs: np.ndarray) -> torch.Tensor:
        """The inputs at each step t = 0..T−1 of one episode (``obs``: T+1 raw observations), as
        training builds them: the last h states, clipped at the episode's start, and the fill."""
        x = self.normalizer(torch.as_tensor(np.asarray(obs), dtype=torch.float32))
        T, h = len(x) - 1, self.history
        idx = (torch.arange(T)[:, None] - torch.arange(h - 1, -1, -1)[None]).clamp_min(0)
        inputs = x[idx].flatten(1)
        return torch.cat([inputs, self.window_fill(np.arange(T))], 1) if self.reads_fill else inputs

    def step_inputs(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """The normalised inputs at x_t and x_{t+n} of each row of ``batch``."""
        n = batch.obs_seq.shape[1] - 1
        if self.history == 1:
            return batch.obs_seq[:, 0], batch.obs_seq[:, n]
        windows = self.normalizer(torch.as_tensor(batch.rows["history_seq"])).flatten(2)  # B × n+1 × h·D
        if self.reads_fill:
            windows = torch.cat([windows, self.window_fill(batch.rows["t"][:, None] + np.arange(n + 1))], 2)
        return windows[:, 0], windows[:, n]

    # ----- acting and learning -----
    @torch.no_grad()
    def act(self, obs: np.ndarray, skill: int, explore: bool = False) -> np.ndarray:
        """The actor's command (``explore`` adds its exploration noise) for the latest
        observation; ``obs`` may also hold the recent ones, oldest first (``act_history``)."""
        inp, pol = self.policy_input(self.window_input(obs), self.meta_condition(torch.tensor([skill])))
        return self.ddpg.act(inp, pol, explore)[0].numpy().astype(np.float64)

    def learn(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """The updates due after one episode of T steps: the method's own, then T / update_every DDPG updates."""
        metrics = self.learn_aux(replay, prior, rng)
        for _ in range(replay.T // self.cfg.update_every):
            metrics.update(self.update(replay, rng))
        return metrics

    def sample(self, source: EpisodeReplay, rows: int, rng: np.random.Generator) -> Batch:
        cfg = self.cfg
        b = source.sample(rows, cfg.nstep, cfg.reward_horizon, rng, history=self.history)
        raw = torch.as_tensor(b["obs_seq"])
        return Batch(b, source, raw, self.normalizer(raw))

    def imitation_rows(
        self, demo: Batch, obs: torch.Tensor, rng: np.random.Generator
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The normalised inputs (``obs``: at x_t of ``demo``'s rows) and the commands the actor
        imitates there: as recorded, or with ``demo_joint_noise`` DART's corrective labels — the
        joints moved by Gaussian noise ε (the whole window alike) and each command corrected by
        −NOISE_CORRECTION · ε · ``demo_command_gains``, the command that moves them back. Only
        the imitation term sees them: the critic learns the transitions that happened."""
        action = torch.as_tensor(demo.rows["action"])
        noise = self.cfg.demo_joint_noise
        if noise <= 0 or self.demo_command_gains is None:
            return obs, action
        gains = self.demo_command_gains
        J = len(gains)
        moved = (gains != 0).any(1).float()  # joints the controller moves in proportion to a command
        eps = torch.as_tensor(rng.normal(0.0, noise, (len(action), J)), dtype=torch.float32) * moved
        if self.history == 1:
            raw = demo.raw_seq[:, 0].clone()
            raw[:, -J:] += eps
            obs = self.normalizer(raw)
        else:
            window = torch.as_tensor(demo.rows["history_seq"][:, 0]).clone()  # B × h × D
            window[..., -J:] += eps[:, None]
            obs = self.normalizer(window).flatten(1)
            if self.reads_fill:
                obs = torch.cat([obs, self.window_fill(demo.rows["t"])], 1)
        return obs, (action - NOISE_CORRECTION * eps @ gains).clamp(-1.0, 1.0)

    def update(
        self, replay: EpisodeReplay, rng: np.random.Generator, task_reward: TaskReward | None = None
    ) -> dict[str, float]:
        """One DDPG update on the method's reward, or on ``task_reward`` (phase 3: the task's reward
        of raw next states and the replay's extra values beside them, each row under its own
        skill, no demonstrations)."""
        cfg = self.cfg
        # sample: the robot's steps and, in phase 2, a share of demonstrations (RLPD's symmetric sampling)
        demo_rows = round(cfg.batch_size * cfg.demo_fraction) if self.demos is not None and task_reward is None else 0
        sources = [(replay, cfg.batch_size - demo_rows)] + ([(self.demos, demo_rows)] if demo_rows else [])
        batches, conds, rews = [], [], []
        for source, rows in sources:
            batch = self.sample(source, rows, rng)
            # reward: what each row is trained for, and its n rewards (the demonstrations' as the robot's own)
            with torch.no_grad():
                if task_reward is None:
                    cond = self.batch_condition(batch, rng)
                    rew = self.rewards(batch, cond)
                else:
                    cond = self.meta_condition(torch.as_tensor(batch.rows["skill"]))
                    nxt = batch.raw_seq[:, 1:]
                    if "extra_seq" in batch.rows:  # the task's state beside each next state
                        nxt = torch.cat([nxt, torch.as_tensor(batch.rows["extra_seq"][:, 1:])], -1)
                    rew = task_reward(nxt)
            batches.append(batch)
            conds.append(cond)
            rews.append(rew)
        if len(batches) > 1:
            rows = {k: np.concatenate([b.rows[k] for b in batches]) for k in _JOINED if k in batches[0].rows}
            batch = Batch(rows, replay, *(torch.cat([getattr(b, k) for b in batches]) for k in ("raw_seq", "obs_seq")))
        cond, rew = torch.cat(conds), torch.cat(rews)
        # DDPG step
        obs, next_obs = self.step_inputs(batch)
        inp, pol = self.policy_input(obs, cond)
        next_inp, _ = self.policy_input(next_obs, cond)
        action = torch.as_tensor(batch.rows["action"])
        imitate = None
        if demo_rows:  # the batch's last rows: the actor imitates their commands under their own skills
            demo_skill = self.meta_condition(torch.as_tensor(batches[1].rows["skill"]))
            demo_inp, demo_action = self.imitation_rows(batches[1], obs[-demo_rows:], rng)
            imitate = (self.policy_input(demo_inp, demo_skill)[0], demo_skill, demo_action)
        metrics = self.ddpg.update(
            inp,
            pol,
            action,
            rew,
            next_inp,
            imitate=imitate,
            imitate_alpha=cfg.demo_bc,
            imitate_weights=self.demo_imitated,
        )
        metrics["task_reward" if task_reward is not None else self.reward_name] = rew.mean().item()
        return metrics


class ScratchDDPG(DDPGLearner):
    """Phase 3's reference: one DDPG policy that starts from nothing (no skills, no prior)."""

    def __init__(self, cfg: VGSDConfig, obs_dim: int, action_dim: int, joints: int = 0) -> None:
        """``joints``: the observation's last values that are joint readings (``actor_inputs``)."""
        super().__init__(
            cfg.updated({"num_skills": 1}), None, action_dim, num_policies=1, obs_dim=obs_dim, joints=joints
        )

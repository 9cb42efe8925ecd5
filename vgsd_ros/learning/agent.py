"""The VGSD agent: skills and value model from prior data, a skill-conditioned DDPG policy,
and the intrinsic reward that ties them together (URLB's "meta" interface).

The paper's parts each have a module: skill discovery (``skill_discovery.SkillDiscovery``),
value training (``value_training.ValueTraining``) and the intrinsic reward
(``intrinsic_reward.IntrinsicReward``); this class holds their models and the policy, and
runs phase 2's updates."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import DDPG, TaskReward, relabel_skills
from vgsd_ros.learning.intrinsic_reward import IntrinsicReward
from vgsd_ros.learning.nets import adam
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.prior_demos import InverseDynamics, labelled_demos
from vgsd_ros.learning.skill_discovery import SkillDiscovery
from vgsd_ros.learning.skill_model import SkillModel
from vgsd_ros.learning.value_model import ValueModel
from vgsd_ros.learning.value_training import ValueTraining


class VGSDAgent(IntrinsicReward, SkillDiscovery, ValueTraining, nn.Module):
    """``obs_dim``: the policy's observation; its first ``reward_dim`` values (all by default)
    are what the prior shows and the skill and value models read, the rest the robot's own
    joints, which a video prior cannot show (learning/camera_env.py)."""

    def __init__(self, cfg: VGSDConfig, obs_dim: int, action_dim: int, reward_dim: int | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.obs_dim, self.action_dim, self.num_skills = obs_dim, action_dim, cfg.num_skills
        self.reward_dim = obs_dim if reward_dim is None else reward_dim
        if not 0 < self.reward_dim <= obs_dim:
            raise ValueError(f"reward_dim: expected 1..{obs_dim} (the observation's width), got {self.reward_dim}")
        self.normalizer = ObsNormalizer(obs_dim)
        self.register_buffer("noise_low", -3 * torch.ones(self.reward_dim))
        self.register_buffer("noise_high", 3 * torch.ones(self.reward_dim))
        self.register_buffer("live", torch.ones(cfg.num_skills, dtype=torch.bool))  # find_live_skills
        self.skills = SkillModel(self.reward_dim, cfg.num_skills, cfg.hidden)
        self.value = ValueModel(self.reward_dim, cfg.num_skills, cfg.hidden, cfg.repr_dim)
        self.ddpg = DDPG.from_config(
            cfg,
            obs_dim,
            cfg.num_skills,
            action_dim,
            critic_obs_dim=obs_dim * self.critic_history + self.critic_fill,
            actor_obs_dim=obs_dim * self.policy_history + self.actor_fill,
        )
        self.skill_opt = adam(self.skills.parameters(), cfg.skill_lr)
        self.value_opt = adam(self.value.parameters(), cfg.value_lr)
        self.demo_obs: np.ndarray | None = None  # the prior's episodes as the policy observes them (use_prior_demos)
        self.demo_commands: np.ndarray | None = None  # ...their commands, where the robot's controller gives them
        self.demos: EpisodeReplay | None = None  # ...with their inferred commands and skills (label_demos)

    @property
    def critic_history(self) -> int:
        """How many recent states the critic sees: the causal reward for reaching x_{t+1} reads
        x_{t+1−k}, so with the last k states in its input the critic's target is Markov (the
        actor sees them too with ``actor_history``, ``policy_history``)."""
        return self.cfg.reward_horizon if self.cfg.critic_history and self.cfg.reward_timing == "causal" else 1

    @property
    def policy_history(self) -> int:
        """How many recent states the actor sees (``actor_history``): the critic's window, or x_t alone."""
        return self.critic_history if self.cfg.actor_history else 1

    @property
    def critic_fill(self) -> int:
        """1 where the critic's input ends with its window's fill (``window_fill``, a window of
        more than one state: a single state has no padding to tell apart), else 0."""
        return int(self.cfg.window_fill and self.critic_history > 1)

    @property
    def actor_fill(self) -> int:
        """1 where the actor's input ends with its window's fill: the critic's, when it reads the same window."""
        return self.critic_fill if self.policy_history > 1 else 0

    @property
    def act_history(self) -> int:
        """How many recent states ``act`` reads: the actor's."""
        return self.policy_history

    @torch.no_grad()
    def check_observation(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` if the model can read it: finite, and finite once standardised (a reading of
        1e308 is finite but not after normalisation); else a ValueError naming the values."""
        z = self.normalizer(torch.as_tensor(np.asarray(obs, dtype=np.float64), dtype=torch.float32))
        if not torch.isfinite(z).all() or z.abs().max() > 1e6:
            raise ValueError(
                f"observation: expected finite joint positions near the prior's range, got {np.asarray(obs).tolist()}"
            )
        return obs

    def policy_input(self, obs: np.ndarray) -> torch.Tensor:
        """The actor's normalised input, 1 × policy_history·D (and the window's fill with
        ``window_fill``), from raw ``obs``: one observation, D, or the recent ones, oldest first,
        n × D. The last policy_history are read; the oldest is repeated where there are fewer (as
        training clips windows at an episode's start)."""
        h = self.policy_history
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        window = obs[-h:] if len(obs) >= h else np.concatenate([np.repeat(obs[:1], h - len(obs), 0), obs])
        window = self.normalizer(torch.as_tensor(window)).reshape(1, -1)
        if not self.actor_fill:
            return window
        return torch.cat([window, self.window_fill(np.array([len(obs) - 1]))], 1)  # the episode's states so far

    @torch.no_grad()
    def episode_inputs(self, obs: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """The critic's and the actor's inputs at each step t = 0..T−1 of one episode (``obs``:
        T+1 raw observations), as training builds them: the last ``critic_history`` states,
        clipped at the episode's start, and the window's fill where the learner reads it."""
        x = self.normalizer(torch.as_tensor(np.asarray(obs), dtype=torch.float32))
        T, h = len(x) - 1, self.critic_history
        idx = (torch.arange(T)[:, None] - torch.arange(h - 1, -1, -1)[None]).clamp_min(0)
        critic = x[idx].flatten(1)
        if self.critic_fill:
            critic = torch.cat([critic, self.window_fill(np.arange(T))], 1)
        return critic, critic if self.policy_history > 1 else x[:T]

    def window_fill(self, steps: np.ndarray) -> torch.Tensor:
        """How much of the window of recent states ending at each step of ``steps`` (any shape)
        is the episode's own, min(t + 1, h) / h, as a trailing input (… × 1). Padded with the
        first state at an episode's start, a window of a robot that has not yet moved reads like
        one of a robot back where it began; this tells them apart (``window_fill``)."""
        h = self.critic_history
        return torch.as_tensor(np.minimum(np.asarray(steps) + 1, h) / h, dtype=torch.float32)[..., None]

    # ----- the skill ("meta") interface -----
    @property
    def live_skills(self) -> list[int]:
        """The skills this agent trains and offers: those the prior expresses (all K when
        ``live_skills`` is off)."""
        return torch.nonzero(self.live).flatten().tolist()

    def init_meta(self, rng: np.random.Generator) -> int:
        """A skill for a new episode, uniform over the live skills."""
        return int(rng.choice(self.live_skills))

    def check_skill(self, skill: int) -> int:
        """``skill`` if this agent offers it, else a ValueError that says which it offers."""
        if not 0 <= skill < self.num_skills:
            raise ValueError(f"skill: expected an integer in [0, {self.num_skills - 1}], got {skill}")
        if not self.live[skill]:
            raise ValueError(
                f"skill: {skill} is not one the model found in its prior; expected one of {self.live_skills}"
            )
        return skill

    @torch.no_grad()
    def act(self, obs: np.ndarray, skill: int, explore: bool = False) -> np.ndarray:
        """The DDPG actor's command (one forward pass; ``explore`` adds its exploration noise)
        for the latest observation; ``obs`` may also hold the recent ones, oldest first
        (``act_history`` of them are read)."""
        return self.ddpg.act(self.policy_input(obs), torch.tensor([skill]), explore)[0].numpy().astype(np.float64)

    # ----- phase 2 -----

    def eval_skills(self) -> list[int]:
        """The skills evaluation rolls out: the live ones."""
        return self.live_skills

    def learn(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """The updates due after one episode of T steps: T / update_every DDPG updates, and a
        value-model step (prior pairs plus the agent-data adaptation) every ``adapt_every`` of them
        (``value_adaptation``); first, once, the demonstrations' commands and skills (``label_demos``)."""
        cfg = self.cfg
        metrics: dict[str, float] = {}
        if cfg.noise_covers_replay:
            self.widen_noise_box(replay.obs[: replay.size])
        if self.demo_obs is not None and self.demos is None:
            metrics.update(self.label_demos(replay, rng))
        for i in range(replay.T // cfg.update_every):
            metrics.update(self.update(replay, rng))
            if cfg.value_adaptation and (i + 1) % cfg.adapt_every == 0:
                metrics.update(self.value_step(prior, rng, replay))
        return metrics

    def use_prior_demos(self, obs: np.ndarray, commands: np.ndarray | None = None) -> None:
        """The prior's episodes as the policy would observe them (E × T+1 × obs_dim: what the
        video shows, then the robot's joints), replayed as demonstrations from the first update on
        (``demo_fraction``; learning/prior_demos.py), with their ``commands`` (E × T × A) where the
        robot's controller gives them, else those an inverse dynamics model infers (``label_demos``)."""
        if obs.ndim != 3 or obs.shape[2] != self.obs_dim:
            raise ValueError(
                f"prior demonstrations: expected episodes × steps × {self.obs_dim} observations, got shape {obs.shape}"
            )
        if commands is not None and commands.shape != (obs.shape[0], obs.shape[1] - 1, self.action_dim):
            raise ValueError(
                f"prior demonstrations: expected {obs.shape[0]} × {obs.shape[1] - 1} × {self.action_dim} "
                f"commands, got shape {commands.shape}"
            )
        self.demo_obs, self.demo_commands, self.demos = obs, commands, None

    def label_demos(self, replay: EpisodeReplay, rng: np.random.Generator) -> dict[str, float]:
        """Fit the inverse dynamics model on the robot's own replay (the seed phase: its random
        commands and the joints they moved), infer the demonstrations' commands from their joints,
        and give each demonstration the skill q_enc gives most of its frames."""
        skills = np.array([self.episode_skill_share(o[:, : self.reward_dim])[0] for o in self.demo_obs])
        if self.demo_commands is not None:
            self.demos = labelled_demos(self.demo_obs, skills, self.demo_commands)
            return {"demos": float(len(skills))}
        joints = self.obs_dim - self.reward_dim or self.obs_dim  # a state prior's observations are all joints
        idm = InverseDynamics(joints, self.action_dim)
        loss = idm.fit(
            replay.obs[: replay.size, :, -joints:], replay.action[: replay.size], self.cfg.inverse_dynamics_steps, rng
        )
        self.demos = labelled_demos(self.demo_obs, skills, idm.commands(self.demo_obs[..., -joints:]))
        return {"inverse_dynamics_loss": loss, "demos": float(len(skills))}

    def update(
        self, replay: EpisodeReplay, rng: np.random.Generator, task_reward: TaskReward | None = None
    ) -> dict[str, float]:
        """One DDPG update on intrinsic rewards computed from the current models (as URLB does),
        or, with ``task_reward`` (phase 3), on that extrinsic reward of the raw next states."""
        cfg = self.cfg
        h = self.critic_history
        demo_rows = round(cfg.batch_size * cfg.demo_fraction) if self.demos is not None and task_reward is None else 0
        b = replay.sample(cfg.batch_size - demo_rows, cfg.nstep, cfg.reward_horizon, rng, history=h)
        raw_seq = torch.as_tensor(b["obs_seq"])
        obs_seq = self.normalizer(raw_seq)
        skill = torch.as_tensor(b["skill"])
        if task_reward is None:
            skill = relabel_skills(skill, self.live, cfg.skill_relabel)
        n = cfg.nstep
        cache = self.frozen_reward_cache(replay) if task_reward is None else None
        with torch.no_grad():
            if task_reward is not None:
                rew = task_reward(raw_seq[:, 1:])
            else:
                rew = self.batch_intr_reward(b, skill, cache)
        imitate = None
        if demo_rows:
            # RLPD's symmetric sampling: part of each batch from the demonstrations, rewarded as the
            # robot's own steps are; the actor also imitates their commands under their own skill
            d = self.demos.sample(demo_rows, cfg.nstep, cfg.reward_horizon, rng, history=h)
            d_seq = self.normalizer(torch.as_tensor(d["obs_seq"]))
            demo_skill = torch.as_tensor(d["skill"])  # the actor imitates under this, the critic's rows are relabelled
            d_skill = relabel_skills(demo_skill, self.live, cfg.skill_relabel)
            with torch.no_grad():
                d_rew = self.batch_intr_reward(d, d_skill, self.frozen_reward_cache(self.demos))
            obs_seq, skill, rew = torch.cat([obs_seq, d_seq]), torch.cat([skill, d_skill]), torch.cat([rew, d_rew])
            b = b | {k: np.concatenate([b[k], d[k]]) for k in ("action", "history_seq", "t") if k in b}
        critic_obs = next_critic_obs = None
        if h > 1:
            windows = self.normalizer(torch.as_tensor(b["history_seq"])).flatten(2)  # B × n+1 × h·D
            if self.critic_fill:
                windows = torch.cat([windows, self.window_fill(b["t"][:, None] + np.arange(n + 1))], 2)
            critic_obs, next_critic_obs = windows[:, 0], windows[:, n]
        action = torch.as_tensor(b["action"])
        actor_obs, next_actor_obs = obs_seq[:, 0], obs_seq[:, n]
        if self.policy_history > 1:
            actor_obs, next_actor_obs = critic_obs, next_critic_obs
        if demo_rows:  # the batch's last rows are the demonstrations, their actor inputs built with the rest
            imitate = (actor_obs[-demo_rows:], demo_skill, action[-demo_rows:])
        metrics = self.ddpg.update(
            actor_obs,
            skill,
            action,
            rew,
            next_actor_obs,
            critic_obs,
            next_critic_obs,
            imitate=imitate,
            imitate_alpha=cfg.demo_bc,
        )
        metrics["task_reward" if task_reward is not None else "intr_reward"] = rew.mean().item()
        return metrics

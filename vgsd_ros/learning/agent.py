"""The VGSD agent: a ``DDPGLearner`` whose skills and value model come from prior data and whose
reward is the intrinsic reward that ties them to the policy (URLB's "meta" interface).

The paper's parts each have a module, and the agent holds one of each: skill discovery
(``skill_discovery.SkillDiscovery``), value training (``value_training.ValueTraining``) and the
intrinsic reward (``intrinsic_reward.IntrinsicReward``); their models are the agent's, so one
checkpoint holds them all."""

from __future__ import annotations

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import relabel_skills
from vgsd_ros.learning.intrinsic_reward import IntrinsicReward
from vgsd_ros.learning.joint_reading import VideoJointReading
from vgsd_ros.learning.learner import Batch, DDPGLearner
from vgsd_ros.learning.prior_demos import InverseDynamics, labelled_demos
from vgsd_ros.learning.skill_discovery import SkillDiscovery
from vgsd_ros.learning.skill_model import SkillModel
from vgsd_ros.learning.value_model import ValueModel
from vgsd_ros.learning.value_training import ValueTraining

#: steps fitting the inverse dynamics model on the robot's own seed phase, where a demonstration's
#: commands come from nowhere else (prior_demos.py)
INVERSE_DYNAMICS_STEPS = 3000


class VGSDAgent(DDPGLearner):
    """``obs_dim``: the policy's observation; its first ``reward_dim`` values (all by default)
    are what the prior shows and the skill and value models read, the rest the robot's own
    joints, which a video prior cannot show (learning/camera_env.py)."""

    method = "vgsd"
    reward_name = "intr_reward"

    def __init__(
        self,
        cfg: VGSDConfig,
        obs_dim: int,
        action_dim: int,
        reward_dim: int | None = None,
        *,
        window_fill: bool = True,
        cached_rewards: bool = True,
    ) -> None:
        reward_dim = obs_dim if reward_dim is None else reward_dim
        if not 0 < reward_dim <= obs_dim:
            raise ValueError(f"reward_dim: expected 1..{obs_dim} (the observation's width), got {reward_dim}")
        # built before the policy, so a seed gives the weights it always gave
        skills = SkillModel(reward_dim, cfg.num_skills, cfg.hidden)
        value = ValueModel(reward_dim, cfg.num_skills, cfg.hidden, cfg.repr_dim)
        # the causal reward for reaching x_{t+1} reads x_{t+1−k}: with the last k states in their
        # input the critic's target is Markov, and the actor's commands can depend on them too
        history = cfg.reward_horizon if cfg.history and cfg.reward_timing == "causal" else 1
        super().__init__(
            cfg,
            None,
            action_dim,
            num_policies=cfg.num_skills,
            obs_dim=obs_dim,
            history=history,
            window_fill=window_fill,
            joints=obs_dim - reward_dim,
        )
        self.reward_dim = reward_dim
        self.skills, self.value = skills, value
        self.register_buffer("noise_low", -3 * torch.ones(reward_dim))
        self.register_buffer("noise_high", 3 * torch.ones(reward_dim))
        self.register_buffer("live", torch.ones(cfg.num_skills, dtype=torch.bool))  # find_live_skills
        self.intrinsic = IntrinsicReward(cfg, self.normalizer, skills, value, cached=cached_rewards)
        self.discovery = SkillDiscovery(cfg, self.normalizer, skills, self.live, self.intrinsic.models_changed)
        self.value_training = ValueTraining(
            cfg,
            self.normalizer,
            value,
            (self.noise_low, self.noise_high),
            self.discovery.cached_episode_skills,
            self.intrinsic.models_changed,
        )
        self.demo_obs: np.ndarray | None = None  # the prior's episodes as the policy observes them (use_prior_demos)
        self.demo_commands: np.ndarray | None = None  # ...their commands, where the robot's controller gives them
        # where the demonstrations' joints are read off a video (demo_joints): the reading, refitted on the replay
        self.joint_reading: VideoJointReading | None = None

    @property
    def cfg(self) -> VGSDConfig:
        return self.__dict__["_cfg"]

    @cfg.setter
    def cfg(self, cfg: VGSDConfig) -> None:
        """A changed config (phase 3's settings, a run's edited ones) reaches the parts too."""
        self.__dict__["_cfg"] = cfg
        for part in ("intrinsic", "discovery", "value_training"):
            if part in self.__dict__:
                self.__dict__[part].cfg = cfg
        if "ddpg" in self._modules:  # not yet while DDPGLearner.__init__ sets it first
            self.set_actor_inputs(cfg.actor_inputs)

    def fit_normalizer(self, index: EpisodeIndex) -> None:
        """Standardise by the prior's frames (``obs_scaling``) and put the uniform negatives' box around them."""
        frames = index.frames.reshape(len(index.frames), -1)  # finite and within float32 (EpisodeIndex)
        self.normalizer.fit(frames, shared=self.cfg.obs_scaling == "shared")
        self.value_training.fit_noise_box(self.normalizer(torch.as_tensor(frames)))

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

    # ----- the skill ("meta") interface -----
    @property
    def live_skills(self) -> list[int]:
        """The skills this agent trains and offers: those the prior expresses."""
        return self.discovery.live_skills

    def init_meta(self, rng: np.random.Generator) -> int:
        """A skill for a new episode, uniform over the live skills."""
        return int(rng.choice(self.live_skills))

    def eval_skills(self) -> list[int]:
        """The skills evaluation rolls out: the live ones."""
        return self.live_skills

    def check_skill(self, skill: int) -> int:
        """``skill`` if this agent offers it, else a ValueError that says which it offers."""
        if not 0 <= skill < self.num_skills:
            raise ValueError(f"skill: expected an integer in [0, {self.num_skills - 1}], got {skill}")
        if not self.live[skill]:
            raise ValueError(
                f"skill: {skill} is not one the model found in its prior; expected one of {self.live_skills}"
            )
        return skill

    def skill_estimate(self, obs: np.ndarray) -> int:
        """The live skill q_enc reads in raw ``obs``."""
        return self.discovery.skill_estimate(obs)

    def episode_skill_share(self, frames: np.ndarray) -> tuple[int, float]:
        """The live skill q_enc gives most of one episode's raw ``frames`` and the share of frames it gives it."""
        return self.discovery.episode_skill_share(frames)

    def reward_for(self, obs: np.ndarray, skill: int, obs_future: np.ndarray, obs_next: np.ndarray) -> float:
        """The intrinsic reward for one transition, on raw observations (the reward node's call)."""
        return self.intrinsic.reward_for(obs, skill, obs_future, obs_next)

    def episode_rewards(self, obs: np.ndarray, skill: int) -> np.ndarray:
        """The intrinsic reward of each step of one episode (``obs``: T+1 raw observations)."""
        return self.intrinsic.episode_rewards(obs, skill)

    # ----- phase 2: the learner's overrides -----
    def batch_condition(self, batch: Batch, rng: np.random.Generator) -> torch.Tensor:
        """Each row's skill, a random live one for ``skill_relabel`` of them: the reward reads the
        states and z alone, so every transition is valid data for every skill."""
        return relabel_skills(torch.as_tensor(batch.rows["skill"]), self.live, self.cfg.skill_relabel)

    def rewards(self, batch: Batch, skill: torch.Tensor) -> torch.Tensor:
        """The intrinsic reward, computed from the current models (as URLB does)."""
        return self.intrinsic.batch_rewards(batch.rows, skill, batch.source)

    def learn_aux(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """Before each episode's updates: the uniform negatives' box widened over the robot's
        states, and, once, the demonstrations' commands and skills (``label_demos``)."""
        self.value_training.widen_noise_box(replay.obs[: replay.size])
        metrics: dict[str, float] = {}
        if self.demo_obs is not None and self.demos is None:
            metrics.update(self.label_demos(replay, rng))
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
        """Give each demonstration the skill q_enc gives most of its frames, and its commands:
        the controller's, else an inverse dynamics model's fitted on the robot's own replay (the
        seed phase: its random commands and the joints they moved)."""
        skills = np.array([self.episode_skill_share(o[:, : self.reward_dim])[0] for o in self.demo_obs])
        if self.demo_commands is not None:
            self.demos = labelled_demos(self.demo_obs, skills, self.demo_commands)
            return {"demos": float(len(skills))}
        joints = self.obs_dim - self.reward_dim or self.obs_dim  # a state prior's observations are all joints
        idm = InverseDynamics(joints, self.action_dim)
        loss = idm.fit(
            replay.obs[: replay.size, :, -joints:], replay.action[: replay.size], INVERSE_DYNAMICS_STEPS, rng
        )
        self.demos = labelled_demos(self.demo_obs, skills, idm.commands(self.demo_obs[..., -joints:]))
        return {"inverse_dynamics_loss": loss, "demos": float(len(skills))}

"""Every VGSD hyperparameter with its default: the one home of each value.

``config/*.yaml`` (ROS 2 parameter files) override them under ``trainer_node: ros__parameters``;
the nodes declare their parameters from these fields, and ``vgsd`` reads the same files.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

CHOICES = {
    "reward_timing": ("causal", "forward"),
    "adaptation_negatives": ("prior_anchors", "reached", "unreached", "both"),
    "value_future": ("reward_horizon", "uniform"),
    "value_labels": ("episode", "future"),
    "skill_pairs": ("episode", "future"),
    "obs_scaling": ("per_dimension", "shared"),
    "finetune_keep": ("actor_and_critic", "actor"),
    "finetune_seed": ("random", "skills", "skill_paths", "springboard", "search"),
    "demo_actions": ("rehearsal", "controller", "inverse_dynamics"),
}


#: the planner's settings (a learned dynamics model through which plans taught the actor or acted
#: instead of it), removed since the actor alone reproduces every mode (docs/method.md): files
#: written before still load without them, except a checkpoint whose skills acted by the planner
REMOVED_FIELDS = frozenset(
    {
        "lookahead",
        "lookahead_levels",
        "act_by",
        "teacher_every",
        "plan_labels",
        "plan_label_capacity",
        "dynamics_warmup",
        "plan_horizon",
        "plan_switches",
        "plan_first_candidates",
        "lookahead_batch",
        "dynamics_hidden",
        "dynamics_lr",
    }
)


def without_removed(values: dict[str, Any], source: str) -> dict[str, Any]:
    """``values`` (saved settings) without ``REMOVED_FIELDS``; a ValueError naming ``source`` if
    they made the planner act, which no longer exists."""
    if values.get("act_by", "actor") != "actor":
        raise ValueError(
            f"{source}: its skills act by the planner (act_by: {values['act_by']}), which this version no longer has; "
            "retrain it with 'vgsd pretrain' and 'vgsd train' (the DDPG actor acts)"
        )
    return {k: v for k, v in values.items() if k not in REMOVED_FIELDS}


#: settings that count something: at least 1
POSITIVE_INTS = (
    "num_skills",
    "hidden",
    "repr_dim",
    "horizon",
    "pretrain_steps",
    "pretrain_batch",
    "train_steps",
    "batch_size",
    "nstep",
    "update_every",
    "seed_hold_max",
    "replay_size",
    "reward_horizon",
    "adapt_every",
    "eval_episodes_per_skill",
    "skill_gap_sample",
    "inverse_dynamics_steps",
)
#: settings that count something that may be none
NON_NEGATIVE_INTS = (
    "skill_splits",
    "seed_frames",
    "adapt_recent_episodes",
    "noise_negatives",
    "policy_hidden",
    "finetune_seed_frames",
    "finetune_critic_warmup",
    "encoder_size",
    "feature_dim",
    "checkpoint_every",
)
#: rates, temperatures and widths that must be above 0
POSITIVE_FLOATS = ("skill_lr", "skill_fit_lr", "value_lr", "value_temperature", "actor_lr", "critic_lr")


@dataclass(frozen=True)
class VGSDConfig:
    """Frozen: a changed setting is a new config (``updated``), so a config shared by an agent,
    its DDPG core and a node is never changed under them."""

    # --- data ---
    env: str = "pointmass"
    observation_topic: str = "joint_states"
    joint_names: list[str] = dataclasses.field(default_factory=list)  # empty: the bag's own
    # video priors (an image observation_topic): the frozen frame encoder | r3m:PATH (learning/encoders.py)
    encoder: str = "efficientnet-lite0"
    # frames resized to this square size before the encoder; 0: as recorded (R3M: its own 256 → 224 crop)
    encoder_size: int = 0
    # video priors: the encoder's features projected onto the prior's top principal components; 0: all
    # (learning/frame_features.py)
    feature_dim: int = 64
    # observations standardised per dimension | shared: one std for all, the dimensions' relative scales kept (video
    # features: per dimension weighs the many small components as much as the few that tell behaviours apart)
    obs_scaling: str = "per_dimension"
    # where encoded priors are kept (data/feature_cache.py); empty: $VGSD_CACHE_DIR or ~/.cache/vgsd_ros/features
    feature_cache: str = ""
    seed: int = 0
    # --- phase 1: skills and value model (anchors: contrastive_rl, ICVF) ---
    num_skills: int = 8
    hidden: int = 256
    policy_hidden: int = 0  # the DDPG actor's and critic's width (every method's); 0: hidden (VGSDConfig.policy_width)
    repr_dim: int = 64
    skill_pairs: str = "episode"  # q_enc(x_t) and q_dec(x_s) agree for any two frames of an episode | future: s = t+Δ
    # times q_enc's live codes are copied into its dead ones during pretraining
    # (skill_discovery.split_into_dead_skills)
    skill_splits: int = 2
    # skills no gap this many neighbour spacings wide parts are merged after skill training; 0: never
    # (skill_discovery.merge_inseparable_skills)
    skill_gap: float = 7.0
    # at most this many episodes of each skill are compared for the merge (the cost stays flat as the prior grows)
    skill_gap_sample: int = 200
    # train and offer only the skills some prior episode expresses (skill_discovery.find_live_skills)
    live_skills: bool = True
    horizon: int = 50  # future offsets are drawn uniformly from 1..horizon steps (a whole episode)
    pretrain_steps: int = 3000
    pretrain_batch: int = 256
    skill_lr: float = 3e-4
    # the skills' supervised fit after a split along a gap (skill_discovery.fit_episode_skills)
    skill_fit_lr: float = 3e-3
    value_lr: float = 3e-4
    value_temperature: float = 0.1
    noise_negatives: int = 256  # uniform states around the prior's box, negatives of every anchor
    noise_margin: float = 0.25  # how far (a fraction of the prior's range) that box reaches out
    noise_anchor_weight: float = 0.1  # negatives-only loss from uniform anchors (see value_training.value_loss)
    # those anchors also take the uniform states' psi as negatives (value_training.value_loss)
    noise_self_negatives: bool = False
    # in phase 2 those anchors also take the agent's futures as negatives (value_training.value_loss)
    noise_agent_negatives: bool = True
    # in phase 2 that box also covers every state the agent reached (value_training.widen_noise_box)
    noise_covers_replay: bool = True
    past_negatives: bool = True  # a state before x_t is a negative of its own anchor (direction)
    # a prior pair's skill: the one its episode expresses | future: q_enc's in x_{t+Δ} (value_training.value_loss)
    value_labels: str = "episode"
    value_future: str = "reward_horizon"  # the value's positive: x_{t+k} (k = reward_horizon) or x_{t+Δ}, Δ uniform
    # --- phase 2: DDPG (anchor: URLB ddpg.yaml, scaled to 2 CPU cores) ---
    train_steps: int = 30000
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    batch_size: int = 256
    gamma: float = 0.98
    nstep: int = 3
    critic_tau: float = 0.01
    update_every: int = 2
    stddev: float = 0.4  # exploration noise as phase 2 starts (URLB 0.2; PointMass snaps actions to levels 0.5 apart)
    # ...falling linearly to this at its end, the target smoothing's too (train.exploration_stddev)
    stddev_final: float = 0.1
    stddev_clip: float = 0.3
    # phase 3 from learned skills: the exploration noise; 0: stddev_final (PointMass's commands snap to levels 0.5
    # apart, so 0.1 hardly ever changes one: finetune_bench uses 0.3)
    finetune_stddev: float = 0.0
    # phase 3 from learned skills keeps the actor and critic | actor: a fresh critic and scratch's schedule (seed
    # phase, stddev), from the learned actor (docs/results.md)
    finetune_keep: str = "actor_and_critic"
    # phase 3's seed phase with finetune_keep actor: held random commands | skills: every other episode by a random
    # live skill's actor with the exploration noise | skill_paths: ... by a path of random live skills, each held
    # 1..seed_hold_max steps as the random commands are | springboard: ... by the finetuned skill for a random 0..T
    # steps, then held random commands | search: ... by mixtures of the two best-ranked skills' codes, the finetuned
    # skill acting as the best so far, then springboards from it (finetune.CodeSearch)
    finetune_seed: str = "random"
    # phase 3's seed phase (from scratch, or with finetune_keep actor): env steps before the first update; 0:
    # seed_frames
    finetune_seed_frames: int = 0
    finetune_actor_lr: float = 0.0  # phase 3: the actor's learning rate; 0: actor_lr
    # phase 3 from learned skills: env steps from the first update (with finetune_keep actor: after the seed phase) in
    # which only the critic learns the task (finetune.finetune)
    finetune_critic_warmup: int = 2000
    action_l2: float = 1.0  # penalty on pre-tanh actions past ±2 (not in URLB; see DDPG.update)
    # vgsd train saves the model and the replay every this many env steps (a stopped run continues from there); 0: at
    # the end only
    checkpoint_every: int = 5000
    seed_frames: int = 4000
    seed_hold_max: int = 50  # each seed-phase random action is held 1..this many steps (train.held_uniform_actions)
    replay_size: int = 1_000_000
    skill_heads: bool = False  # actor and critic give each skill its own output head (ddpg.Actor)
    critic_history: bool = True  # the critic sees the last reward_horizon states (the causal reward depends on them)
    # ...and so does the actor (a command's reward depends on them too); policy_node keeps them
    actor_history: bool = True
    # actor and critic also read how much of their window of recent states is the episode's own (agent.window_fill):
    # at an episode's start, not yet gone from back at the start (where they read a window; docs/results.md)
    window_fill: bool = True
    skill_relabel: float = 0.5  # fraction of each DDPG batch given a random skill (agent.update)
    # the share of each DDPG batch drawn from the prior's episodes as demonstrations, their frames beside the joint
    # readings the bag holds (a state prior: its states) and their commands (demo_actions; learning/prior_demos.py);
    # 0: none
    demo_fraction: float = 0.5
    # with demo_fraction: TD3+BC's alpha, the actor's critic term scaled to alpha / mean |Q| beside the squared error
    # to the demonstrations' commands; 0: no imitation term (the demonstrations feed the critic only)
    demo_bc: float = 0.02
    # the demonstrations' commands: the robot rehearses each in its seed phase, tracking its joints closed loop with
    # its controller's one-step commands, and what it did replaces it (prior_demos.rehearsal_paths; where the env
    # gives no one-step command: as controller) | controller: the commands its controller specification gives for the
    # prior's joint moves (Env.commands_between) | inverse_dynamics: always a model fitted on the robot's own steps
    demo_actions: str = "rehearsal"
    # steps fitting the inverse dynamics model on the robot's own replay (the seed phase), before the demonstrations
    # are labelled
    inverse_dynamics_steps: int = 3000
    # --- intrinsic reward r = value_weight·phiᵀpsi + match_sign·match_weight·||z − q_enc(x)||² ---
    value_weight: float = 3.0
    match_weight: float = 1.0
    match_sign: float = -1.0  # Algorithm 1 prints +; a matching reward must penalise distance
    reward_horizon: int = 10  # k of the value term, in agent steps
    # causal: phi(x_{t+1-k})ᵀpsi(x_{t+1}), as the reward node; forward: phi(x_t)ᵀpsi(x_{t+k})
    reward_timing: str = "causal"
    # --- agent-data value adaptation ("weakly adversarial", negatives only) ---
    value_adaptation: bool = False  # on: the same Table 1 over 3 seeds at 2.5–3.5x the time (docs/results.md)
    adaptation_negatives: str = "prior_anchors"  # prior_anchors | reached | unreached | both: docs/method.md
    adaptation_weight: float = 1.0
    adapt_every: int = 2
    adapt_recent_episodes: int = 20  # adapt against what the policy does now, not its first steps
    # --- evaluation ---
    eval_episodes_per_skill: int = 3

    def __post_init__(self) -> None:
        for key in POSITIVE_INTS:
            if getattr(self, key) < 1:
                raise ValueError(f"config: {key} must be >= 1, got {getattr(self, key)}")
        for key in NON_NEGATIVE_INTS:
            if getattr(self, key) < 0:
                raise ValueError(f"config: {key} must be >= 0, got {getattr(self, key)}")
        for key in POSITIVE_FLOATS:
            if not getattr(self, key) > 0:  # also refuses NaN
                raise ValueError(f"config: {key} must be > 0, got {getattr(self, key)}")
        for key in ("gamma", "critic_tau"):
            if not 0 < getattr(self, key) <= 1:
                raise ValueError(f"config: {key} must be in (0, 1], got {getattr(self, key)}")
        for key, allowed in CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ValueError(f"config: {key} must be one of {', '.join(allowed)}, got {getattr(self, key)!r}")
        if self.encoder != "efficientnet-lite0" and not (self.encoder.startswith("r3m:") and len(self.encoder) > 4):
            raise ValueError(f"config: encoder must be efficientnet-lite0 or r3m:PATH, got {self.encoder!r}")
        if not self.finetune_actor_lr >= 0.0:  # also refuses NaN
            raise ValueError(f"config: finetune_actor_lr must be >= 0, got {self.finetune_actor_lr}")
        if not self.finetune_stddev >= 0.0:  # also refuses NaN
            raise ValueError(f"config: finetune_stddev must be >= 0, got {self.finetune_stddev}")
        if self.finetune_seed == "search" and self.skill_heads:
            raise ValueError(
                "config: finetune_seed search mixes the skills' one-hot inputs, and with skill_heads each skill "
                "acts by its own output head, which no mix picks; use springboard, or skill_heads false"
            )
        if not 0.0 <= self.skill_relabel <= 1.0:
            raise ValueError(f"config: skill_relabel must be in [0, 1], got {self.skill_relabel}")
        if not 0.0 <= self.demo_fraction < 1.0:
            raise ValueError(
                "config: demo_fraction must be in [0, 1) (the rest of each batch is the robot's own), got "
                f"{self.demo_fraction}"
            )
        if not self.demo_bc >= 0.0:
            raise ValueError(f"config: demo_bc must be >= 0, got {self.demo_bc}")

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @property
    def policy_width(self) -> int:
        """The DDPG actor's and critic's hidden width: ``policy_hidden``, or ``hidden`` where that is 0."""
        return self.policy_hidden or self.hidden

    def updated(self, overrides: dict[str, Any]) -> "VGSDConfig":
        """A copy with ``overrides`` applied; unknown keys, values of the wrong type (a float
        that is not a whole number where an integer belongs, a list for a number) and values out
        of range raise a ValueError naming the key."""
        known = {f.name: f for f in dataclasses.fields(self)}
        values = dataclasses.asdict(self)
        for key, value in overrides.items():
            if key in REMOVED_FIELDS:
                raise ValueError(
                    f"config: {key!r} is no longer a setting: the planner it configured was removed "
                    "(CHANGELOG); delete it"
                )
            if key not in known:
                raise ValueError(f"config: unknown parameter {key!r}; known are {sorted(known)}")
            values[key] = _typed(key, values[key], value)
        return VGSDConfig(**values)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_EXPONENT_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def exponent_number(value: Any) -> Any:
    """``value``, or the number it spells where it is a string like 1e-4: YAML 1.1 (PyYAML)
    reads an exponent without a decimal point as a string, in parameter files and ``--set``."""
    return float(value) if isinstance(value, str) and _EXPONENT_FLOAT.match(value) else value


def _typed(key: str, default: Any, value: Any) -> Any:
    """``value`` as the type of the field's ``default``, or a ValueError naming ``key``."""

    def wrong(expected: str) -> ValueError:
        return ValueError(f"config: {key} must be {expected}, got {value!r}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise wrong("true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise wrong("a whole number")
        return int(value)
    if isinstance(default, float):
        value = exponent_number(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong("a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise wrong("a string")
        return value
    if isinstance(default, list):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise wrong("a list of names")
        return list(value)
    return value


TRAINER_SECTION = "trainer_node"

#: trainer_node's own parameters (beside the VGSDConfig fields in the same section)
TRAINER_NODE_DEFAULTS: dict[str, Any] = {
    "mode": "bags",  # bags | live | online
    "out": "runs/trainer",
    "prior_bags": [""],
    "checkpoint": "",
    "idle_timeout_s": 3.0,
    "save_every_episodes": 20,
}
_ROS_PARAMS = {"use_sim_time"}


def read_ros_params(path: str | Path, node: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` in a ROS 2 parameter file (``/**`` applies to all;
    ``/**/node`` to the node under any namespace, the form the shipped files use)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"config {path}: not a readable YAML file ({exc})") from exc
    if not isinstance(doc, dict):
        raise ValueError(
            f"config {path}: expected a ROS 2 parameter file (node_name: ros__parameters: ...), got a "
            f"{type(doc).__name__}"
        )
    params: dict[str, Any] = {}
    for key in ("/**", node, "/" + node, "/**/" + node):
        section = doc.get(key) or {}
        inner = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(section, dict) or not isinstance(inner or {}, dict):
            raise ValueError(f"config {path}: {key} must hold 'ros__parameters:' with a mapping of names to values")
        params.update(inner or {})
    return params


def load_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> VGSDConfig:
    """VGSDConfig from a parameter file's ``trainer_node`` section, then ``overrides``."""
    cfg = VGSDConfig()
    if path is not None:
        params = read_ros_params(path, TRAINER_SECTION)
        unknown = set(params) - set(VGSDConfig.field_names()) - set(TRAINER_NODE_DEFAULTS) - _ROS_PARAMS
        if unknown:
            raise ValueError(f"config {path}: unknown trainer_node parameters {sorted(unknown)}")
        try:
            cfg = cfg.updated({k: v for k, v in params.items() if k in VGSDConfig.field_names()})
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc
    try:
        return cfg.updated(overrides or {})
    except ValueError as exc:
        raise ValueError(f"--set: {exc}") from exc


def config_text(cfg: VGSDConfig) -> str:
    """``cfg`` as a ROS 2 parameter file's ``trainer_node`` section (a run's ``config.yaml``)."""
    return yaml.safe_dump({TRAINER_SECTION: {"ros__parameters": cfg.to_dict()}}, sort_keys=False)

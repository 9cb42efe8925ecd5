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
    "obs_scaling": ("per_dimension", "shared"),
    "finetune_keep": ("actor_and_critic", "actor"),
    "actor_inputs": ("all", "joints"),
    "demo_joints": ("auto", "recorded", "read"),
    "finetune_seed": ("random", "skills", "skill_paths", "springboard", "search"),
}

#: settings that count something: at least 1
POSITIVE_INTS = (
    "num_skills",
    "hidden",
    "repr_dim",
    "pretrain_steps",
    "pretrain_batch",
    "train_steps",
    "batch_size",
    "joint_reader_fit_steps",
    "nstep",
    "update_every",
    "reward_horizon",
)
#: settings that count something that may be none
NON_NEGATIVE_INTS = (
    "seed",
    "skill_splits",
    "seed_frames",
    "policy_hidden",
    "finetune_critic_warmup",
    "encoder_size",
    "feature_dim",
    "augment_views",
    "augment_shift",
    "joint_reader_play",
    "joint_reader_rounds",
    "joint_reader_refine_steps",
    "joint_reader_compare_every",
    "joint_reader_compare_hops",
)
#: settings of earlier versions a saved run may hold, which no longer mean anything: dropped on load
RETIRED_SETTINGS = frozenset({"joint_reader_every"})  # the reader refitted on the replay (features, not pixels)


def without_retired(settings: dict[str, Any]) -> dict[str, Any]:
    """A saved run's ``settings`` less the ``RETIRED_SETTINGS`` an earlier version wrote there."""
    return {k: v for k, v in settings.items() if k not in RETIRED_SETTINGS}


#: rates, temperatures and widths that must be above 0
POSITIVE_FLOATS = ("pretrain_lr", "value_temperature", "lr")


@dataclass(frozen=True)
class VGSDConfig:
    """Frozen: a changed setting is a new config (``updated``), so a config shared by an agent,
    its DDPG core and a node is never changed under them. Each setting says where its default
    comes from: the paper, a reference implementation (ANCHORS: URLB, contrastive RL), or the
    measurement in docs/decisions.md; what only an ablation or a probe changes is its own code."""

    # --- the prior and the robot ---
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
    # video priors: pretraining also sees the prior through this many cameras other than its own, each episode
    # with a random look: the image moved up to augment_shift pixels on each axis, each colour channel's gain in
    # 1 ± augment_colour, the exposure in 1 ± augment_exposure (data/camera_look.py); two frames of a pair seen
    # through different cameras, so a skill does not hang on the camera; 0: the prior as recorded alone
    augment_views: int = 0
    augment_shift: int = 4
    augment_colour: float = 0.1
    augment_exposure: float = 0.2
    seed: int = 0
    # --- phase 1, skill discovery: q_enc, q_dec by InfoNCE on frame pairs of one episode (the paper's eq. 1) ---
    num_skills: int = 8  # K, the paper's
    hidden: int = 256  # the skill and value models' width (contrastive RL's 256)
    pretrain_steps: int = 3000  # skill steps, then as many value steps
    pretrain_batch: int = 256
    pretrain_lr: float = 3e-4  # the skill and value models' (contrastive RL's)
    # times q_enc's live codes are copied into its dead ones during pretraining
    # (skill_discovery.split_into_dead_skills; docs/decisions.md)
    skill_splits: int = 2
    # skills no gap this many neighbour spacings wide parts are merged after skill training; 0: never
    # (skill_discovery.merge_inseparable_skills; docs/decisions.md)
    skill_gap: float = 7.0
    # --- phase 1, value model: phi(x, z)ᵀpsi(x') by InfoNCE on prior pairs k steps apart (ICVF, contrastive RL) ---
    repr_dim: int = 64
    value_temperature: float = 0.1
    reward_horizon: int = 10  # k of the value term, in agent steps
    # --- phase 2: the skills acquired by DDPG on the intrinsic reward (URLB ddpg.yaml, scaled to 2 CPU cores) ---
    train_steps: int = 30000
    seed_frames: int = 4000  # held random commands before the first update (URLB num_seed_frames)
    policy_hidden: int = 0  # the DDPG actor's and critic's width (every method's); 0: hidden (VGSDConfig.policy_width)
    lr: float = 3e-4  # the actor's and the critic's (URLB one lr for both)
    batch_size: int = 256
    gamma: float = 0.98
    nstep: int = 3  # URLB's
    update_every: int = 2  # URLB update_every_steps
    stddev: float = 0.4  # exploration noise as phase 2 starts (URLB 0.2; PointMass snaps actions to levels 0.5 apart)
    # ...falling linearly to this at its end, the target smoothing's too (train.exploration_stddev)
    stddev_final: float = 0.1
    # actor and critic read the last reward_horizon states with the causal reward, which depends on them (and how
    # much of that window is the episode's own, learning/policy_inputs.py); false: the current state alone
    history: bool = True
    skill_relabel: float = 0.5  # fraction of each DDPG batch given a random skill (URLB's meta relabelling)
    # the share of each DDPG batch drawn from the prior's episodes as demonstrations (RLPD's symmetric sampling),
    # their frames beside the joint readings the bag holds (a state prior: its states); 0: none (prior_demos.py)
    demo_fraction: float = 0.5
    # with demo_fraction: TD3+BC's alpha, the actor's critic term scaled to alpha / mean |Q| beside the squared error
    # to the demonstrations' commands; 0: no imitation term (the demonstrations feed the critic only)
    demo_bc: float = 0.02
    # with demo_bc: the imitation term's demonstrations moved by Gaussian noise of this many rad on the joints the
    # controller moves in proportion to its commands, each command corrected back by half the command for that move
    # (DART's corrective labels, from the controller's specification: Env.command_gains); 0: as recorded
    demo_joint_noise: float = 0.0
    # with demo_fraction on a video: the demonstrations' joints as the bag recorded them beside the frames |
    # read: read off the frames by a reader the robot trains on its own camera and joints before phase 2 (reaching
    # play, joint_reader_rounds of re-enacting what it reads, render and compare; learning/joint_reading.py) |
    # auto: recorded where the bag has them, else read
    demo_joints: str = "auto"
    joint_reader_play: int = 6000  # postures of reaching play the reader first learns from
    joint_reader_rounds: int = 3  # rounds of analysis by synthesis (at most 5)
    joint_reader_fit_steps: int = 3000  # Adam steps of 64 frames the reader first learns by
    joint_reader_refine_steps: int = 1000  # Adam steps a round of re-enactment adds
    # render and compare the reading at every this-many-th frame of each video episode (interpolated between); 0: off
    joint_reader_compare_every: int = 5
    # ...and at each such frame, this many basin hops: the wrist kicked at random and descended again
    joint_reader_compare_hops: int = 0
    # the actor imitates no command of a joint the reader explains less than this share of the variance of on fresh
    # postures of its own: one it reads no better than its mean, which the frames do not show (the kitchen's fingers,
    # -0.05 to -0.02; its wrist 0.20 to 0.58, its big joints 0.79 to 0.98); the critic alone sets those; 0: all
    joint_reader_min_explained: float = 0.1
    # what the actor reads: all of the observation | joints: the robot's joint readings alone (a video prior's
    # features zeroed in its input; the critic reads everything). Imitated alone, the kitchen's demonstrations
    # made 2 of 6 tasks with the features in the actor's input, 5 of 6 without (docs/kitchen.md)
    actor_inputs: str = "all"
    # --- the intrinsic reward r = value_weight·phi(x, z)ᵀpsi(x_k) − match_weight·||z − q_enc(x')||² (Algorithm 1) ---
    value_weight: float = 3.0
    match_weight: float = 1.0
    # causal: phi(x_{t+1-k})ᵀpsi(x_{t+1}), as the reward node; forward: phi(x_t)ᵀpsi(x_{t+k})
    reward_timing: str = "causal"
    # --- phase 3: a skill finetuned on a task reward (learning/finetune.py; the bench: config/finetune_bench.yaml) ---
    # keep the actor and critic | actor: a fresh critic and scratch's schedule (seed phase, stddev), from the actor
    finetune_keep: str = "actor_and_critic"
    # the seed phase with finetune_keep actor: held random commands | skills: every other episode by a random
    # live skill's actor with the exploration noise | skill_paths: ... by a path of random live skills, each held
    # a while as the random commands are | springboard: ... by the finetuned skill for a random 0..T steps, then
    # held random commands | search: ... by mixtures of the two best-ranked skills' codes (finetune.CodeSearch)
    finetune_seed: str = "random"
    # the exploration noise from learned skills; 0: stddev_final (PointMass's snapped commands: see the bench's)
    finetune_stddev: float = 0.0
    finetune_actor_lr: float = 0.0  # the actor's learning rate; 0: lr
    # env steps from the first update (with finetune_keep actor: after the seed phase) in which only the critic
    # learns the task: an actor ascending a critic that has not yet learnt it dropped its skill (1.0 → 0.0)
    finetune_critic_warmup: int = 2000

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
        if not 0 < self.gamma <= 1:
            raise ValueError(f"config: gamma must be in (0, 1], got {self.gamma}")
        for key, allowed in CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ValueError(f"config: {key} must be one of {', '.join(allowed)}, got {getattr(self, key)!r}")
        if self.encoder != "efficientnet-lite0" and not (self.encoder.startswith("r3m:") and len(self.encoder) > 4):
            raise ValueError(f"config: encoder must be efficientnet-lite0 or r3m:PATH, got {self.encoder!r}")
        if not self.finetune_actor_lr >= 0.0:  # also refuses NaN
            raise ValueError(f"config: finetune_actor_lr must be >= 0, got {self.finetune_actor_lr}")
        if not self.finetune_stddev >= 0.0:  # also refuses NaN
            raise ValueError(f"config: finetune_stddev must be >= 0, got {self.finetune_stddev}")
        if not 0.0 <= self.skill_relabel <= 1.0:
            raise ValueError(f"config: skill_relabel must be in [0, 1], got {self.skill_relabel}")
        if not 0.0 <= self.demo_fraction < 1.0:
            raise ValueError(
                "config: demo_fraction must be in [0, 1) (the rest of each batch is the robot's own), got "
                f"{self.demo_fraction}"
            )
        if not 0.0 <= self.joint_reader_min_explained <= 1.0:
            raise ValueError(
                f"config: joint_reader_min_explained must be in [0, 1], got {self.joint_reader_min_explained}"
            )
        if not self.demo_bc >= 0.0:
            raise ValueError(f"config: demo_bc must be >= 0, got {self.demo_bc}")
        for key in ("augment_colour", "augment_exposure"):
            if not 0.0 <= getattr(self, key) < 1.0:
                raise ValueError(f"config: {key} must be in [0, 1) (a spread about 1), got {getattr(self, key)}")
        if not self.demo_joint_noise >= 0.0:
            raise ValueError(f"config: demo_joint_noise must be >= 0 (rad), got {self.demo_joint_noise}")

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


#: `vgsd train` saves the model and the replay every this many env steps (a stopped run continues from there)
CHECKPOINT_EVERY = 5000
#: `vgsd eval`'s rollouts of each skill
EVAL_EPISODES_PER_SKILL = 3

TRAINER_SECTION = "trainer_node"

#: trainer_node's own parameters (beside the VGSDConfig fields in the same section)
TRAINER_NODE_DEFAULTS: dict[str, Any] = {
    "mode": "bags",  # bags | live | online
    "out": "runs/trainer",
    "prior_bags": [""],
    "checkpoint": "",
    "idle_timeout_s": 3.0,
    "save_every_episodes": 20,
    # online: the robots' namespaces (each runs sim_node, policy_node, skill_reward_node); "" is
    # the trainer's own namespace, one robot as before fleets
    "robots": [""],
    "robot_timeout_s": 10.0,  # online: a robot silent this long mid-episode loses the episode
    "weights_every_episodes": 1,  # online: the actor's weights to every robot after this many learnt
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

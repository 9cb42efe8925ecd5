"""The prior's episodes as demonstrations for phase 2 (``demo_fraction``).

A video prior has no actions. Where the bag also recorded the robot's joint readings beside the
frames (the arm in the video is the robot's own), each prior step becomes a transition the policy
could have made: its observation is the frame's features and those joints, as the robot's camera
and encoders give them, and its command is what an inverse dynamics model, fitted on the robot's
own phase-2 steps (the seed phase's random commands), infers from the joints before and after —
or, where the robot's controller is specified (``Env.commands_between``: a velocity-controlled
arm), the commands that controller is given for those joint moves; and where it gives one-step
commands (``Env.command_towards``), the robot rehearses each demonstration in its seed phase,
tracking its joint path closed loop, and what it did there replaces it (``rehearsal_paths``).
Each source is used where the env offers it, the first of rehearsal, controller, inverse dynamics.
A prior that is only video has no joint readings; its joints are then read off its frames by a
reader the robot trains on its own camera and joints (``demo_joints``: learning/joint_reading.py).
The skill of each demonstration is the one q_enc gives most of its frames (labels are never read),
and its reward the intrinsic reward, as for the robot's own episodes (docs/kitchen.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.bag_reader import PriorData, has_topic, read_prior
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.camera_env import CameraEnv
from vgsd_ros.learning.joint_reading import VideoJointReading
from vgsd_ros.learning.nets import adam, mlp


def joint_windows(q: torch.Tensor) -> torch.Tensor:
    """The inverse dynamics model's input for each step of joint paths ``q`` (… × T+1 × J):
    q_t, q_{t+1} − q_t and q_{t−1} − q_t (the step before carries the arm's speed, which the
    positions alone do not), clipped at the start; … × T × 3J."""
    prev = torch.cat([q[..., :1, :], q[..., :-2, :]], -2)
    now, nxt = q[..., :-1, :], q[..., 1:, :]
    return torch.cat([now, nxt - now, prev - now], -1)


class InverseDynamics(nn.Module):
    """a_t from the joints around step t (``joint_windows``), fitted on the robot's own steps."""

    def __init__(self, joints: int, action_dim: int, hidden: int = 256) -> None:
        super().__init__()
        self.net = mlp(3 * joints, hidden, action_dim, layernorm_trunk=False)
        self.register_buffer("mean", torch.zeros(3 * joints))
        self.register_buffer("std", torch.ones(3 * joints))

    @torch.no_grad()
    def forward(self, q: torch.Tensor) -> torch.Tensor:
        """Commands (… × T × A, in [−1, 1]) for joint paths ``q`` (… × T+1 × J)."""
        return self.net((joint_windows(q) - self.mean) / self.std).clamp(-1.0, 1.0)

    def commands(self, joints: np.ndarray) -> np.ndarray:
        """``forward`` on arrays: commands E × T × A for joints E × T+1 × J."""
        return self(torch.as_tensor(joints, dtype=torch.float32)).numpy()

    def fit(
        self,
        joints: np.ndarray,
        actions: np.ndarray,
        steps: int,
        rng: np.random.Generator,
        batch: int = 256,
        lr: float = 1e-3,
    ) -> float:
        """Regress the commands ``actions`` (E × T × A) on episodes' joints (E × T+1 × J);
        returns the last batch's mean squared error."""
        x = joint_windows(torch.as_tensor(joints, dtype=torch.float32)).flatten(0, 1)
        y = torch.as_tensor(actions, dtype=torch.float32).flatten(0, 1)
        self.mean.copy_(x.mean(0))
        self.std.copy_(x.std(0).clamp_min(1e-6))
        opt = adam(self.net.parameters(), lr)
        loss = torch.tensor(float("nan"))
        for _ in range(steps):
            i = torch.as_tensor(rng.integers(len(x), size=batch))
            loss = (self.net((x[i] - self.mean) / self.std) - y[i]).pow(2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        return loss.item()


def first_steps(episodes: list[np.ndarray], length: int) -> np.ndarray:
    """Each episode's first ``length``+1 steps, E × ``length``+1 × D; a shorter one held at its
    last state to that length (the behaviour is over and the world stays as it left it: the
    kitchen's 50-step tasks in its 60-step episodes)."""
    if not episodes:
        raise ValueError("prior: no episodes to turn into demonstrations")
    out = [
        e[: length + 1] if len(e) > length else np.concatenate([e, np.repeat(e[-1:], length + 1 - len(e), 0)])
        for e in episodes
    ]
    return np.stack(out).astype(np.float32)


def demo_observations(frames: PriorData, joints: PriorData, length: int) -> np.ndarray:
    """The policy's observations along each prior episode, ``[features, joints]`` of one stamp:
    E × ``length``+1 × D, each episode's first ``length``+1 steps (``first_steps``).

    ``frames`` and ``joints`` are the same bag read on its camera and joint topics; a frame takes
    the joint reading nearest its stamp. A ValueError where the bag holds no joint readings or
    the two readings do not cut the same episodes."""
    if not joints.episodes:
        raise ValueError(
            "prior: demo_fraction needs the prior's joint_states beside its frames (a video alone has no joint "
            "readings to pair them with); record them, or set demo_fraction: 0"
        )
    if len(frames) != len(joints):
        raise ValueError(
            f"prior: its frames form {len(frames)} episodes and its joint_states {len(joints)}; "
            "expected the same episodes on both topics"
        )
    paired = []
    for i, (f, q) in enumerate(zip(frames.episodes, joints.episodes)):
        if frames.stamps_ns and joints.stamps_ns:
            js = joints.stamps_ns[i]
            at = np.clip(np.searchsorted(js, frames.stamps_ns[i]), 1, len(js) - 1)
            at = np.where(np.abs(js[at - 1] - frames.stamps_ns[i]) <= np.abs(js[at] - frames.stamps_ns[i]), at - 1, at)
            q = q[at]
        elif len(q) != len(f):
            raise ValueError(
                f"prior: episode {i} has {len(f)} frames and {len(q)} joint readings and no stamps to pair them by"
            )
        paired.append(np.concatenate([f, q], 1))
    return first_steps(paired, length)


def labelled_demos(obs: np.ndarray, skills: np.ndarray, commands: np.ndarray) -> EpisodeReplay:
    """The demonstrations as a replay (never overwritten): observations E × T+1 × D, their
    commands E × T × A, one skill per episode."""
    E, T1, D = obs.shape
    demos = EpisodeReplay(E * (T1 - 1), T1 - 1, D, commands.shape[-1])
    for o, a, z in zip(obs, commands, skills):
        demos.add_episode(o, a, int(z))
    return demos


def demo_joint_source(cfg, data: PriorData, paths: Sequence[Path], env) -> str | None:
    """Where the demonstrations' joints come from (``demo_joints``): "state" (a state prior: its
    states are the joints), "recorded" (the bag's joint_states), "read" (read off the frames:
    learning/joint_reading.py) or None (a video alone and nothing to read them with: the reward
    alone). A ValueError where ``demo_joints`` asks for what the prior or the env cannot give."""
    if data.kind != "features":
        if cfg.demo_joints == "read":
            raise ValueError("demo_joints: read reads joints off a video's frames; this prior is states")
        return "state"
    recorded = all(has_topic(p, "joint_states") for p in paths)
    if cfg.demo_joints == "recorded" or (cfg.demo_joints == "auto" and recorded):
        return "recorded" if recorded else None
    # the reader learns from the robot's camera through the run's encoder, at postures the env gives
    sees_itself = isinstance(env, CameraEnv) and env.reaching_postures(0, np.random.default_rng(0)) is not None
    if cfg.demo_joints == "read" and not sees_itself:
        raise ValueError(
            f"demo_joints: read: {env.name} cannot see itself through the run's camera at postures of its own "
            "(a CameraEnv whose env gives Env.reaching_postures: vgsd train in the kitchen); set demo_joints: recorded"
        )
    return "read" if sees_itself else None


def give_prior_demos(agent, data: PriorData, paths: Sequence[Path], env, saved_reading: Path | None = None) -> None:
    """Give ``agent`` the prior's episodes as demonstrations where ``demo_fraction`` asks for them,
    their joints as ``demo_joint_source`` says, their commands from the robot's controller where
    the env gives them (until the robot has rehearsed them, ``rehearsal_paths``). Joints read off
    the frames go on from ``saved_reading`` where that file is (a resumed run's)."""
    cfg = agent.cfg
    if cfg.demo_fraction <= 0:
        return
    source = demo_joint_source(cfg, data, paths, env)
    if source is None:
        # a video alone: nothing to pair its frames with, so the robot learns from the reward alone
        print(
            f"prior {', '.join(map(str, paths))}: no joint_states beside the video; phase 2 without "
            "demonstrations (demo_fraction ignored)"
        )
        return
    if source == "read":
        # the reader reads pixels: the same bags' frames, cut into the same episodes
        frames = read_prior(paths, topic=cfg.observation_topic).episodes
        if [len(f) for f in frames] != [len(e) for e in data.episodes]:
            raise ValueError(f"prior {', '.join(map(str, paths))}: its frames and its features cut other episodes")
        reading = VideoJointReading(
            frames,
            env,
            cfg.joint_reader_play,
            cfg.joint_reader_rounds,
            cfg.joint_reader_fit_steps,
            cfg.joint_reader_refine_steps,
            np.random.default_rng(cfg.seed),
            cfg.joint_reader_compare_every,
            cfg.joint_reader_compare_hops,
        )
        if saved_reading is not None and saved_reading.is_file():
            reading.load(saved_reading)
            print(f"prior {', '.join(map(str, paths))}: the demonstrations' joints as {saved_reading} read them")
        else:
            print(
                f"prior {', '.join(map(str, paths))}: the demonstrations' joints read off its frames "
                f"({cfg.joint_reader_play} postures of reaching play, {cfg.joint_reader_rounds} rounds of "
                f"re-enactment, render and compare at every {cfg.joint_reader_compare_every}th frame with "
                f"{cfg.joint_reader_compare_hops} basin hops)"
            )
            reading.bootstrap(print)
        agent.joint_reading = reading
        agent.demo_imitated = imitated_commands(reading, cfg.joint_reader_min_explained, agent.action_dim)
        demos = first_steps(reading.paired(data.episodes), env.episode_length)
    else:
        demos = prior_demo_observations(data, paths, env)
    agent.use_prior_demos(demos, controller_commands(env, demos))
    if cfg.demo_joint_noise > 0:
        gains = env.command_gains()
        if gains is None:
            raise ValueError(
                f"demo_joint_noise: {env.name}'s controller gives no commands in proportion to its joints' moves "
                "(Env.command_gains) to correct the moved demonstrations by; set demo_joint_noise: 0"
            )
        agent.demo_command_gains = torch.as_tensor(gains, dtype=torch.float32)


def imitated_commands(reading: VideoJointReading, min_explained: float, action_dim: int) -> torch.Tensor | None:
    """1 for each command the actor imitates the read demonstrations in, 0 for a joint the reading
    does not read (``VideoJointReading.unread``); None: all. Command i drives joint i (the kitchen's
    seven arm speeds and two fingers); a robot whose commands are not its joints imitates them all.

    Why: read off frames that do not show it, a joint's reading is the reader's mean, and its
    commands a guess (the kitchen's fingers: shut on every step); imitated, the guess overrules
    what the critic learns of it (video alone: no grasp task on any run; with the fingers left to
    the critic, the right door on one run of 9, and 17 tasks in those 9 runs against 10 in 6;
    docs/kitchen_video_only.md)."""
    names = list(reading.env.joint_names)
    unread = reading.unread(min_explained) if min_explained > 0 else []  # 0: all imitated, however read
    if not unread or len(names) != action_dim:
        return None
    print(f"joint reader: {', '.join(unread)} not read off the frames; their commands are left to the critic")
    return torch.tensor([0.0 if n in unread else 1.0 for n in names])


def controller_commands(env, demos: np.ndarray) -> np.ndarray | None:
    """The commands (E × T × A) ``env``'s controller is given along the demonstrations' joints
    (``demos``' last values), or None where it gives none (``Env.commands_between``)."""
    known = [env.commands_between(q) for q in demos[..., -len(env.joint_names) :]]
    return None if any(c is None for c in known) else np.stack(known).astype(np.float32)


def rehearsal_paths(agent, env) -> np.ndarray | None:
    """The joint paths (E × T+1 × J) of ``agent``'s demonstrations for the robot to rehearse, or
    None: no demonstrations, already labelled, or a controller without one-step commands
    (``Env.command_towards``; their commands then come from its specification).

    Why: the prior's moves are not always ones the robot's commands make. PointMass executes each
    axis snapped to 5 levels, so a reach along 210° (command (−0.69, −0.40)) executes as the 225°
    diagonal; imitated open loop, a skill follows the diagonal, and a critic that learnt from
    demonstrations whose commands moved along 210° cannot correct it. Tracked closed loop, the
    robot's own controller turns each drift into the next command's correction (on PointMass a
    mix of (−1, −0.5) and (−0.5, −0.5) along the 210° line); what the robot did there, its states
    and its commands, is a demonstration it can execute, and the actor learns the correction with
    it (docs/decisions.md)."""
    if getattr(agent, "demo_obs", None) is None or agent.demos is not None:
        return None  # a baseline has no demonstrations
    joints = agent.demo_obs[..., -len(env.joint_names) :]
    if env.command_towards(joints[0, 0], joints[0, 1]) is None:
        return None
    return joints


def prior_demo_observations(data: PriorData, paths: Sequence[Path], env) -> np.ndarray:
    """The prior's episodes as ``env``'s policy observes them (``demo_fraction``), each cut to a
    phase-2 episode's length: a state prior's states; a video's features beside the joint
    readings the same bags hold (``demo_observations``)."""
    if data.kind != "features":
        return first_steps(data.episodes, env.episode_length)
    joints = read_prior(paths, topic="joint_states", joint_names=env.joint_names)
    return demo_observations(data, joints, env.episode_length)

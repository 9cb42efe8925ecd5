"""A robot seen as a video run's policy sees it: its camera through the run's frozen encoder and
projection, then its own joint positions (no object joints, no task labels)."""

from __future__ import annotations

import time

import numpy as np

from vgsd_ros.envs.base import Env
from vgsd_ros.learning.frame_features import FrameObserver, coded_like_the_prior


class CameraEnv(Env):
    """``env`` whose observation at each step is ``[features of the rendered frame (d),
    joint positions (n)]``; the first ``feature_dim`` values are what the video-pretrained
    skill and value models read. ``seconds`` adds up the time spent in physics, rendering and
    encoding, for the cost split of a step."""

    def __init__(self, env: Env, observer: FrameObserver, width: int = 84, height: int = 84) -> None:
        self.env, self.observer, self.width, self.height = env, observer, width, height
        self.name = f"{env.name}+camera"
        self.joint_names = env.joint_names
        self.object_joint_names = env.object_joint_names
        self.action_spec, self.control_period = env.action_spec, env.control_period
        self.episode_length, self.camera_fovy = env.episode_length, env.camera_fovy
        self.feature_dim = observer.dim
        self.frame: np.ndarray | None = None  # the last rendered frame
        self.seconds = {"physics": 0.0, "render": 0.0, "encode": 0.0}
        self._unmoved = np.random.default_rng(0)  # show_posture's, drawn from for no object when moved=0

    @property
    def obs_dim(self) -> int:
        return self.feature_dim + len(self.joint_names)

    def _observe(self, joints: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        self.frame = self.env.render(self.width, self.height)
        t1 = time.perf_counter()
        features = self.observer(self.frame)
        self.seconds["render"] += t1 - t0
        self.seconds["encode"] += time.perf_counter() - t1
        return np.concatenate([features.astype(np.float64), joints])

    def reset(self, seed: int | None = None) -> np.ndarray:
        t0 = time.perf_counter()
        joints = self.env.reset(seed=seed)
        self.seconds["physics"] += time.perf_counter() - t0
        return self._observe(joints)

    def step(self, action: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        joints = self.env.step(action)
        self.seconds["physics"] += time.perf_counter() - t0
        return self._observe(joints)

    def render(self, width: int, height: int) -> np.ndarray:
        return self.env.render(width, height)

    def joint_positions(self) -> np.ndarray:
        return self.env.joint_positions()

    def object_positions(self) -> np.ndarray:
        return self.env.object_positions()

    def commands_between(self, joints: np.ndarray) -> np.ndarray | None:
        return self.env.commands_between(joints)

    def command_gains(self) -> np.ndarray | None:
        return self.env.command_gains()

    def command_towards(self, joints: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        return self.env.command_towards(joints, target)

    def reaching_postures(self, n: int, rng: np.random.Generator) -> np.ndarray | None:
        return self.env.reaching_postures(n, rng)

    def show_posture(self, joints: np.ndarray, rng: np.random.Generator, moved: float = 0.5) -> np.ndarray:
        return self.env.show_posture(joints, rng, moved)

    def frames_at(self, postures: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The robot's camera frames, coded as the prior's were, with the robot at each of
        ``postures`` (the scene's objects moved at random: ``show_posture``), and the joints it
        reads there; N × H × W × 3 uint8, N × n. Leaves the env mid-scene: reset it before the
        next episode."""
        frames, joints = [], []
        for q in postures:
            joints.append(self.env.show_posture(q, rng))
            frames.append(self.env.render(self.width, self.height))
        if not frames:
            return np.zeros((0, self.height, self.width, 3), np.uint8), np.zeros((0, len(self.joint_names)), np.float32)
        coded = coded_like_the_prior(np.stack(frames), self.observer.projection.frame_codec)
        return coded, np.stack(joints).astype(np.float32)

    def frame_at(self, posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The robot's camera frame, coded as the prior's were, with the robot at rest at
        ``posture`` and the scene's objects where an episode starts, and the posture it took
        there (within its joints' range); for render and compare (learning/joint_reading.py)."""
        joints = self.env.show_posture(posture, self._unmoved, moved=0.0)
        frame = self.env.render(self.width, self.height)[None]
        return coded_like_the_prior(frame, self.observer.projection.frame_codec)[0], joints

    def task_success(self, task: str) -> bool:
        return self.env.task_success(task)

    def close(self) -> None:
        self.env.close()

"""The small interface every simulated robot offers: reset, step, render, joint names, actions."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActionSpec:
    dim: int
    low: float = -1.0
    high: float = 1.0


class Env(abc.ABC):
    """A MuJoCo robot stepped at a fixed control period; observations are its joint positions."""

    name: str
    joint_names: tuple[str, ...]
    object_joint_names: tuple[str, ...] = ()  # task objects (doors, switches), for evaluation
    action_spec: ActionSpec
    control_period: float
    episode_length: int
    camera_fovy: float

    @abc.abstractmethod
    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode; returns the joint positions."""

    @abc.abstractmethod
    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply one action for one control period; returns the joint positions."""

    @abc.abstractmethod
    def render(self, width: int, height: int) -> np.ndarray:
        """An H×W×3 uint8 RGB frame from the default camera."""

    @abc.abstractmethod
    def joint_positions(self) -> np.ndarray:
        """Current positions of ``joint_names``."""

    def object_positions(self) -> np.ndarray:
        """Current positions of ``object_joint_names`` (none by default)."""
        return np.zeros(0)

    def commands_between(self, joints: np.ndarray) -> np.ndarray | None:
        """The commands (T × A) this robot's own controller is given to move its joints along
        ``joints`` (T+1 × len(joint_names)), read from the controller's specification; None where
        the env gives no such model (a learned inverse dynamics model stands in:
        learning/prior_demos.py)."""
        return None

    def command_gains(self) -> np.ndarray | None:
        """J × A (J = len(joint_names)): how much each command changes per unit (rad) more that
        each joint is to move in one control period, where the controller's specification makes
        it proportional (a velocity-controlled joint); a zero row for a joint it does not move in
        proportion to a command (a gripper's open or close); None where it gives no such model."""
        return None

    def command_towards(self, joints: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """The command this robot's controller is given to move its joints from ``joints`` to
        ``target`` in one control period, whether or not it can execute it as given (a tracker's
        command, closed loop: learning/prior_demos.py rehearses the prior with it); None where
        the controller's specification gives no such one-step command."""
        return None

    def reaching_postures(self, n: int, rng: np.random.Generator) -> np.ndarray | None:
        """``n`` joint postures (n × len(joint_names)) of the robot reaching about its workspace,
        for it to see itself in (learning/joint_reading.py); None where the env offers none."""
        return None

    def show_posture(self, joints: np.ndarray, rng: np.random.Generator, moved: float = 0.5) -> np.ndarray:
        """Place the robot at rest at ``joints`` for its camera, each of the scene's objects moved at
        random with probability ``moved``; returns the joints it reads there (where
        ``reaching_postures`` gives postures)."""
        raise ValueError(f"show_posture: {self.name} cannot be placed at a posture to see itself")

    def task_success(self, task: str) -> bool:  # pragma: no cover - overridden where tasks exist
        raise ValueError(f"task: {self.name} has no task {task!r}")

    def close(self) -> None:
        """Free renderer resources."""


class MujocoEnv(Env):
    """An Env on a MuJoCo model (``self.model``, ``self.data``), with one cached renderer per size."""

    camera: object  # a camera name of the model, or an mjvCamera

    def render(self, width: int, height: int) -> np.ndarray:
        renderers = self._renderer_cache()
        if (width, height) not in renderers:
            import mujoco

            renderers[(width, height)] = mujoco.Renderer(self.model, height=height, width=width)
        renderer = renderers[(width, height)]
        renderer.update_scene(self.data, camera=self.camera)
        return renderer.render()

    def close(self) -> None:
        renderers = self._renderer_cache()
        for r in renderers.values():
            r.close()
        renderers.clear()

    def _renderer_cache(self) -> dict:
        if not hasattr(self, "_renderers"):
            self._renderers: dict[tuple[int, int], object] = {}
        return self._renderers

    def check_action(self, action: np.ndarray) -> np.ndarray:
        """The action as a float array of the right length, or a ValueError saying what was expected."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.size != self.action_spec.dim:
            raise ValueError(f"action: expected {self.action_spec.dim} values, got {a.size}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action: expected finite values, got {a.tolist()}")
        return a

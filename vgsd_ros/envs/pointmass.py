"""PointMass in MuJoCo: a velocity-commanded point in a 2 m square arena."""

from __future__ import annotations

import numpy as np

from vgsd_ros.envs.base import ActionSpec, MujocoEnv

ARENA_HALF_WIDTH = 1.0  # walls at |x|, |y| = 1 m
MAX_SPEED = 0.25  # m/s per axis at |action| = 1
CONTROL_PERIOD = 0.1  # s
PHYSICS_TIMESTEP = 0.01  # s, so 10 substeps per control period
EPISODE_LENGTH = 50
START_NOISE = 0.01  # m
CAMERA_FOVY = 45.0

_XML = f"""
<mujoco model="pointmass">
  <option timestep="{PHYSICS_TIMESTEP}" gravity="0 0 0" integrator="Euler"/>
  <visual><global offwidth="1024" offheight="1024"/><quality shadowsize="0"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".92 .92 .92" rgb2=".85 .85 .85"
             width="200" height="200"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" castshadow="false"/>
    <geom name="floor" type="plane" size="1.2 1.2 .1" material="grid" contype="0" conaffinity="0"/>
    <geom name="wall_px" type="box" pos=" 1.025 0 .05" size=".025 1.05 .05" rgba=".4 .4 .45 1"/>
    <geom name="wall_nx" type="box" pos="-1.025 0 .05" size=".025 1.05 .05" rgba=".4 .4 .45 1"/>
    <geom name="wall_py" type="box" pos="0  1.025 .05" size="1.05 .025 .05" rgba=".4 .4 .45 1"/>
    <geom name="wall_ny" type="box" pos="0 -1.025 .05" size="1.05 .025 .05" rgba=".4 .4 .45 1"/>
    <camera name="top" pos="0 0 2.7" xyaxes="1 0 0 0 1 0" fovy="{CAMERA_FOVY}"/>
    <body name="pointmass" pos="0 0 .05">
      <joint name="root_x" type="slide" axis="1 0 0" limited="true"
             range="{-ARENA_HALF_WIDTH} {ARENA_HALF_WIDTH}" damping="0"/>
      <joint name="root_y" type="slide" axis="0 1 0" limited="true"
             range="{-ARENA_HALF_WIDTH} {ARENA_HALF_WIDTH}" damping="0"/>
      <geom name="pointmass" type="sphere" size=".04" rgba=".85 .2 .15 1" mass="1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def discretize(action: np.ndarray, levels: int) -> np.ndarray:
    """Snap each axis of ``action`` (clipped to [-1, 1]) to the nearest of ``levels`` even levels."""
    a = np.clip(action, -1.0, 1.0)
    if levels < 2:
        return a
    return np.round((a + 1.0) * 0.5 * (levels - 1)) / (levels - 1) * 2.0 - 1.0


class PointMass(MujocoEnv):
    """Action in [-1, 1]² is a velocity command; the simulator integrates it for 0.1 s.

    The slide joints' limits are the walls; MuJoCo's limit constraint stops the point there, and
    the position is clamped to the range so that a step never ends a hair outside it.
    """

    name = "pointmass"
    joint_names = ("root_x", "root_y")
    action_spec = ActionSpec(dim=2)
    control_period = CONTROL_PERIOD
    episode_length = EPISODE_LENGTH
    camera_fovy = CAMERA_FOVY
    camera = "top"

    def __init__(self, action_levels: int = 5, seed: int | None = None) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(_XML)
        self.data = mujoco.MjData(self.model)
        self.action_levels = action_levels
        self._substeps = int(round(CONTROL_PERIOD / PHYSICS_TIMESTEP))
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:2] = self._rng.uniform(-START_NOISE, START_NOISE, size=2)
        self._mujoco.mj_forward(self.model, self.data)
        return self.joint_positions()

    def step(self, action: np.ndarray) -> np.ndarray:
        a = discretize(self.check_action(action), self.action_levels)
        self.data.qvel[:2] = a * MAX_SPEED
        self._mujoco.mj_step(self.model, self.data, nstep=self._substeps)
        np.clip(self.data.qpos[:2], -ARENA_HALF_WIDTH, ARENA_HALF_WIDTH, out=self.data.qpos[:2])
        self.data.qvel[:2] = 0.0
        self._mujoco.mj_forward(self.model, self.data)
        return self.joint_positions()

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[:2].copy()

    def commands_between(self, joints: np.ndarray) -> np.ndarray:
        """The velocity command of each step is its displacement over MAX_SPEED · CONTROL_PERIOD
        (a move the walls cut short reads as the smaller command that makes it)."""
        q = np.asarray(joints, dtype=np.float64)
        return np.clip((q[1:] - q[:-1]) / (MAX_SPEED * CONTROL_PERIOD), -1.0, 1.0)

    def command_towards(self, joints: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The velocity command that would cover ``target`` − ``joints`` in one step (clipped to
        [−1, 1]); the sim executes it snapped to ``action_levels``."""
        return self.commands_between(np.stack([joints, target]))[0]

    def set_position(self, xy: np.ndarray) -> None:
        self.data.qpos[:2] = np.clip(xy, -ARENA_HALF_WIDTH, ARENA_HALF_WIDTH)
        self._mujoco.mj_forward(self.model, self.data)

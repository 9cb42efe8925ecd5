"""Franka Kitchen on plain MuJoCo: the gymnasium-robotics MJCF, our own control and tasks.

Only the model files come from gymnasium-robotics; its Python helpers are never imported
(they break on mujoco ≥ 3.12: an enum comparison in its joint helpers).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from vgsd_ros.envs.base import ActionSpec, MujocoEnv

PHYSICS_SUBSTEPS = 40  # 40 × 2 ms = 80 ms per control step (12.5 Hz), as in D4RL/Gymnasium
EPISODE_LENGTH = 50
VELOCITY_SCALE = 2.0  # rad/s at |action| = 1 (D4RL's act_rng)
# The model damps the four big arm joints at 100 N·m·s/rad against 87 N·m torque limits, which
# caps them at 0.87 rad/s although the action scale is 2 rad/s (a real Panda: 2.175 rad/s). At
# 30 the servos reach the commanded 2 rad/s and still settle without overshoot; 100 restores
# the original dynamics.
ARM_DAMPING = 30.0
FINGER_FRICTION = 2.0  # sliding friction of the finger geoms (the model's: 1.0)
MAX_LEAD = 0.3  # rad between the position target and the measured pose
# A commanded gripper moves both fingers 5–11 mm a step (of their 40 mm); a grasped handle's
# pushes move one finger open and the other shut, or one of them by under 2 mm (the experts' episodes).
GRIPPER_MOVE = 0.05
START_NOISE = 0.02  # rad, uniform per arm joint around the keyframe pose
ROBOT_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8)) + (
    "robot:panda0_finger_joint1",
    "robot:panda0_finger_joint2",
)
# A free view of the whole workspace: every task object and the arm (Gymnasium's default
# view, distance 2.2 azimuth 70, cuts off the slide cabinet).
DEFAULT_VIEW = {"distance": 2.8, "azimuth": 90.0, "elevation": -30.0, "lookat": (-0.25, 0.6, 2.05)}
DEFAULT_FOVY = 45.0  # MuJoCo's free-camera field of view (model.vis.global_.fovy)
# Lean visual geometry (``lean_geometry``), for rendering only. The Panda's visual meshes are
# 134k of the scene's 142k faces, and MuJoCo draws each of the kitchen's 117 cylinders and
# capsules with 28 slices × 16 stacks: on a CPU renderer (llvmpipe) those vertices, not the
# pixels, are the cost of a frame. A tenth of the Panda's faces and 12 × 6 primitives take an
# 84 × 84 frame from 24–33 ms to about 6, and change it by under 1/255 a pixel on average
# (benchmarks/kitchen_render.py).
LEAN_MESH_REDUCTION = 0.9  # the share of each Panda visual mesh's faces removed (quadric decimation)
LEAN_SLICES, LEAN_STACKS = 12, 6


@dataclass(frozen=True)
class KitchenTask:
    """A task is one object joint driven to a goal value.

    Goals follow R3M's kitchen-v3 tasks, re-derived on this model's joint ranges and signs;
    ``solved`` is R3M's test, the goal error under 15 % of the joint's range. ``episode_length``
    is how many control steps an expert episode of the task takes (R3M: 50).
    """

    name: str
    joint: str
    goal: float
    joint_range: tuple[float, float]
    site: str  # the model's site on the part the hand works (a handle, the switch, the knob)
    episode_length: int = EPISODE_LENGTH

    @property
    def tolerance(self) -> float:
        return 0.15 * (self.joint_range[1] - self.joint_range[0])

    def solved(self, value: float) -> bool:
        return abs(value - self.goal) < self.tolerance


TASKS: dict[str, KitchenTask] = {
    t.name: t
    for t in (
        # the left door's handle is at the edge of this arm's reach: its expert needs two moves
        # (data/kitchen_experts._ldoor_open) and opens the door by step 47-53, so its episodes are longer
        KitchenTask("ldoor_open", "left_hinge_cabinet", -1.25, (-1.57, 0.0), "hinge_site1", episode_length=60),
        KitchenTask("rdoor_open", "right_hinge_cabinet", 1.25, (0.0, 1.57), "hinge_site2"),
        KitchenTask("sdoor_open", "slide_cabinet", 0.44, (0.0, 0.44), "slide_site"),
        KitchenTask("light_on", "light_switch", -0.7, (-0.7, 0.0), "light_site"),
        KitchenTask("micro_open", "microwave", -1.25, (-2.094, 0.0), "microhandle_site"),
        KitchenTask("knob1_on", "knob_Joint_1", -1.57, (-1.57, 0.0), "knob1_site"),
    )
}
OBJECT_JOINTS = tuple(t.joint for t in TASKS.values())
# An episode of the robot's own (phase 2, evaluation, sim_node) is as long as the longest task's:
# a skill's task is not known while it learns, and the left door's needs 60 steps. Evaluation
# scores each task on its own first ``episode_length`` steps (evaluation/kitchen_eval.py).
KITCHEN_EPISODE_LENGTH = max(t.episode_length for t in TASKS.values())

EPISODE_SUCCESS_STEPS = 5  # R3M: an episode succeeds when solved on more than 5 steps


def tasks_achieved(objects: np.ndarray) -> list[str]:
    """The tasks an episode achieved, from its object joints (T+1 × len(OBJECT_JOINTS), the
    reset's first), each task within its own episode: its first ``KitchenTask.episode_length``
    steps (R3M's 50; the left door's 60)."""
    objects = np.asarray(objects)
    done = []
    for name, task in TASKS.items():
        values = objects[: task.episode_length + 1, OBJECT_JOINTS.index(task.joint)]
        if sum(task.solved(v) for v in values) > EPISODE_SUCCESS_STEPS:
            done.append(name)
    return done


def task_progress(objects: np.ndarray) -> dict[str, float]:
    """How far each task's object joint got from where the episode began towards its goal, at
    best (0: never moved that way, 1: at the goal), from the object joints (T × len(OBJECT_JOINTS))."""
    objects = np.asarray(objects)
    out = {}
    for name, task in TASKS.items():
        values = objects[:, OBJECT_JOINTS.index(task.joint)]
        span = task.goal - values[0]
        out[name] = float(np.clip((values - values[0]) / span, 0.0, 1.0).max()) if abs(span) > 1e-9 else 1.0
    return out


GRIPPER_SITE = "end_effector"  # between the fingers


def kitchen_model_path() -> Path:
    """The Franka Kitchen MJCF installed with gymnasium-robotics (found without importing it)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or spec.origin is None:
        raise RuntimeError(
            "env kitchen: the Franka Kitchen model comes from the gymnasium-robotics package; "
            "install it with `pip install 'vgsd_ros[kitchen]'` (gymnasium-robotics==1.4.2)"
        )
    path = Path(spec.origin).parent / "envs/assets/kitchen_franka/kitchen_assets/kitchen_env_model.xml"
    if not path.exists():
        raise RuntimeError(f"env kitchen: expected the kitchen model at {path}")
    return path


def read_binary_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A binary STL file's vertices (V × 3, shared corners merged) and faces (F × 3 indices)."""
    raw = path.read_bytes()
    if len(raw) < 84:
        raise ValueError(f"{path}: not a binary STL file ({len(raw)} bytes)")
    count = int(np.frombuffer(raw, np.uint32, 1, 80)[0])
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    if len(raw) != 84 + count * record.itemsize:
        raise ValueError(f"{path}: not a binary STL file (header says {count} triangles, size is {len(raw)} bytes)")
    corners = np.frombuffer(raw, record, count, 84)["corners"].reshape(-1, 3)
    vertices, index = np.unique(corners, axis=0, return_inverse=True)
    return vertices.astype(np.float64), index.reshape(-1, 3).astype(np.int32)


@lru_cache(maxsize=None)
def decimated_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The STL mesh at ``path`` with LEAN_MESH_REDUCTION of its faces removed by quadric
    decimation (deterministic; once per process and file)."""
    import fast_simplification

    vertices, faces = read_binary_stl(path)
    vertices, faces = fast_simplification.simplify(
        vertices.astype(np.float32), faces, target_reduction=LEAN_MESH_REDUCTION
    )
    return np.asarray(vertices, np.float64).ravel(), np.asarray(faces, np.int32).ravel()


def _lean_visual_meshes(spec) -> None:
    """Replace the Panda's visual meshes (``*_viz`` from ``visual/``) in ``spec`` by decimated
    copies. They belong to geoms that never collide, and every body's inertia is given in the
    model, so the physics is the same to the bit (test/envs/test_kitchen.py)."""
    mesh_dir = kitchen_model_path().parent / spec.meshdir
    for mesh in spec.meshes:
        if mesh.name.endswith("_viz") and mesh.file.startswith("visual/"):
            vertices, faces = decimated_mesh(mesh_dir / mesh.file)
            mesh.file = ""
            mesh.uservert, mesh.userface = vertices, faces


def _compile_model(arm_damping: float, lean_geometry: bool = True):
    """The kitchen MJCF with three changes to the robot, made on the spec before compiling:
    the big joints' damping (see ARM_DAMPING), gravity compensation on the arm's links, as a real
    Panda's controller does (without it the servos settle centimetres below their targets), and
    the finger pads' friction (FINGER_FRICTION); with ``lean_geometry``, lighter visual meshes.
    """
    import mujoco

    spec = mujoco.MjSpec.from_file(str(kitchen_model_path()))
    if lean_geometry:
        _lean_visual_meshes(spec)
    for name in ROBOT_JOINTS[:4]:
        spec.joint(name).damping[0] = arm_damping
    for i in range(8):
        spec.body(f"panda0_link{i}").gravcomp = 1.0
    for side in ("left", "right"):
        finger = spec.body(f"panda0_{side}finger")
        finger.gravcomp = 1.0
        for geom in finger.geoms:
            # rubber finger pads: the model's μ = 1 lets a grasped handle slide out of the
            # fingers as soon as a door pulls back on it
            geom.friction[0] = FINGER_FRICTION
    return spec.compile()


def task_by_name(name: str) -> KitchenTask:
    if name not in TASKS:
        raise ValueError(f"task: expected one of {', '.join(TASKS)}, got {name!r}")
    return TASKS[name]


class Kitchen(MujocoEnv):
    """9-d joint-velocity actions in [-1, 1] (7 arm joints, 2 fingers), 12.5 Hz, 60 steps
    (``KITCHEN_EPISODE_LENGTH``).

    An action is a joint velocity (2 rad/s at 1, D4RL's scale) integrated into the position
    targets of the model's position actuators, clipped to the joint ranges.
    Rendering is fast by default: shadows, reflections and multisampling off (``fast_render``),
    and lean visual geometry (``lean_geometry``: the physics is the same either way).
    """

    name = "kitchen"
    joint_names = ROBOT_JOINTS
    object_joint_names = OBJECT_JOINTS
    action_spec = ActionSpec(dim=9)
    control_period = PHYSICS_SUBSTEPS * 0.002
    episode_length = KITCHEN_EPISODE_LENGTH
    camera_fovy = DEFAULT_FOVY

    def __init__(
        self,
        seed: int | None = None,
        *,
        camera: str = "default",
        fast_render: bool = True,
        episode_length: int = KITCHEN_EPISODE_LENGTH,
        arm_damping: float = ARM_DAMPING,
        lean_geometry: bool = True,
        view_offset: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = _compile_model(arm_damping, lean_geometry)
        if lean_geometry:
            self.model.vis.quality.numslices, self.model.vis.quality.numstacks = LEAN_SLICES, LEAN_STACKS
        if fast_render:
            # Shadows, reflections and 8× multisampling off: 36 ms a frame instead of 70–95 on
            # this CPU at 84–224 px (EGL on Mesa; benchmarks/kitchen_sim.py).
            self.model.vis.quality.shadowsize = 0
            self.model.vis.quality.offsamples = 0
            self.model.mat_reflectance[:] = 0.0
        jid = lambda n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self.data = mujoco.MjData(self.model)
        self.episode_length = episode_length
        self.control_period = PHYSICS_SUBSTEPS * float(self.model.opt.timestep)
        self._rng = np.random.default_rng(seed)
        # qpos / dof indices of the robot joints and their ranges (the experts' controller reads them)
        self.robot_qpos = np.array([self.model.jnt_qposadr[jid(n)] for n in ROBOT_JOINTS])
        self.robot_dofs = np.array([self.model.jnt_dofadr[jid(n)] for n in ROBOT_JOINTS])
        self._object_qpos = np.array([self.model.jnt_qposadr[jid(n)] for n in OBJECT_JOINTS])
        self._object_ranges = self.model.jnt_range[[jid(n) for n in OBJECT_JOINTS]].copy()
        self.joint_low = self.model.jnt_range[[jid(n) for n in ROBOT_JOINTS], 0].copy()
        self.joint_high = self.model.jnt_range[[jid(n) for n in ROBOT_JOINTS], 1].copy()
        self.camera = self._make_camera(camera, view_offset)
        if not isinstance(self.camera, str):
            self.camera_fovy = float(self.model.vis.global_.fovy)
        else:
            cid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            self.camera_fovy = float(self.model.cam_fovy[cid])
        self.reset()

    def _make_camera(self, camera: str, view_offset: tuple[float, float] = (0.0, 0.0)):
        """The free default view, turned by ``view_offset`` (azimuth, elevation, degrees: another
        mount of the same camera), or a camera of the model."""
        mujoco = self._mujoco
        if camera == "default":
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.distance = DEFAULT_VIEW["distance"]
            cam.azimuth = DEFAULT_VIEW["azimuth"] + float(view_offset[0])
            cam.elevation = DEFAULT_VIEW["elevation"] + float(view_offset[1])
            cam.lookat[:] = DEFAULT_VIEW["lookat"]
            return cam
        if any(view_offset):
            raise ValueError(f"view_offset: turns the 'default' view only, not the model's camera {camera!r}")
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(self.model.ncam)]
            raise ValueError(f"camera: expected 'default' or one of {names}, got {camera!r}")
        return camera

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        joints = self.model.key_qpos[0][self.robot_qpos].copy()
        joints[:7] += self._rng.uniform(-START_NOISE, START_NOISE, size=7)
        return self._rest_at(joints)

    def start_at(self, joints: np.ndarray) -> np.ndarray:
        """Reset with the robot at rest at ``joints`` (a recorded first state, to replay an
        episode from) instead of the perturbed start pose; the objects at their start."""
        return self._rest_at(np.clip(joints, self.joint_low, self.joint_high))

    def _rest_at(self, joints: np.ndarray) -> np.ndarray:
        """The keyframe's scene with the robot at rest at ``joints``, its servos holding them."""
        mujoco = self._mujoco
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        self.data.qpos[self.robot_qpos] = joints
        self._target = self.data.qpos[self.robot_qpos].copy()
        self.data.ctrl[:] = self._target
        mujoco.mj_forward(self.model, self.data)
        return self.joint_positions()

    def step(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(self.check_action(action), -1.0, 1.0)
        # The command integrates into a held position target, so a zero action holds the pose
        # (D4RL re-bases on the measured pose each step, which lets the arm sag under gravity).
        # The target stays within MAX_LEAD of the measured pose: no wind-up against contacts.
        q = self.data.qpos[self.robot_qpos]
        target = self._target + VELOCITY_SCALE * a * self.control_period
        target = np.clip(target, q - MAX_LEAD, q + MAX_LEAD)
        self._target = np.clip(target, self.joint_low, self.joint_high)
        self.data.ctrl[:] = self._target
        self._mujoco.mj_step(self.model, self.data, nstep=PHYSICS_SUBSTEPS)
        return self.joint_positions()

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self.robot_qpos].copy()

    def show_posture(self, joints: np.ndarray, rng: np.random.Generator, moved: float = 0.5) -> np.ndarray:
        """The robot at rest at ``joints``, each task object moved to a random position of its
        range with probability ``moved`` (a video's arm is seen beside doors open and shut);
        returns the joints it reads there. For seeing itself, not for an episode."""
        self._rest_at(np.clip(joints, self.joint_low, self.joint_high))
        for adr, (low, high) in zip(self._object_qpos, self._object_ranges):
            if high > low and rng.random() < moved:
                self.data.qpos[adr] = rng.uniform(low, high)
        self._mujoco.mj_forward(self.model, self.data)
        return self.joint_positions()

    def reaching_postures(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` postures of reaching play (``kitchen_experts.reaching_postures``)."""
        from vgsd_ros.data.kitchen_experts import reaching_postures

        return reaching_postures(self, n, rng)

    def commands_between(self, joints: np.ndarray) -> np.ndarray:
        """The arm's commands are its joint velocities over each step, in units of
        VELOCITY_SCALE; the fingers' is the gripper's: open or close, changed only where both
        fingers move the same way by more than GRIPPER_MOVE of their range in one step (at the
        start: towards the limit they are nearer). A close command held while the fingers rest on
        a handle is what keeps the grasp, which their standing still does not show; and a grasped
        handle that turns or slides in the fingers pushes one of them open and the other shut,
        which a command never does (read as commands, those pushes let go of the handle: replayed
        open loop, the microwave's demonstrations opened it 0 times of 10 instead of 10)."""
        q = np.asarray(joints, dtype=np.float64)
        commands = np.clip((q[1:] - q[:-1]) / (VELOCITY_SCALE * self.control_period), -1.0, 1.0)
        fingers = slice(7, None)  # the two finger joints follow the seven arm joints (ROBOT_JOINTS)
        low, high = self.joint_low[fingers], self.joint_high[fingers]
        grip = 1.0 if np.mean(q[0, fingers]) > np.mean((low + high) / 2) else -1.0
        moved = q[1:, fingers] - q[:-1, fingers]
        threshold = GRIPPER_MOVE * (high - low)
        for t in range(len(moved)):
            if np.all(moved[t] > threshold):
                grip = 1.0
            elif np.all(moved[t] < -threshold):
                grip = -1.0
            commands[t, fingers] = grip
        return commands

    def command_gains(self) -> np.ndarray:
        """The arm's command is its joints' speed over a step in units of VELOCITY_SCALE; the
        fingers' open/close moves them by no amount in proportion to it (zero rows)."""
        gains = np.zeros((len(ROBOT_JOINTS), self.action_spec.dim))
        arm = np.arange(7)  # the seven arm joints before the two fingers (ROBOT_JOINTS)
        gains[arm, arm] = 1.0 / (VELOCITY_SCALE * self.control_period)
        return gains

    @property
    def position_target(self) -> np.ndarray:
        """The servos' position targets (what the velocity commands have integrated to)."""
        return self._target.copy()

    def object_positions(self) -> np.ndarray:
        """Positions of ``object_joint_names`` (the task joints)."""
        return self.data.qpos[self._object_qpos].copy()

    def object_position(self, joint: str) -> float:
        return float(self.data.qpos[self._object_qpos[OBJECT_JOINTS.index(joint)]])

    def site_position(self, site: str) -> np.ndarray:
        """World position of one of the model's sites (``KitchenTask.site``, ``GRIPPER_SITE``)."""
        sid = self._mujoco.mj_name2id(self.model, self._mujoco.mjtObj.mjOBJ_SITE, site)
        if sid < 0:
            raise ValueError(f"site: the kitchen model has no site {site!r}")
        return self.data.site_xpos[sid].copy()

    def task_solved(self, task: str) -> bool:
        """Whether ``task``'s object joint is at its goal now."""
        t = task_by_name(task)
        return t.solved(self.object_position(t.joint))

    def task_success(self, task: str) -> bool:
        return self.task_solved(task)

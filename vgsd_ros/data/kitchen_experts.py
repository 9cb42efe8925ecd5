"""Scripted Franka Kitchen experts: waypoints for the gripper, tracked with MuJoCo's Jacobians.

Each task is a short script of gripper poses relative to its object (a handle, a switch, a
knob), read from the model's sites at the start of the episode. A resolved-rate controller
turns the pose error into joint velocities (damped least squares on the site Jacobian, a
null-space pull towards the start posture), which are exactly the environment's actions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vgsd_ros.envs.kitchen import EPISODE_SUCCESS_STEPS, GRIPPER_SITE, VELOCITY_SCALE, Kitchen, task_by_name

EE_SITE = GRIPPER_SITE
MAX_SPEED = 1.0  # m/s of the reference gripper
MAX_TURN = 2.0  # rad/s
POSITION_GAIN = 15.0  # 1/s
ROTATION_GAIN = 6.0  # 1/s
DAMPING = 3e-3
NULL_GAIN = 0.5
SAG_RATE = 0.2  # per step
MAX_SAG = 0.05  # m
SAG_WINDOW = 0.06  # m
MAX_REF_LEAD = 0.15  # rad
JOINT_SPEED = np.array([1.8, 1.8, 1.8, 1.8, 1.1, 1.1, 1.1])  # rad/s the servos can follow
OPEN, CLOSED = 1.0, -1.0
KNOB_YAW = np.radians(-20.0)
FINGER_REACH = 0.045  # m from the gripper site to the closed finger tips' pads, along the hand
KNOB_PUSH_RADIUS = 0.044  # m from the knob's axis to the finger tips, beside the bar's upper end
KNOB_PUSH_ANGLES = (np.radians(150.0), np.radians(15.0))  # tips' sweep; the bar turns the knob's negative way
KNOB_PUSH_SPEED = 0.3  # m/s
KNOB_PUSH_WAYPOINTS = 4
KNOB_PUSH_TOLERANCE = 0.02  # m
GRASP_DEPTH = 0.015  # m past the handle's axis, so the pads close on it, not the tips
ARC_SPEED = 0.9  # m/s of the gripper round a hinge
MICRO_PITCH = np.radians(-30.0)  # the hand points down at the microwave's low handle
MICRO_YAW = np.radians(20.0)  # and turned toward it, as it lies left of the arm's base
MICRO_TURN = 0.0  # the round handle turns in the closed fingers: the hand keeps its heading
MICRO_IK_SEED = (-1.15, -1.58, 2.12, -1.65, 0.31, 1.59, 1.34)  # an arm configuration that reaches it
QUARTER = -np.pi / 2  # a quarter turn of the hand about its axis (joint 7 stays in range)
# The left door's handle is at the edge of reach and leaves it as the door opens, so the expert
# works in two moves: a finger hooked behind the handle's bar pulls the door ajar, then the closed
# fingers, brought round the door's free edge, push its inner face open (that face stays in reach).
LDOOR_YAW = np.radians(35.0)  # the hand turned toward the hinge: reaches both the bar and the inner face
LDOOR_HOOK_HEIGHT = -0.09  # m from the handle's site: low on the bar, where it is nearest the arm
LDOOR_HOOK_DEPTH = 0.04  # m from the gripper site to the bar's axis: the finger tips at the bar
LDOOR_PULL_TO = -0.65  # rad the hooked bar is pulled toward; it leaves reach near -0.6
LDOOR_RELEASE = -0.6  # rad: where the door is when the finger lets go
LDOOR_BACK_OFF = 0.08  # m the hand backs out along its axis, sliding the finger off the bar
# gripper points in the door's frame: m along the door from the hinge's axis (the free edge is at
# 0.377), m off that axis toward the cabinet (the door's inner face is at 0.015), m in height
LDOOR_ROUND_EDGE = (0.47, 0.04, -0.12)
LDOOR_PUSH_POINT = (0.36, 0.04, -0.12)
LDOOR_PUSH_TO = -1.3  # rad, past the goal (-1.25): the pushed door stops a little short


@dataclass(frozen=True)
class Waypoint:
    """A gripper target: position (world, m), yaw about the world z axis and roll about the
    gripper's own axis (rad, relative to the start pose), finger command, and how close counts."""

    position: np.ndarray
    yaw: float = 0.0
    roll: float = 0.0
    fingers: float = OPEN
    tolerance: float = 0.02
    min_steps: int = 1
    speed: float = MAX_SPEED
    hold_rotation: bool = True  # False: position only, the wrist turns as it likes (faster)
    joint_move: bool = False  # get there on a straight line in joint space (fastest, for free space)
    ik_seed: tuple[float, ...] | None = None  # arm posture to start the IK from (another branch)
    pitch: float = 0.0  # rad about the world x axis, after yaw


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _axis_angle(axis: np.ndarray, a: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def _rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation vector that takes ``current`` to ``target`` (world frame)."""
    r = target @ current.T
    angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))
    if angle < 1e-6:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def _arc(
    center: np.ndarray, start: np.ndarray, angles: np.ndarray, turn: float = 1.0, yaw: float = 0.0, **kw
) -> list[Waypoint]:
    """Waypoints that carry a handle at ``start`` round a vertical hinge at ``center``; the hand
    turns ``turn`` times the door's angle from ``yaw`` (a round bar may turn in the closed fingers)."""
    return [Waypoint(_about_hinge(center, start, a), yaw=float(yaw + turn * a), **kw) for a in angles]


def _about_hinge(center: np.ndarray, point: np.ndarray, angle: float) -> np.ndarray:
    """``point`` carried ``angle`` rad round a vertical hinge at ``center``."""
    return center + _rz(angle) @ (point - center)


class KitchenExpert:
    """Follows one task's script; ``act`` gives the next 9-d action."""

    def __init__(self, env: Kitchen, task: str, rng: np.random.Generator | None = None) -> None:
        import mujoco

        self._mujoco = mujoco
        self.env, self.task = env, task_by_name(task)
        m = env.model
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)
        self._dofs = env.robot_dofs[:7]
        self._home = env.joint_positions()[:7]
        self._start_rot = env.data.site_xmat[self._site].reshape(3, 3).copy()
        self._axis = self._start_rot[:, 2].copy()  # the gripper's pointing direction
        jitter = (rng or np.random.default_rng()).uniform(-0.01, 0.01, size=3)
        self.waypoints = SCRIPTS[task](env, jitter)
        self._index, self._steps_here = 0, 0
        self._kin = mujoco.MjData(m)
        self._kin.qpos[:] = env.data.qpos
        self._ref = self._home.copy()
        self._goal_q: np.ndarray | None = None
        self._sag = np.zeros(3)
        self._arrived = False

    @property
    def done(self) -> bool:
        return self._index >= len(self.waypoints)

    def act(self) -> np.ndarray:
        """The action that moves the position targets along the script's reference.

        The controller runs on a kinematic copy of the arm (the reference posture), not on the
        measured one: the servos lag their targets by a few hundredths of a radian, and closing
        the loop through that lag would make the gripper oscillate.
        """
        kin = self._kin
        wp = self.waypoints[min(self._index, len(self.waypoints) - 1)]
        pos, rot = self._gripper_pose(kin, self._ref)
        target_rot = (
            _rz(wp.yaw)
            @ _axis_angle(np.array([1.0, 0.0, 0.0]), wp.pitch)
            @ _axis_angle(self._axis, wp.roll)
            @ self._start_rot
        )
        measured = self.env.data.site_xpos[self._site]
        # The arm sags under gravity a few centimetres below its reference; aiming the reference
        # that much higher (a slow integral term) puts the real gripper on the waypoint.
        miss = wp.position - measured
        if np.linalg.norm(miss) < SAG_WINDOW:  # on the way there the miss is travel, not sag
            self._sag = np.clip(self._sag + SAG_RATE * miss, -MAX_SAG, MAX_SAG)
        dp = wp.position + self._sag - pos
        self._steps_here += 1
        if not self.done and np.linalg.norm(wp.position - measured) < wp.tolerance and self._steps_here >= wp.min_steps:
            self._index, self._steps_here, self._goal_q, self._arrived = self._index + 1, 0, None, False
        dt = self.env.control_period
        if wp.joint_move and self._goal_q is None and not self._arrived:
            self._goal_q = self._solve_ik(wp.position + self._sag, target_rot, wp.ik_seed)
        if self._goal_q is not None and np.abs(self._goal_q - self._ref).max() < 1e-3:
            if wp.ik_seed is not None:
                self._home = self._goal_q.copy()  # stay near the new arm configuration from here
            self._goal_q, self._arrived = None, True  # the rest of the way is Cartesian
        if self._goal_q is not None:
            dq = self._goal_q - self._ref
        else:
            v = _clip_norm(POSITION_GAIN * dp, wp.speed) * dt
            w = _clip_norm(ROTATION_GAIN * _rotation_error(rot, target_rot), MAX_TURN) * dt
            rows = slice(0, 6) if wp.hold_rotation else slice(0, 3)
            pinv, jac = self._pinv(kin, rows)
            null = (np.eye(7) - pinv @ jac) @ (NULL_GAIN * dt * (self._home - self._ref))
            dq = pinv @ np.concatenate([v, w])[rows] + null
        dq *= min(1.0, float(np.min(JOINT_SPEED * dt / np.maximum(np.abs(dq), 1e-9))))
        ref = self._ref + dq
        # A reference that runs far ahead of the arm (a contact, the torque limits) waits for it.
        measured_q = self.env.joint_positions()[:7]
        ref = np.clip(ref, measured_q - MAX_REF_LEAD, measured_q + MAX_REF_LEAD)
        self._ref = np.clip(ref, self.env.joint_low[:7], self.env.joint_high[:7])
        action = np.empty(9)
        action[:7] = np.clip((self._ref - self.env.position_target[:7]) / (VELOCITY_SCALE * dt), -1.0, 1.0)
        action[7:] = wp.fingers
        return action

    def _gripper_pose(self, kin, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gripper position and rotation of the arm at ``q``, on the kinematic copy ``kin``."""
        kin.qpos[self.env.robot_qpos[:7]] = q
        self._mujoco.mj_kinematics(self.env.model, kin)
        self._mujoco.mj_comPos(self.env.model, kin)
        return kin.site_xpos[self._site].copy(), kin.site_xmat[self._site].reshape(3, 3).copy()

    def _pinv(self, kin, rows: slice = slice(0, 6)) -> tuple[np.ndarray, np.ndarray]:
        """Damped pseudo-inverse of the gripper Jacobian (``rows``: 0:3 position, 3:6 rotation)."""
        m = self.env.model
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        self._mujoco.mj_jacSite(m, kin, jacp, jacr, self._site)
        jac = np.vstack([jacp, jacr])[rows, self._dofs]
        return jac.T @ np.linalg.inv(jac @ jac.T + DAMPING * np.eye(len(jac))), jac

    def _solve_ik(
        self,
        position: np.ndarray,
        rot: np.ndarray,
        seed: tuple[float, ...] | np.ndarray | None = None,
        iterations: int = 400,
    ) -> np.ndarray:
        """Joint positions that put the gripper at (``position``, ``rot``), from the reference."""
        kin = self._mujoco.MjData(self.env.model)
        kin.qpos[:] = self._kin.qpos
        q = self._ref.copy() if seed is None else np.array(seed, dtype=float)
        for _ in range(iterations):
            pos, current = self._gripper_pose(kin, q)
            err = np.concatenate([position - pos, _rotation_error(current, rot)])
            if np.linalg.norm(err) < 1e-4:
                break
            pinv, jac = self._pinv(kin)
            null = (np.eye(7) - pinv @ jac) @ (0.05 * (self._home - q))
            q = np.clip(q + pinv @ err + null, self.env.joint_low[:7], self.env.joint_high[:7])
        return q


#: reaching play (``reaching_postures``): m from the Panda's shoulder its gripper reaches, the
#: shoulder's height above the arm's base, and the most a posture's gripper may miss its target by
REACH = 0.85
SHOULDER_HEIGHT = 0.333
REACH_MISS = 0.02


def reaching_postures(env: Kitchen, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` postures (n × 9) of reaching play: the gripper at a random point within the arm's
    reach, in front of it and above its base, turned up to 70° in yaw, 45° in pitch and 90° about
    its own axis from the start pose, solved by the experts' IK on the robot's model (a target
    missed by more than ``REACH_MISS`` is drawn again); the fingers open at random. Leaves the
    env at its start pose."""
    import mujoco

    if n <= 0:
        return np.zeros((0, len(env.joint_names)))
    env.start_at(env.model.key_qpos[0][env.robot_qpos])
    expert = KitchenExpert(env, "light_on", rng)  # for its IK from the start pose
    base = env.data.xpos[mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, "panda0_link0")].copy()
    shoulder = base + [0.0, 0.0, SHOULDER_HEIGHT]
    out: list[np.ndarray] = []
    while len(out) < n:
        target = shoulder + rng.uniform(-1.0, 1.0, 3) * REACH
        if np.linalg.norm(target - shoulder) > REACH or target[1] < base[1] or target[2] < base[2]:
            continue
        pitch = _axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(45) * rng.uniform(-1, 1))
        rot = _rz(np.radians(70) * rng.uniform(-1, 1)) @ pitch @ expert._start_rot
        rot = _axis_angle(rot[:, 2], np.radians(90) * rng.uniform(-1, 1)) @ rot
        q = expert._solve_ik(target, rot, seed=expert._home + rng.normal(0.0, 0.1, 7), iterations=200)
        if np.linalg.norm(expert._gripper_pose(expert._kin, q)[0] - target) <= REACH_MISS:
            out.append(np.concatenate([q, rng.uniform(env.joint_low[7:], env.joint_high[7:])]))
    return np.stack(out)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = np.linalg.norm(v)
    return v * (limit / n) if n > limit else v


Script = Callable[[Kitchen, np.ndarray], list[Waypoint]]


def _joint_anchor(env: Kitchen, joint: str) -> np.ndarray:
    import mujoco

    return env.data.xanchor[mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, joint)].copy()


def _light_on(env: Kitchen, j: np.ndarray) -> list[Waypoint]:
    # The hand turned a quarter about its axis is narrow in x, so it fits between the switch and
    # the oven knobs to its right; then it sweeps left and flicks the switch on.
    s = env.site_position("light_site") + j
    return [
        Waypoint(s + [0.05, -0.10, 0.0], roll=QUARTER, fingers=CLOSED, tolerance=0.05, joint_move=True),
        Waypoint(s + [0.05, -0.015, 0.0], roll=QUARTER, fingers=CLOSED, tolerance=0.03),
        Waypoint(s + [-0.15, -0.015, 0.0], roll=QUARTER, fingers=CLOSED, tolerance=0.01, hold_rotation=False),
    ]


def _sdoor_open(env: Kitchen, j: np.ndarray) -> list[Waypoint]:
    s = env.site_position("slide_site") + j
    return [
        Waypoint(s + [-0.08, -0.06, 0.0], fingers=CLOSED, tolerance=0.04, joint_move=True),
        Waypoint(s + [-0.08, 0.0, 0.0], fingers=CLOSED),
        Waypoint(s + [0.42, 0.0, 0.0], fingers=CLOSED, tolerance=0.01, hold_rotation=False),
    ]


def _hinge(
    site: str,
    joint: str,
    sign: float,
    seed: tuple[float, ...] | None = None,
    pitch: float = 0.0,
    turn: float = 1.0,
    yaw: float = 0.0,
) -> Script:
    def script(env: Kitchen, j: np.ndarray) -> list[Waypoint]:
        # The grasp must be exact (no jitter); the bar sits GRASP_DEPTH deep between the fingers.
        s = env.site_position(site)
        c = _joint_anchor(env, joint)
        g = s + [0.0, GRASP_DEPTH, 0.0]
        return [
            Waypoint(s + [0.0, -0.12, 0.0] + j, yaw=yaw, tolerance=0.05, joint_move=True, ik_seed=seed, pitch=pitch),
            Waypoint(g, yaw=yaw, tolerance=0.015, pitch=pitch),
            Waypoint(g, yaw=yaw, fingers=CLOSED, min_steps=3, tolerance=0.03, pitch=pitch),
            *_arc(
                c,
                g,
                sign * np.linspace(0.2, 1.5, 8),
                turn,
                yaw,
                fingers=CLOSED,
                tolerance=0.05,
                speed=ARC_SPEED,
                pitch=pitch,
            ),
        ]

    return script


def _ldoor_open(env: Kitchen, j: np.ndarray) -> list[Waypoint]:
    s = env.site_position("hinge_site1")
    c = _joint_anchor(env, "left_hinge_cabinet")
    axis = _rz(LDOOR_YAW) @ np.array([0.0, 1.0, 0.0])
    bar = s + [0.0, 0.0, LDOOR_HOOK_HEIGHT]
    hook = bar - LDOOR_HOOK_DEPTH * axis

    def in_door_frame(point: tuple[float, float, float], angle: float) -> np.ndarray:
        return _about_hinge(c, c + np.array(point), angle)

    hold = dict(yaw=LDOOR_YAW, fingers=CLOSED)
    return [
        Waypoint(hook - 0.08 * axis + j, yaw=LDOOR_YAW, tolerance=0.04, joint_move=True),
        Waypoint(hook, yaw=LDOOR_YAW, tolerance=0.015),
        Waypoint(hook, min_steps=2, tolerance=0.03, **hold),
        # the bar turns about the finger: the hand keeps its heading (turn 0), as for the microwave
        *_arc(c, hook, np.linspace(-0.1, LDOOR_PULL_TO, 3), 0.0, LDOOR_YAW, fingers=CLOSED, tolerance=0.08, speed=0.9),
        Waypoint(_about_hinge(c, hook, LDOOR_PULL_TO), yaw=LDOOR_YAW, fingers=OPEN, tolerance=0.1),
        Waypoint(
            _about_hinge(c, bar, LDOOR_RELEASE) - (FINGER_REACH + LDOOR_BACK_OFF) * axis,
            yaw=LDOOR_YAW,
            fingers=OPEN,
            tolerance=0.04,
        ),
        Waypoint(in_door_frame(LDOOR_ROUND_EDGE, LDOOR_RELEASE), tolerance=0.05, **hold),
        *_arc(
            c,
            in_door_frame(LDOOR_PUSH_POINT, 0.0),
            np.linspace(LDOOR_RELEASE - 0.02, LDOOR_PUSH_TO, 3),
            0.0,
            LDOOR_YAW,
            fingers=CLOSED,
            tolerance=0.03,
            speed=1.0,
        ),
    ]


def _knob1_on(env: Kitchen, j: np.ndarray) -> list[Waypoint]:
    # The knob is a bar on a dial. A grasp slips and the wrist cannot roll far enough the
    # knob's way (joint 7's limit), so the closed finger tips push the bar's upper end round
    # the knob's axis like a lever. The hand comes in KNOB_YAW off the axis (pointing straight
    # at the knob, joint 6 would pass its limit), at the bar's mid depth, in front of the dial.
    s = env.site_position("knob1_site")
    axis = _rz(KNOB_YAW) @ np.array([0.0, 1.0, 0.0])

    def gripper_at(angle: float, depth: float) -> np.ndarray:
        # the gripper site that puts the finger tips at ``angle`` (rad, in the x-z plane) round
        # the knob's centre, ``depth`` m in front of the bar's mid depth
        tip = s + KNOB_PUSH_RADIUS * np.array([np.cos(angle), 0.0, np.sin(angle)]) - [0.0, depth, 0.0]
        return tip - FINGER_REACH * axis

    start, stop = KNOB_PUSH_ANGLES
    return [
        Waypoint(gripper_at(start, 0.08) + j, yaw=KNOB_YAW, fingers=CLOSED, tolerance=0.03, joint_move=True),
        Waypoint(gripper_at(start, 0.0), yaw=KNOB_YAW, fingers=CLOSED, tolerance=0.01),
        *[
            Waypoint(
                gripper_at(a, 0.0), yaw=KNOB_YAW, fingers=CLOSED, tolerance=KNOB_PUSH_TOLERANCE, speed=KNOB_PUSH_SPEED
            )
            for a in np.linspace(start, stop, KNOB_PUSH_WAYPOINTS + 1)[1:]
        ],
    ]


SCRIPTS: dict[str, Script] = {
    "light_on": _light_on,
    "sdoor_open": _sdoor_open,
    "ldoor_open": _ldoor_open,
    "rdoor_open": _hinge("hinge_site2", "right_hinge_cabinet", 1.0),
    # the microwave's handle is low and far left: the hand reaches it pointing down and turned
    # toward it, in another arm configuration (IK seeded there), one joint move from the start
    "micro_open": _hinge(
        "microhandle_site", "microwave", -1.0, seed=MICRO_IK_SEED, pitch=MICRO_PITCH, turn=MICRO_TURN, yaw=MICRO_YAW
    ),
    "knob1_on": _knob1_on,
}


def rollout_kitchen_expert(
    env: Kitchen, task: str, seed: int, render: Callable[[Kitchen], np.ndarray] | None = None, steps: int | None = None
) -> dict[str, np.ndarray | bool | list]:
    """One expert episode of ``steps`` control steps (default: the task's episode length): joint
    positions (steps+1 × 9), object positions, frames, the commands (steps × 9; never in a prior,
    which has no actions), success."""
    steps = task_by_name(task).episode_length if steps is None else steps
    env.reset(seed=seed)
    expert = KitchenExpert(env, task, np.random.default_rng(seed))
    qs, objs, frames, actions, solved = [env.joint_positions()], [env.object_positions()], [], [], 0
    if render:
        frames.append(render(env))
    for _ in range(steps):
        actions.append(expert.act())
        qs.append(env.step(actions[-1]))
        objs.append(env.object_positions())
        solved += env.task_solved(task)
        if render:
            frames.append(render(env))
    return {
        "joints": np.stack(qs),
        "objects": np.stack(objs),
        "frames": frames,
        "actions": np.stack(actions),
        "success": solved > EPISODE_SUCCESS_STEPS,
    }

"""Kitchen skills from pixels, evaluated: rollouts of each skill, which task each achieves.

Labels (the task names) are read here only. An episode achieves a task when the task's object
joint is within its tolerance of the goal on more than five steps (R3M's rule,
``envs.kitchen.EPISODE_SUCCESS_STEPS``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vgsd_ros.envs.kitchen import GRIPPER_SITE, TASKS, task_progress, tasks_achieved
from vgsd_ros.learning.camera_env import CameraEnv
from vgsd_ros.learning.learner import DDPGLearner
from vgsd_ros.learning.train import collect_episode


@dataclass
class Rollout:
    """One episode of a skill: what the camera showed and where the robot and the objects were."""

    skill: int
    frames: list[np.ndarray] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    objects: list[np.ndarray] = field(default_factory=list)
    reach: list[np.ndarray] = field(default_factory=list)  # per step: the gripper's distance to each task's site (m)

    def record(self, env: CameraEnv) -> None:
        self.frames.append(env.frame.copy())
        self.joints.append(env.joint_positions())
        self.objects.append(env.object_positions())
        kitchen = env.env
        gripper = kitchen.site_position(GRIPPER_SITE)
        self.reach.append(np.array([np.linalg.norm(kitchen.site_position(t.site) - gripper) for t in TASKS.values()]))


def rollout_kitchen_skills(
    agent: DDPGLearner, env: CameraEnv, episodes_per_skill: int, seed: int = 123
) -> list[Rollout]:
    """``episodes_per_skill`` noise-free episodes of each live skill, recorded step by step."""
    rng = np.random.default_rng(seed)
    rollouts = []
    for z in agent.eval_skills():
        for _ in range(episodes_per_skill):
            r = Rollout(z)
            collect_episode(env, agent, z, explore=False, rng=rng, observe=r.record)
            rollouts.append(r)
    return rollouts


def _per_task(rows: list) -> dict[str, float] | None:
    """The mean of per-task rows, by task name (None where there are no rows)."""
    return dict(zip(TASKS, np.round(np.mean(rows, 0), 3).tolist())) if rows else None


def kitchen_metrics(rollouts: list[Rollout]) -> dict:
    """Each skill's success rate at each task, and which tasks have a skill of their own: the
    skill that achieves the task most often (in at least half of its rollouts) and achieves no
    other task as often. Where no task is achieved yet, two measures of how near a skill came,
    mean over its rollouts: ``closest_m``, the gripper's closest approach to each task's site
    (``start_m``: its distance at the start), and ``progress``, how far each task's object moved towards its
    goal (``task_progress``)."""
    skills: dict[int, dict] = {}
    for r in rollouts:
        s = skills.setdefault(
            r.skill, {"episodes": 0, "successes": dict.fromkeys(TASKS, 0), "closest": [], "start": [], "progress": []}
        )
        s["episodes"] += 1
        for task in tasks_achieved(np.stack(r.objects)):
            s["successes"][task] += 1
        if r.reach:
            s["closest"].append(np.stack(r.reach).min(0))
            s["start"].append(r.reach[0])
        s["progress"].append(list(task_progress(np.stack(r.objects)).values()))
    rates = {z: {t: n / s["episodes"] for t, n in s["successes"].items()} for z, s in skills.items()}
    best = {}
    for task in TASKS:
        z = max(rates, key=lambda k: rates[k][task], default=None)
        if z is not None and rates[z][task] >= 0.5 and max(rates[z].values()) == rates[z][task]:
            best[task] = z
    owners = list(best.values())
    own = {task: z for task, z in best.items() if owners.count(z) == 1}
    return {
        "skills": [
            {
                "skill": z,
                "episodes": skills[z]["episodes"],
                "success_rate": rates[z],
                "closest_m": _per_task(skills[z]["closest"]),
                "start_m": _per_task(skills[z]["start"]),
                "progress": _per_task(skills[z]["progress"]),
            }
            for z in sorted(skills)
        ],
        # task → the one skill that achieves it in at least half its rollouts, and no other task as often
        "task_skill": own,
        "tasks_with_own_skill": len(own),
    }


def write_rollouts_bag(path: Path, rollouts: list[Rollout], env: CameraEnv) -> Path:
    """Each rollout after an ``episode`` marker ``skill:<i>``: at each step ``camera/image_raw``,
    ``joint_states`` and ``object_states``, as the prior bags are."""
    from msg_adapters import array_to_image, array_to_joint_state
    from vgsd_ros.data.bag_writer import BagWriter
    from vgsd_ros.data.episodes_bag import EPISODE_GAP_NS

    period_ns = int(round(env.control_period * 1e9))
    t = EPISODE_GAP_NS
    with BagWriter(path) as bag:
        ts = bag.types
        for r in rollouts:
            bag.write("/episode", ts.String(data=f"skill:{r.skill}"), t)
            for frame, q, obj in zip(r.frames, r.joints, r.objects):
                t += period_ns
                bag.write("/camera/image_raw", array_to_image(frame, ts, stamp_ns=t), t)
                bag.write("/joint_states", array_to_joint_state(env.joint_names, q, ts, stamp_ns=t), t)
                bag.write("/object_states", array_to_joint_state(env.object_joint_names, obj, ts, stamp_ns=t), t)
            t += EPISODE_GAP_NS
    return path

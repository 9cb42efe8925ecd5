"""How well can a kitchen run's actor imitate the prior's episodes alone, closed loop? Imitation
only (no critic, no environment steps in training): an upper reference for what the
demonstrations give phase 2 (``demo_fraction``), per way of labelling them and of coding the
robot's camera.

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_imitation.py RUN \
        [--labels controller inverse_dynamics] [--camera prior raw] [--steps 8000] [--episodes 5] \
        [--actor-inputs all joints] [--joint-noise 0.02] [--noise-correction 0.5] [--moved-share 1.0] \
        [--hold-grip] [--trace TASK] [--out FILE.json]

RUN is a pretrained kitchen run (``vgsd pretrain --config config/kitchen.yaml``; its actor is
trained afresh here). The prior's episodes become demonstrations as in phase 2
(``prior_demos.prior_demo_observations``), each under the skill q_enc gives its frames, their commands
from the arm's controller (``Env.commands_between``) or from an inverse dynamics model fitted on
80 episodes of the seed phase's held random commands; the actor regresses onto them for
``--steps`` batches of 256, then each live skill is rolled out noise-free (``vgsd eval``'s
metrics), the camera coded as the prior's frames were (``prior``: the run's ``frame_codec``) or
not at all (``raw``). ``--actor-inputs joints`` gives the actor the joint readings only (the
camera's features zeroed, in training and in the rollouts); ``--joint-noise S`` moves each
demonstration's arm joints by Gaussian noise of S rad in every batch and, with
``--noise-correction G``, moves its arm command by G times the controller's command back from the
moved joints to the recorded ones (G = 1: all of it), DART's corrective labels from the
controller's specification (the arm's velocity scale and control period); ``--moved-share P``
moves only that share of the rows, and ``--hold-grip`` gives a moved row the gripper command its
demonstration gave the step before (off the path an expert does not change its grip: the change
is imitated on the rows left on it). ``--trace TASK`` then
rolls out once the skill most of TASK's demonstrations are under and prints each step beside the
demonstration nearest it at that step: the two commands, the arm's offset from it (rad), the
fingers and TASK's object joint — where and how the imitation leaves the demonstrations (the task
names of the episode markers are read here, for this diagnosis only).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


class JointsOnly(torch.nn.Module):
    """An actor that reads the joint readings only: the camera's features zeroed before ``actor``."""

    def __init__(self, actor: torch.nn.Module, joints: int) -> None:
        super().__init__()
        self.actor, self.joints = actor, joints

    def forward(self, obs: torch.Tensor, skill: torch.Tensor) -> torch.Tensor:
        return self.actor(torch.cat([torch.zeros_like(obs[..., : -self.joints]), obs[..., -self.joints :]], -1), skill)


def trace_rollout(agent, env, task: str, demo_joints, demo_commands, demo_skills: list[int]) -> None:
    """One noise-free rollout of the skill most of ``task``'s demonstrations are under, printed
    step by step beside the demonstration nearest it at each step."""
    from vgsd_ros.envs.kitchen import OBJECT_JOINTS, task_by_name

    skill = max(set(demo_skills), key=demo_skills.count)
    column = OBJECT_JOINTS.index(task_by_name(task).joint)
    arm = slice(0, 7)
    print(f"trace: {task}, skill {skill} ({demo_skills.count(skill)} of its {len(demo_skills)} demonstrations)")
    obs = env.reset(seed=0)
    for t in range(min(env.episode_length, demo_commands.shape[1])):
        q = env.joint_positions()
        action = agent.act(obs, skill, False)
        k = int(np.argmin(np.linalg.norm(demo_joints[:, t, arm] - q[arm], axis=1)))
        print(
            f"{t:3d} command {np.round(action, 2)} | demonstration {k}: {np.round(demo_commands[k, t], 2)}"
            f" | offset {np.round(q[arm] - demo_joints[k, t, arm], 2)} | fingers {q[7]:.3f} {q[8]:.3f}"
            f" | {OBJECT_JOINTS[column]} {env.object_positions()[column]:.2f}"
        )
        obs = env.step(action)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--labels", nargs="+", default=["controller", "inverse_dynamics"])
    ap.add_argument("--camera", nargs="+", default=["prior", "raw"])
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--actor-inputs", nargs="+", default=["all"], choices=["all", "joints"])
    ap.add_argument("--joint-noise", type=float, default=0.0, help="rad of noise on the demonstrations' arm joints")
    ap.add_argument("--noise-correction", type=float, default=0.0, help="share of the noise the label corrects")
    ap.add_argument("--moved-share", type=float, default=1.0, help="with --joint-noise: the share of rows moved")
    ap.add_argument(
        "--hold-grip",
        action="store_true",
        help="with --joint-noise: a moved row's gripper command is the one its demonstration gave a step before",
    )
    ap.add_argument("--trace", default=None, help="a task whose skill's rollout to print step by step")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    from vgsd_ros.envs.kitchen import VELOCITY_SCALE, Kitchen
    from vgsd_ros.evaluation.kitchen_eval import kitchen_metrics, rollout_kitchen_skills
    from vgsd_ros.learning.agent import INVERSE_DYNAMICS_STEPS
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.nets import adam
    from vgsd_ros.learning.prior_demos import InverseDynamics, prior_demo_observations
    from vgsd_ros.learning.train import SEED_HOLD_MAX, held_uniform_actions
    from vgsd_ros.pipeline import observed_prior, prior_paths, run_env

    torch.set_num_threads(1)
    results = {}
    variants = [(lab, cam, inp) for lab in args.labels for cam in args.camera for inp in args.actor_inputs]
    for labels, camera, inputs in variants:
        torch.manual_seed(0)
        rng = np.random.default_rng(0)
        agent, meta = load_checkpoint(args.run)
        env = run_env(agent.cfg, args.run, meta)
        if camera == "raw":
            env.observer.projection = replace(env.observer.projection, frame_codec="")
        prior = observed_prior(agent.cfg, args.run, prior_paths(meta, None))
        demos = prior_demo_observations(prior, prior_paths(meta, None), env)
        joints = demos[..., -len(env.joint_names) :]
        if labels == "controller":
            commands = np.stack([env.commands_between(q) for q in joints])
        else:
            arm = Kitchen()
            seed_cmds = np.stack([held_uniform_actions(50, 9, SEED_HOLD_MAX, rng) for _ in range(80)])
            paths = []
            for a in seed_cmds:
                paths.append(np.stack([arm.reset(seed=int(rng.integers(2**31)))] + [arm.step(x) for x in a]))
            idm = InverseDynamics(9, 9)
            idm.fit(np.stack(paths), seed_cmds, INVERSE_DYNAMICS_STEPS, rng)
            commands = idm.commands(joints)
        skills = [agent.episode_skill_share(d[:, : agent.reward_dim])[0] for d in demos]
        raw = torch.as_tensor(demos[:, :-1].reshape(-1, demos.shape[-1]))
        x = agent.normalizer(raw)
        z = torch.as_tensor(np.repeat(skills, demos.shape[1] - 1))
        a = torch.as_tensor(commands.reshape(-1, commands.shape[-1]), dtype=torch.float32).clamp(-0.9, 0.9)
        if inputs == "joints":
            agent.ddpg.actor = JointsOnly(agent.actor, len(env.joint_names))
        actor = agent.actor
        n_arm = len(env.joint_names) - 2  # the arm's joints, before the two fingers
        arm_cols = slice(demos.shape[-1] - len(env.joint_names), demos.shape[-1] - 2)
        opt = adam(actor.parameters(), 3e-4)
        steps = demos.shape[1] - 1  # rows of one demonstration in x (its steps, in order)
        for _ in range(args.steps):
            i = torch.as_tensor(rng.integers(len(x), size=256))
            xi, ai = x[i], a[i]
            if args.joint_noise > 0:
                moved = raw[i].clone()
                shifted = torch.rand(len(i)) < args.moved_share  # the rows whose arm is moved off its path
                eps = args.joint_noise * torch.randn(len(i), n_arm) * shifted[:, None]
                moved[:, arm_cols] += eps
                xi, ai = agent.normalizer(moved), ai.clone()
                back = -eps / (VELOCITY_SCALE * env.control_period)  # the command undoing the move
                ai[:, :n_arm] = (ai[:, :n_arm] + args.noise_correction * back).clamp(-0.9, 0.9)
                if args.hold_grip:  # off the path the gripper keeps the command it had a step before
                    before = torch.where(i % steps > 0, i - 1, i)
                    ai[shifted, n_arm:] = a[before][shifted, n_arm:]
            loss = (actor(xi, z[i]) - ai).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        m = kitchen_metrics(rollout_kitchen_skills(agent, env, args.episodes))
        key = f"{labels}, camera {camera}, actor inputs {inputs}"
        results[key] = {
            "imitation_loss": round(loss.item(), 4),
            "task_skill": m["task_skill"],
            "success_rate": {s["skill"]: {t: r for t, r in s["success_rate"].items() if r > 0} for s in m["skills"]},
        }
        print(key, json.dumps(results[key]), flush=True)
        if args.trace:
            episodes = [k for k, label in enumerate(prior.labels) if label == args.trace]
            if not episodes:
                raise SystemExit(f"--trace: no episode of the prior is labelled {args.trace!r}")
            trace_rollout(agent, env, args.trace, joints[episodes], commands[episodes], [skills[k] for k in episodes])
        env.close()
    if args.out:
        Path(args.out).write_text(json.dumps({"run": args.run, "args": vars(args), "results": results}, indent=1))


if __name__ == "__main__":
    main()

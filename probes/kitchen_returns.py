"""Does a kitchen run's intrinsic reward, on the robot's own camera, rank each task's expert motion
above what the run's skills do, and above stopping short or standing still? How much of it is the
matching term (a function of the next state alone)? And how hard do the policy and the expert drive the joints?

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_returns.py RUN [--seeds 3] [--out FILE.json]

For each task, the scripted expert acts in the simulator (seeds 200…, never in the prior) while the
camera renders as in phase 2; the episode is read under the skill q_enc gives it, and its mean
intrinsic reward a step (``VGSDAgent.episode_rewards``, as training reads it) is compared with the
same skill's noise-free policy rollout, the expert's first half then holding still ("stops
short"), and standing still at the start. Where the expert earns clearly more than the policy, the
reward points the right way and the policy has not learnt to follow it; where it does not, the
reward is what is missing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--tasks", help="comma-separated task names (default: all)")
    ap.add_argument("--out")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from vgsd_ros.data.kitchen_experts import rollout_kitchen_expert
    from vgsd_ros.envs.kitchen import TASKS
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.train import collect_episode
    from vgsd_ros.pipeline import run_env

    agent, meta = load_checkpoint(args.run)
    env = run_env(agent.cfg, args.run, meta)  # CameraEnv: the kitchen through the run's camera and encoder
    kitchen = env.env

    def observe(frames: list[np.ndarray], joints: np.ndarray) -> np.ndarray:
        return np.concatenate([env.observer(np.stack(frames)).astype(np.float64), joints], 1)

    def match_term(obs: np.ndarray, z: int) -> float:
        """The reward's matching part alone (a function of the next state: Markov), per step."""
        x = agent.normalizer(torch.as_tensor(obs[1:], dtype=torch.float32))
        with torch.no_grad():
            return float(agent.intrinsic.match_term(torch.full((len(x),), z), agent.skills.encode(x)).mean())

    rows = {}
    for task in args.tasks.split(",") if args.tasks else TASKS:
        per = {
            "expert": [],
            "policy": [],
            "stops_short": [],
            "stands_still": [],
            "policy_mean_abs_action": [],
            "policy_saturated": [],
            "expert_mean_abs_action": [],
            "expert_match": [],
            "policy_match": [],
            "stands_still_match": [],
        }
        skills = []
        for seed in range(200, 200 + args.seeds):
            ep = rollout_kitchen_expert(kitchen, task, seed, render=lambda k: k.render(env.width, env.height))
            obs = observe(ep["frames"], ep["joints"])
            z, _ = agent.episode_skill_share(obs[:, : agent.reward_dim])
            skills.append(z)
            half = len(obs) // 2
            per["expert"].append(agent.episode_rewards(obs, z).mean())
            per["stops_short"].append(
                agent.episode_rewards(
                    np.concatenate([obs[:half], np.repeat(obs[half - 1 : half], len(obs) - half, 0)]), z
                ).mean()
            )
            per["stands_still"].append(agent.episode_rewards(np.repeat(obs[:1], len(obs), 0), z).mean())
            policy_obs, actions = collect_episode(env, agent, z, explore=False, rng=np.random.default_rng(seed))
            per["policy"].append(agent.episode_rewards(policy_obs, z).mean())
            per["expert_match"].append(match_term(obs, z))
            per["policy_match"].append(match_term(policy_obs, z))
            per["stands_still_match"].append(match_term(np.repeat(obs[:1], len(obs), 0), z))
            per["policy_mean_abs_action"].append(np.abs(actions).mean())
            per["policy_saturated"].append((np.abs(actions) > 0.95).mean())  # share of commands at the action bound
            per["expert_mean_abs_action"].append(np.abs(ep["actions"]).mean())
        rows[task] = {"skills": skills, **{k: round(float(np.mean(v)), 3) for k, v in per.items()}}
        print(task, rows[task], flush=True)
    if args.out:
        Path(args.out).write_text(
            json.dumps({"run": args.run, "env_steps": meta.get("env_steps"), "tasks": rows}, indent=1)
        )


if __name__ == "__main__":
    main()

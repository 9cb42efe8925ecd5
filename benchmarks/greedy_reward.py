"""Does a run's intrinsic reward, maximised one step at a time, reproduce the prior's modes?

    .venv/bin/python benchmarks/greedy_reward.py RUN BAG

For each skill, one episode from PointMass's start in which every step takes the snapped
command whose transition earns the highest intrinsic reward (each of the 25 commands is tried
from the current state in the simulator; the causal reading, with the episode's own past). The
rollouts are scored as `vgsd eval` scores a policy. This separates the reward from the policy
learning it: where this greedy controller reproduces every mode and the trained policy does
not, the reward is not what is missing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def greedy_rollout(agent, env, skill: int, seed: int = 0) -> np.ndarray:
    """(T+1) × 2 positions of one episode of one-step reward ascent under ``skill``."""
    from vgsd_ros.learning.lookahead import candidate_commands

    k = agent.cfg.reward_horizon
    commands = candidate_commands(agent.action_dim, env.action_levels).numpy().astype(np.float64)
    path = [env.reset(seed=seed)]
    for _ in range(env.episode_length):
        past = path[max(len(path) - k, 0)]  # x_{t+1−k} of the transition into x_{t+1}
        best, best_reward = None, -np.inf
        for a in commands:
            env.set_position(path[-1])
            x_next = env.step(a)
            reward = agent.reward_for(past, skill, x_next, x_next)
            if reward > best_reward:
                best, best_reward = x_next, reward
        path.append(best)
    return np.stack(path)


def main() -> int:
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.envs import make_env
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.learning.checkpoint import load_checkpoint

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("bag", help="the prior bag with mode labels")
    args = ap.parse_args()
    agent, _ = load_checkpoint(args.run)
    if agent.cfg.env != "pointmass" or agent.cfg.reward_timing != "causal":
        raise SystemExit(f"{args.run}: this check needs a PointMass run with the causal reward reading")
    env = make_env("pointmass")
    paths = {z: [greedy_rollout(agent, env, z)] for z in agent.eval_skills()}
    prior = read_prior(args.bag)
    metrics = evaluate_skills(paths, mode_mean_paths(prior.episodes, prior.labels))
    reached = sum(bool(m["skills"]) for m in metrics["modes"].values())
    print(f"greedy one-step reward ascent: {reached}/{len(metrics['modes'])} modes, consistency {metrics['consistency']:.2f}")
    for s in metrics["skills"]:
        print(f"  skill {s['skill']}: {s['mode'] or 'no mode'}, ends at {s['end']}, path distance {s['path_distance']:.3f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

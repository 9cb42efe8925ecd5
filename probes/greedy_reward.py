"""Does a run's intrinsic reward, maximised one step at a time, reproduce the prior's modes?

    .venv/bin/python probes/greedy_reward.py RUN BAG [--plan]

For each skill, one episode from PointMass's start in which every step takes the snapped
command whose transition earns the highest intrinsic reward (each of the 25 commands is tried
from the current state in the simulator; the causal reading, with the episode's own past). The
rollouts are scored as `vgsd eval` scores a policy. This separates the reward from the policy
learning it: where this greedy controller reproduces every mode and the trained policy does
not, the reward is not what is missing.

With ``--plan`` each step takes the first command of the best plan over the run's
``Planner.steps``, as ``Planner.plan_batch`` plans, but with the simulator as the model: every
command held, or held until one of the run's ``Planner.switch_steps`` and then every other held,
scored by the reward summed over the horizon.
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


def planned_rollout(agent, env, skill: int, seed: int = 0) -> np.ndarray:
    """(T+1) × 2 positions of one episode that plans over the run's horizon and switch
    steps (as ``Planner.plan_batch``, with every pair of commands), through the simulator."""
    import torch

    from vgsd_ros.learning.lookahead import candidate_commands

    k, H = agent.cfg.reward_horizon, agent.planner.steps
    commands = candidate_commands(agent.action_dim, env.action_levels).numpy().astype(np.float64)

    def hold(x, a, steps):
        env.set_position(x)
        return [env.step(a) for _ in range(steps)]

    path = [env.reset(seed=seed)]
    for _ in range(env.episode_length):
        plans, firsts = [], []
        for a in commands:
            held = hold(path[-1], a, H)
            turned = [held[:switch] + hold(held[switch - 1], b, H - switch) for switch in agent.planner.switch_steps for b in commands]
            plans += [held] + turned
            firsts += [held[0]] * (1 + len(turned))
        states = np.concatenate([np.repeat(np.asarray(path)[None], len(plans), 0), np.asarray(plans)], 1)
        now = np.arange(len(path), len(path) + H)
        with torch.no_grad():
            n = lambda a: agent.normalizer(torch.as_tensor(a, dtype=torch.float32))  # noqa: E731
            x_next, past = n(states[:, now]), n(states[:, np.maximum(now - k, 0)])
            reward = agent.compute_intr_reward(past, torch.full(x_next.shape[:2], skill), x_next, x_next).sum(1)
        path.append(firsts[int(reward.argmax())])
    return np.stack(path)


def main() -> int:
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.envs import make_env
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.learning.checkpoint import load_checkpoint

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("bag", help="the prior bag with mode labels")
    ap.add_argument("--plan", action="store_true", help="plan over the run's horizon instead of one step")
    args = ap.parse_args()
    agent, _ = load_checkpoint(args.run)
    if agent.cfg.env != "pointmass" or agent.cfg.reward_timing != "causal":
        raise SystemExit(f"{args.run}: this check needs a PointMass run with the causal reward reading")
    env = make_env("pointmass")
    rollout = planned_rollout if args.plan else greedy_rollout
    paths = {z: [rollout(agent, env, z)] for z in agent.eval_skills()}
    prior = read_prior(args.bag)
    metrics = evaluate_skills(paths, mode_mean_paths(prior.episodes, prior.labels))
    reached = sum(bool(m["skills"]) for m in metrics["modes"].values())
    how = f"planned over {agent.planner.steps} steps" if args.plan else "one-step"
    print(f"greedy {how} reward ascent: {reached}/{len(metrics['modes'])} modes, consistency {metrics['consistency']:.2f}")
    for s in metrics["skills"]:
        print(f"  skill {s['skill']}: {s['mode'] or 'no mode'}, ends at {s['end']}, path distance {s['path_distance']:.3f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

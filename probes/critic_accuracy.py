"""Does a run's phase-2 critic know what its own policy earns?

    .venv/bin/python probes/critic_accuracy.py RUN [--every 5]

For each skill, one noise-free rollout (as ``vgsd eval`` draws them); along it, the critic's
min(Q1, Q2) of the policy's own action against the discounted return the policy actually
collects from there (the run's intrinsic reward and gamma; past the episode's end the last
step's reward is taken to go on forever, as the critic's bootstrap assumes at the time limit).
A critic that has converged tracks the return; one that lags or is biased shows here before it
shows as a skill that stops short or runs on.

    .venv/bin/python probes/critic_accuracy.py RUN --evaluate 6000 [--set KEY=VALUE ...]

then trains the critic alone for that many updates (actor and reward frozen, on 200 fresh
exploring episodes of the run's policy) and prints the error every 1000: how fast the critic,
with the given phase-2 settings, catches up with a policy that holds still.

    .venv/bin/python probes/critic_accuracy.py RUN --actions-at 0.3

also compares, at the first step 0.3 m out, the critic's value of stopping, of the policy's
action and of moving straight outward with the return each actually leads to (PointMass).

    .venv/bin/python probes/critic_accuracy.py RUN --commands-at-step 40

the same for every command PointMass executes (its snapped levels), at step 40 of each rollout:
the one the critic ranks first against the one that earns most. With ``--evaluate`` both
comparisons read the retrained critic: whether more updates on the policy's own data fix them.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = r_t + γ G_{t+1}, with the last reward repeated forever after the end."""
    out = np.empty(len(rewards))
    g = rewards[-1] / (1.0 - gamma)
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


@torch.no_grad()
def critic_values(agent, obs: np.ndarray, skill: int, actions: torch.Tensor | None = None) -> np.ndarray:
    """min(Q1, Q2)(window_t, z, a_t) for t = 0..T−1 of one episode (``obs``: T+1 raw states),
    the window being the last ``history`` states, clipped at the start as in training;
    a_t is π(x_t) unless ``actions`` (T × A) are given."""
    inputs = agent.episode_inputs(obs)
    z = torch.full((len(obs) - 1,), skill)
    q1, q2 = agent.critic_values(inputs, z, agent.actor(inputs, z) if actions is None else actions)
    return torch.min(q1, q2).numpy()


def action_value(agent, env, obs: np.ndarray, skill: int, t0: int, a: np.ndarray) -> tuple[float, float]:
    """The critic's min(Q1, Q2) of action ``a`` at step ``t0`` of rollout ``obs``, and the
    discounted return of taking it there and then following the policy (PointMass)."""
    T = len(obs) - 1
    actions = torch.zeros(T, agent.action_dim)
    actions[t0] = torch.as_tensor(a, dtype=torch.float32)
    q = critic_values(agent, obs, skill, actions)[t0]
    env.set_position(obs[t0])
    path, x = list(obs[: t0 + 1]), env.step(a)
    for _ in range(t0 + 1, T):
        path.append(x)
        x = env.step(agent.act(np.stack(path[-agent.act_history :]), skill))
    path.append(x)
    return float(q), float(discounted_returns(agent.episode_rewards(np.stack(path), skill), agent.cfg.gamma)[t0])


def action_values(agent, env, obs: np.ndarray, skill: int, radius: float) -> tuple[int, dict[str, tuple[float, float]]]:
    """At the first step ``radius`` m from the start (PointMass): for stopping, the policy's own
    action, and half and full speed straight outward, the critic's value and the discounted
    return of that action followed by the policy. Returns the step and name → (Q, return)."""
    T = len(obs) - 1
    far = np.linalg.norm(obs[:T] - obs[0], axis=-1) >= radius
    t0 = int(np.argmax(far)) if far.any() else T - 1
    out = (obs[t0] - obs[0]) / max(np.abs(obs[t0] - obs[0]).max(), 1e-9)
    candidates = {
        "stop": np.zeros_like(out),
        "policy": agent.act(obs[max(t0 + 1 - agent.act_history, 0) : t0 + 1], skill),
        "half out": 0.5 * out,
        "full out": out,
    }
    return t0, {name: action_value(agent, env, obs, skill, t0, a) for name, a in candidates.items()}


def command_values(agent, env, obs: np.ndarray, skill: int, t0: int) -> dict[tuple[float, ...], tuple[float, float]]:
    """(Q, return) at step ``t0`` for every command PointMass can execute (its snapped levels)."""
    levels = [float(v) for v in np.linspace(-1.0, 1.0, env.action_levels)]
    return {
        a: action_value(agent, env, obs, skill, t0, np.array(a))
        for a in itertools.product(*[levels] * agent.action_dim)
    }


def rollout_errors(agent, paths: dict[int, list[np.ndarray]]) -> np.ndarray:
    """Q − return at every step of the first rollout of each skill in ``paths``."""
    return np.concatenate(
        [
            critic_values(agent, obs[0], z) - discounted_returns(agent.episode_rewards(obs[0], z), agent.cfg.gamma)
            for z, obs in paths.items()
        ]
    )


def evaluate_policy(agent, env, paths: dict[int, list[np.ndarray]], updates: int, episodes: int = 200) -> None:
    """Critic updates only (``agent.update`` leaves the value model, so the reward, alone), on
    ``episodes`` exploring episodes of the frozen actor; the error every 1000 updates."""
    from vgsd_ros.data.replay import EpisodeReplay
    from vgsd_ros.learning.train import collect_episode

    agent.set_actor_learning(False)  # the critic alone learns
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    replay = EpisodeReplay(episodes * env.episode_length, env.episode_length, agent.obs_dim, agent.action_dim)
    for _ in range(episodes):
        z = agent.init_meta(rng)
        replay.add_episode(*collect_episode(env, agent, z, explore=True, rng=rng), z)
    for u in range(1, updates + 1):
        m = agent.update(replay, rng)
        if u % 1000 == 0 or u == updates:
            err = rollout_errors(agent, paths)
            print(
                f"{u:6d} updates: Q − return mean {err.mean():+.1f}, mean |·| {np.abs(err).mean():.1f}, critic "
                f"loss {m['critic_loss']:.2f}",
                flush=True,
            )


def main() -> int:
    from vgsd_ros.cli import parse_overrides
    from vgsd_ros.envs import make_env
    from vgsd_ros.evaluation.rollouts import rollout_skills
    from vgsd_ros.learning.checkpoint import load_checkpoint

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--every", type=int, default=5, help="print every this many steps")
    ap.add_argument("--evaluate", type=int, default=0, metavar="N", help="then N critic-only updates (see above)")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="phase-2 setting for --evaluate")
    ap.add_argument(
        "--actions-at", type=float, default=0.0, metavar="R", help="also compare actions R m out (see action_values)"
    )
    ap.add_argument(
        "--commands-at-step",
        type=int,
        default=-1,
        metavar="T",
        help="also compare every snapped command at step T (see command_values)",
    )
    args = ap.parse_args()
    agent, _ = load_checkpoint(args.run, parse_overrides(args.set))
    env = make_env(agent.cfg.env)
    paths, _ = rollout_skills(agent, env, 1)
    errors = []
    for z, (obs,) in paths.items():
        q = critic_values(agent, obs, z)
        g = discounted_returns(agent.episode_rewards(obs, z), agent.cfg.gamma)
        errors.append(q - g)
        print(f"skill {z}: Q      " + " ".join(f"{v:6.1f}" for v in q[:: args.every]))
        print(f"skill {z}: return " + " ".join(f"{v:6.1f}" for v in g[:: args.every]))
    err = np.concatenate(errors)
    print(f"Q − return over all steps: mean {err.mean():+.1f}, mean |·| {np.abs(err).mean():.1f}")
    if args.evaluate:
        evaluate_policy(agent, env, paths, args.evaluate)
    if args.actions_at:
        for z, (obs,) in paths.items():
            t0, values = action_values(agent, env, obs, z, args.actions_at)
            print(
                f"skill {z} at step {t0}, {np.round(obs[t0], 2)}: "
                + " | ".join(f"{k} Q {q:+.1f} return {g:+.1f}" for k, (q, g) in values.items())
            )
    if args.commands_at_step >= 0:
        for z, (obs,) in paths.items():
            t0 = args.commands_at_step
            values = command_values(agent, env, obs, z, t0)
            stop = values[(0.0,) * agent.action_dim]
            by_q, by_g = max(values, key=lambda a: values[a][0]), max(values, key=lambda a: values[a][1])
            print(
                f"skill {z} at step {t0}, {np.round(obs[t0], 2)}: stop Q {stop[0]:+.1f} return {stop[1]:+.1f} | "
                f"best by Q {by_q} Q {values[by_q][0]:+.1f} return {values[by_q][1]:+.1f} | "
                f"best by return {by_g} Q {values[by_g][0]:+.1f} return {values[by_g][1]:+.1f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

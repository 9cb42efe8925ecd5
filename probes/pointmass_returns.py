"""Does a run's intrinsic reward prefer each prior mode's path over the ways a skill can fail?

    .venv/bin/python probes/pointmass_returns.py RUN BAG

For each labelled mode of BAG, the skill q_enc reads at the mode's end, and the discounted
intrinsic return (the run's gamma and reward reading) of: the mode's mean path; staying at the
start; a small move (0.08 m) and a stop; the path at half speed; stopping at 30 %, 60 % or 80 % of its length;
running on past its end into the wall, faster (the path at 1.6 times its speed) or as a skill
that overshoots does it (the path, then on in its direction at full or half its speed); for a
mode that turns, going straight on instead (bifurcate: between the two branches). A reward
a policy can learn from ranks the path first. Then the reward of one step of staying put half
way, at the path's end, and at the wall beyond it: where a skill that stops or runs on rests.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _stop_at(path: np.ndarray, distance: float) -> np.ndarray:
    """``path`` cut off ``distance`` m from its start (it stays there)."""
    d = path - path[0]
    r = np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    return path[0] + d * np.minimum(1.0, distance / r)


def _run_on(path: np.ndarray, speed: float) -> np.ndarray:
    """``path`` until it stops moving, then on in its last direction at ``speed`` times its
    mean speed so far, until the walls (|x|, |y| = 1) stop it: a skill that overshoots its mode."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=-1)
    moving = np.flatnonzero(steps > 1e-3)
    if len(moving) == 0:
        return path.copy()
    end = int(moving[-1]) + 1
    direction = (path[end] - path[0]) / max(np.linalg.norm(path[end] - path[0]), 1e-9)
    step = speed * float(steps[:end].mean())
    out = path.copy()
    for t in range(end + 1, len(path)):
        out[t] = np.clip(out[t - 1] + step * direction, -1.0, 1.0)
    return out


def _straight_on(path: np.ndarray, lead: float = 0.2) -> np.ndarray:
    """``path``'s speed along the direction of its first ``lead`` m, never turning: where a skill
    ends that keeps a bifurcating mode's trunk direction instead of taking its branch."""
    d = np.linalg.norm(path - path[0], axis=-1)
    i = int(np.argmax(d >= min(lead, d.max())))
    direction = (path[i] - path[0]) / max(d[i], 1e-9)
    travelled = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=-1))]
    return np.clip(path[0] + travelled[:, None] * direction, -1.0, 1.0)


def staying_points(path: np.ndarray) -> dict[str, np.ndarray]:
    """Where a skill may come to rest: half way, at the path's end, and at the wall the line from
    its start through its end runs into (a skill that runs on stays there)."""
    d = path[-1] - path[0]
    wall = np.clip(path[0] + d * (1.0 - np.abs(path[0]).max()) / max(np.abs(d).max(), 1e-9), -1.0, 1.0)
    return {"half way": path[0] + 0.5 * d, "at the end": path[-1], "at the wall beyond": wall}


def alternatives(path: np.ndarray) -> dict[str, np.ndarray]:
    length = float(np.linalg.norm(path[-1] - path[0]))
    out = {
        "mode path": path,
        "stay at start": np.repeat(path[:1], len(path), 0),
        "move 0.08 m, stop": _stop_at(path, 0.08),
        "half speed": path[0] + (path - path[0]) * 0.5,
        "stop at 30 %": _stop_at(path, 0.3 * length),
        "stop at 60 %": _stop_at(path, 0.6 * length),
        "stop at 80 %": _stop_at(path, 0.8 * length),
        "overshoot to wall": np.clip(path[0] + (path - path[0]) * 1.6, -1.0, 1.0),
        "run on past the end": _run_on(path, 1.0),
        "run on at half speed": _run_on(path, 0.5),
    }
    straight = _straight_on(path)
    if np.linalg.norm(straight[-1] - path[-1]) > 0.05:  # the mode turns (bifurcate's branches)
        out["straight on, no turn"] = straight
    return out


def main() -> int:
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.envs.pointmass import EPISODE_LENGTH
    from vgsd_ros.evaluation.metrics import mode_mean_paths
    from vgsd_ros.learning.checkpoint import load_checkpoint

    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    agent, _ = load_checkpoint(sys.argv[1])
    prior = read_prior(sys.argv[2])
    T = EPISODE_LENGTH
    discount = agent.cfg.gamma ** np.arange(T)
    for name, path in mode_mean_paths(prior.episodes, prior.labels).items():
        path = path[: T + 1]
        z = agent.skill_estimate(path[-1])
        returns = {k: float((agent.episode_rewards(p, z) * discount).sum()) for k, p in alternatives(path).items()}
        print(f"{name:22s} skill {z}: " + " | ".join(f"{k} {v:+.1f}" for k, v in returns.items()))
        staying = {k: agent.reward_for(x, z, x, x) for k, x in staying_points(path).items()}
        print(f"{'':22s} a step of staying: " + " | ".join(f"{k} {v:+.2f}" for k, v in staying.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())

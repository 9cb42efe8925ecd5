"""PointMass priors of shapes the defaults were never tuned on, recorded as bags.

    .venv/bin/python probes/unseen_priors.py OUT_DIR [--episodes 64] [--seed 0]

Writes OUT_DIR/<shape> for each shape below (the scripted experts of `vgsd prior pointmass`,
±3° jitter, the same speed), to train on with the defaults:

    vgsd pretrain --prior OUT_DIR/<shape> --out R && vgsd train --run R && vgsd eval --run R --out R/eval

- ``three_stops``: reaches of 0.3, 0.6 and 0.9 m along 30°, and one of 0.6 m along 210° — three
  modes that share their path and differ only in where they stop;
- ``out_and_stay``: along 45° out 0.6 m and back, or out 0.6 m and stay; along 225° the same —
  pairs that differ only in time (evaluation scores the returning ones step by step);
- ``corners``: an L (0.5 m along 90°, then 0.5 m along 0°), its mirror (90°, then 180°), and a
  straight reach to the L's corner — paths that share a start and part at a corner;
- ``rays_120``: three straight reaches of 0.85 m along 90°, 210° and 330°, by a free mover (not
  the robot: ``vgsd prior --mover free``) — two off the 45° grid, at a speed PointMass's snapped
  commands cannot give;
- ``loops``: one circle of 0.3 m across, from the start and back, run counter-clockwise and
  clockwise, beside a reach of 0.5 m along 180°, by a free mover — two modes that visit the same
  states in opposite orders.

Random layouts of the same kinds come from ``vgsd prior pointmass --dist rays|arcs|returns
--mover free --seed N``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def unit(deg: float) -> np.ndarray:
    r = np.radians(deg)
    return np.array([np.cos(r), np.sin(r)])


FREE_MOVER = {"rays_120", "loops"}  # shapes a free mover glides along; the others the robot itself moves


def shapes():
    from vgsd_ros.data.pointmass_experts import Mode

    return {
        "three_stops": [Mode(f"stop_{r}", r * unit(30)[None]) for r in (0.3, 0.6, 0.9)]
        + [Mode("stop_210", 0.6 * unit(210)[None])],
        "out_and_stay": [
            m
            for a in (45, 225)
            for m in (Mode(f"back_{a}", np.stack([0.6 * unit(a), np.zeros(2)])), Mode(f"stay_{a}", 0.6 * unit(a)[None]))
        ],
        "rays_120": [Mode(f"reach_{a}", 0.85 * unit(a)[None]) for a in (90, 210, 330)],
        "loops": [
            Mode(f"loop_{name}", np.stack([0.15 * (unit(sign * a - 180) + unit(0)) for a in range(20, 361, 20)]))
            for name, sign in (("ccw", 1), ("cw", -1))
        ]
        + [Mode("reach_180", 0.5 * unit(180)[None])],
        "corners": [
            Mode("corner_right", np.stack([0.5 * unit(90), 0.5 * unit(90) + 0.5 * unit(0)])),
            Mode("corner_left", np.stack([0.5 * unit(90), 0.5 * unit(90) + 0.5 * unit(180)])),
            Mode("corner_only", 0.5 * unit(90)[None]),
        ],
    }


def main() -> int:
    from vgsd_ros.data.episodes_bag import write_state_episodes
    from vgsd_ros.data.pointmass_experts import glide_path, rollout_expert
    from vgsd_ros.envs.pointmass import PointMass

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name, ms in shapes().items():
        env, rng = PointMass(seed=args.seed), np.random.default_rng(args.seed)
        paths, labels = [], []
        for i in range(args.episodes):
            if name in FREE_MOVER:
                paths.append(glide_path(ms[i % len(ms)], rng, env.episode_length, env.control_period))
            else:
                paths.append(rollout_expert(env, ms[i % len(ms)], rng))
            labels.append(ms[i % len(ms)].label)
        bag = write_state_episodes(
            Path(args.out) / name, paths, labels, PointMass.joint_names, PointMass.control_period
        )
        print(f"{bag}: {len(ms)} modes, {args.episodes} episodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())

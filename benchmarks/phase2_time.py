"""How long one Table 1 cell's phase 2 takes, and how its cost moves over training.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/phase2_time.py METHOD DIST [--seed S] [--every N]

Runs ``train_skills`` for the cell's method (a baseline, or VGSD after its phase 1) with the
table's budget and prints wall and CPU seconds per ``--every`` environment steps and in all. Two
copies side by side (from two checkouts, say) compare code under the same load; the same cell's
time has varied up to 2x with the host's load (docs/results.md, time).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", help="vgsd or a baseline: gcrl, discern, gaifo, diayn")
    ap.add_argument("dist", help="a shipped PointMass prior: cardinal, diagonal, bifurcate, detour")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--every", type=int, default=3000, help="environment steps per printed line")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.envs import make_env
    from vgsd_ros.evaluation.table1 import prior_bag
    from vgsd_ros.learning.baselines import make_baseline
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.learning.pretrain import pretrain
    from vgsd_ros.learning.train import train_skills
    from vgsd_ros.paths import default_config_path

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS") or 1))
    cfg = load_config(default_config_path(), {"seed": args.seed})
    prior = read_prior(prior_bag(args.dist), topic=cfg.observation_topic)
    index = EpisodeIndex(prior.episodes)
    env = make_env(cfg.env)
    t0, c0 = time.perf_counter(), time.process_time()
    if args.method == "vgsd":
        learner = pretrain(cfg, prior.episodes, env.action_spec.dim)
        print(f"phase 1: wall {time.perf_counter() - t0:.1f} s, cpu {time.process_time() - c0:.1f} s", flush=True)
    else:
        learner = make_baseline(args.method, cfg, index, env.action_spec.dim)
    t1, c1 = time.perf_counter(), time.process_time()
    done, last = 0, [t1, c1]

    def progress(n: int) -> None:
        nonlocal done
        before, done = done, done + n
        if done // args.every > before // args.every:
            t, c = time.perf_counter(), time.process_time()
            print(f"steps {done:6d}: wall {t - last[0]:6.1f} s, cpu {c - last[1]:6.1f} s", flush=True)
            last[:] = [t, c]

    train_skills(learner, env, index, cfg.train_steps, progress=progress)
    print(
        f"phase 2 ({args.method} {args.dist} seed {args.seed}, {cfg.train_steps} steps): "
        f"wall {time.perf_counter() - t1:.1f} s, cpu {time.process_time() - c1:.1f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""How often each seed-phase scheme's episodes find finetune-bench's tasks, before any learning.

    OMP_NUM_THREADS=1 python probes/finetune_exploration.py CACHE --method vgsd --seed 0 [--episodes 200]

From ``method``'s skills (trained or taken from CACHE as ``probes/finetune_variants.py`` does),
runs ``--episodes`` episodes of each seed-phase scheme (``finetune.exploration_episode``: held
random commands, one skill an episode, a path of skills, the skill finetuning would pick then
held random commands) and prints, per task, the fraction of episodes that earn any task reward
and the fraction that succeed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    from vgsd_ros.evaluation.finetune_bench import FULL, QUICK, TASKS, trained_skills
    from vgsd_ros.learning.finetune import best_skill, exploration_episode, parse_task

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache", type=Path)
    ap.add_argument("--method", default="vgsd")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--schemes", default="random,skills,skill_paths,springboard")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the bench's QUICK budget: a few hundred steps, to check the probe runs (its figures mean nothing)",
    )
    args = ap.parse_args(argv)

    learner, env, _ = trained_skills(args.method, args.seed, QUICK if args.quick else FULL, args.cache, 1)
    learner.set_exploration(learner.cfg.stddev)  # the noise phase 3's seed phase acts with (finetune_keep: actor)
    for name, spec in TASKS.items():
        task = parse_task(spec)
        chosen = best_skill(learner, env, task, args.seed)  # the one finetune picks: springboard's
        row = {"method": args.method, "seed": args.seed, "task": name, "skill": chosen}
        for scheme in args.schemes.split(","):
            rng = np.random.default_rng(args.seed)
            torch.manual_seed(args.seed)
            skills = [chosen] if scheme == "springboard" else learner.eval_skills()
            paths = [
                torch.as_tensor(exploration_episode(learner, env, scheme, skills, rng)[0]) for _ in range(args.episodes)
            ]
            rewarded = np.mean([bool((task.reward(p[1:]) > 0).any()) for p in paths])
            succeeded = np.mean([task.success(p.numpy()) for p in paths])
            row[scheme] = {"rewarded": round(float(rewarded), 3), "success": round(float(succeeded), 3)}
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

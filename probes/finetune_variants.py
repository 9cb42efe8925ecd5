"""Phase-3 settings tried on finetune-bench's tasks from skills trained once.

    OMP_NUM_THREADS=1 python probes/finetune_variants.py CACHE --method vgsd --seed 0 \
        [--set finetune_seed=skill_paths ...] [--tasks between,off] [--steps 10000]

Trains ``method``'s skills on finetune-bench's prior with the bench's budget (the learner is
saved under CACHE and reused by later calls, and by ``vgsd finetune-bench --out OUT`` where CACHE
is OUT/finetune/skills), then finetunes a copy on each task with the bench's
settings plus ``--set`` and prints one JSON line per task: steps to success (from finetuning's
first step; the skill choice's trial steps beside them), the skill or code, and the curve.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vgsd_ros.cli import parse_overrides
    from vgsd_ros.evaluation.comparison import prior_bag, trained_learner
    from vgsd_ros.evaluation.finetune_bench import FULL, PRIOR, QUICK, TASKS, trained_skills
    from vgsd_ros.learning.finetune import finetune, parse_task

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache", type=Path)
    ap.add_argument("--method", default="vgsd")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--steps", type=int, default=FULL.steps)
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE, a phase-3 setting")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the bench's QUICK budget: a few hundred steps, to check the probe runs (its figures mean nothing)",
    )
    args = ap.parse_args(argv)
    overrides = parse_overrides(args.set)
    budget = QUICK if args.quick else replace(FULL, steps=args.steps)
    if args.method != "scratch":
        trained, env, _ = trained_skills(args.method, args.seed, budget, args.cache, 1)
    for name in args.tasks.split(","):
        task = parse_task(TASKS[name])
        if args.method == "scratch":  # a fresh policy for each task, as the bench gives it
            learner, env, _ = trained_learner("scratch", args.seed, budget.overrides(), prior_bag(PRIOR), 1)
        else:
            learner = copy.deepcopy(trained)
        learner.cfg = learner.cfg.updated({**budget.overrides(), **overrides, "seed": args.seed})
        skill = learner.add_goal(np.asarray(task.target)) if args.method == "gcrl" else None
        t1 = time.perf_counter()
        out = finetune(
            learner,
            env,
            task,
            budget.steps,
            pretrained=args.method != "scratch",
            eval_every=budget.eval_every,
            eval_episodes=budget.eval_episodes,
            seed=args.seed,
            skill=skill,
        )
        print(
            json.dumps(
                {
                    "method": args.method,
                    "seed": args.seed,
                    "task": name,
                    "set": overrides,
                    "steps_to_success": out["steps_to_success"],
                    "selection_steps": out["selection_steps"],
                    "skill": out["skill"],
                    "code": out["code"],
                    "curve": [round(r, 1) for _, r in out["curve"]],
                    "seconds": round(time.perf_counter() - t1),
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

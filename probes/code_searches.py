"""Seed-phase code searches on finetune-bench's end-state tasks, alone: no finetuning.

    OMP_NUM_THREADS=1 python probes/code_searches.py CACHE [--design grid|compass|model] [--step 0.25]
    OMP_NUM_THREADS=1 python probes/code_searches.py CACHE --landscape --method vgsd --seed 0 --task off

Takes each method's skills from CACHE (the bench's ``OUT/finetune/skills``; trained there if
missing), ranks them on each task as ``finetune`` does and runs one search over mixes of the two
ranked first, one noise-free episode a code, until a code's episode succeeds (at most
``--episodes``); prints one JSON line per method, seed and task: episodes, whether one succeeded,
the found code and its success rate over 10 noise-free episodes from other starts.
``grid``: ``finetune.CodeSearch`` as the bench runs it (23 codes, then a compass search of at
most 12 episodes); ``compass``: a compass search only, from the first skill's own code, first
step ``--step``, uncapped; ``model``: 8 codes of weights {0, 0.5, 1}, then each next code the
minimum of a quadratic fitted to the squared distances of the ends tried so far to the target,
the compass search where the fit has none. ``--landscape``: the end of every code on a 0.125
grid of the pair's weights (0–1.25), ``*`` where it succeeds: how large the region of codes that
solve the task is.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

END_STATE_TASKS = ("between", "beyond", "off")


def model_search(base):
    """``base`` (a ``CodeSearch``) turned into the quadratic-model search of the docstring."""
    import torch

    class ModelSearch(type(base)):
        def episode(self, learner, env, task, rng):
            code = self.codes[0].clone()
            obs, act = super().episode(learner, env, task, rng)
            end = np.linalg.norm(obs[-1, :len(task.target)] - np.asarray(task.target))
            self.ends.append(((float(code[self.pair[0]]), float(code[self.pair[1]])), float(end)))
            return obs, act

        def _refine(self):
            w = self._proposal()
            if w is not None and self.proposals < 20 and w not in {c for c, _ in self.ends} and any(w):
                code = torch.zeros(self.actor.num_skills)
                code[self.pair[0]], code[self.pair[1]] = w
                self.codes.append(code)
                self.proposals += 1
                return True
            return super()._refine()

        def _proposal(self):
            """The minimum of the least-squares quadratic in the two weights (None: too few
            codes tried, or the fit has no minimum), on a 1/32 lattice in [0, 2]²."""
            if len(self.ends) < 6:
                return None
            X = np.array([[1.0, a, b, a * a, a * b, b * b] for (a, b), _ in self.ends])
            coef = np.linalg.lstsq(X, np.array([d * d for _, d in self.ends]), rcond=None)[0]
            hessian = np.array([[2 * coef[3], coef[4]], [coef[4], 2 * coef[5]]])
            if np.linalg.eigvalsh(hessian).min() <= 1e-6:
                return None
            w = np.clip(np.linalg.solve(hessian, -coef[1:3]), 0.0, 2.0)
            return tuple(float(v) for v in np.round(w * 32) / 32)

    search = ModelSearch(base.actor, base.pair, [], base.columns, base.best)
    search.ends, search.proposals, search.refine_left, search.step = [], 0, 60, 0.25
    own = torch.zeros(base.actor.num_skills)
    own[base.pair[0]] = 1.0
    for a in (0.0, 0.5, 1.0):
        for b in (0.0, 0.5, 1.0):
            if (a, b) != (0.0, 0.0):
                code = torch.zeros(base.actor.num_skills)
                code[base.pair[0]], code[base.pair[1]] = a, b
                search.codes.append(code)
    search.codes.sort(key=lambda c: (c - own).norm().item())
    search.best = search.codes[0]
    return search


def ranked_search(learner, env, task, seed: int, design: str, step: float):
    import torch

    from vgsd_ros.learning import finetune as ft

    torch.manual_seed(seed + 11)  # as finetune seeds the choice's exploration noise
    search = ft.CodeSearch.over(learner.ddpg.actor, ft.rank_skills(learner, env, task, seed))
    if design == "compass":
        search.codes, search.step, search.refine_left = search.codes[:1], step, 60
    elif design == "model":
        search = model_search(search)
    return search


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    from vgsd_ros.evaluation.finetune_bench import FULL, TASKS, trained_skills
    from vgsd_ros.learning import finetune as ft

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache", type=Path)
    ap.add_argument("--design", default="grid", choices=("grid", "compass", "model"))
    ap.add_argument("--step", type=float, default=0.25, help="compass: the first step on a weight")
    ap.add_argument("--episodes", type=int, default=80)
    ap.add_argument("--methods", default="vgsd,diayn")
    ap.add_argument("--landscape", action="store_true")
    ap.add_argument("--method", default="vgsd")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--task", default="off", choices=END_STATE_TASKS)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if args.landscape:
        learner, env, _ = trained_skills(args.method, args.seed, FULL, args.cache, 1)
        task = ft.parse_task(TASKS[args.task])
        search = ranked_search(learner, env, task, args.seed, "grid", 0.0)
        first, second = search.pair
        print(f"{args.method} seed {args.seed}, {args.task} {TASKS[args.task]}: rows weight on skill {first}, "
              f"columns on skill {second}; each the end x,y of a noise-free episode, * where it succeeds")
        weights = np.arange(0.0, 1.26, 0.125)
        print("      " + " ".join(f"{b:^13.3f}" for b in weights))
        for a in weights:
            cells = []
            for b in weights:
                code = torch.zeros(learner.ddpg.actor.num_skills)
                code[first], code[second] = a, b
                learner.ddpg.actor.set_skill_code(first, code, search.columns)
                obs, _ = ft.collect_episode(env, learner, first, explore=False, rng=np.random.default_rng(0))
                cells.append(f"{obs[-1, 0]:+.2f},{obs[-1, 1]:+.2f}{'*' if task.success(obs) else ' '}")
            print(f"{a:5.3f} " + " ".join(cells), flush=True)
        return 0
    for method in args.methods.split(","):
        for seed in (0, 1, 2):
            trained, env, _ = trained_skills(method, seed, FULL, args.cache, 1)
            for name in END_STATE_TASKS:
                task = ft.parse_task(TASKS[name])
                learner = copy.deepcopy(trained)
                search = ranked_search(learner, env, task, seed, args.design, args.step)
                rng, episodes = np.random.default_rng(seed + 11), 0
                while search.live and episodes < args.episodes:
                    search.episode(learner, env, task, rng)
                    episodes += 1
                rate = ft.success_rate(learner, env, task, search.skill, 10, seed + 1000)
                print(json.dumps({"method": method, "seed": seed, "task": name, "design": args.design, "episodes": episodes,
                                  "solved": search.solved, "code": ft.skill_text(search.skill, search.found()),
                                  "success_rate": rate}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

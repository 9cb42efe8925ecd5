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
os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from vgsd_ros.evaluation.finetune_bench import FULL, QUICK, TASKS, trained_skills  # noqa: E402
from vgsd_ros.learning import finetune as ft  # noqa: E402
from vgsd_ros.learning.finetune import pair_code  # noqa: E402

END_STATE_TASKS = ("between", "beyond", "off")


class ModelSearch(ft.CodeSearch):
    """The ``model`` design: the codes of weights {0, 0.5, 1}, then each next one the minimum of
    a least-squares quadratic in the two weights fitted to the squared distances of the ends so
    far to the target; the compass search (first step 0.25) where the fit has none."""

    @classmethod
    def after(cls, base: ft.CodeSearch) -> ModelSearch:
        own = pair_code(base.actor.num_skills, base.pair, (1.0, 0.0))
        codes = [
            pair_code(base.actor.num_skills, base.pair, (a, b))
            for a in (0.0, 0.5, 1.0)
            for b in (0.0, 0.5, 1.0)
            if a or b
        ]
        codes.sort(key=lambda c: (c - own).norm().item())
        search = cls(base.actor, base.pair, codes, base.columns, codes[0], refine_left=60, step=0.25)
        search.ends, search.proposals = [], 0
        return search

    def episode(self, learner, env, task, rng):
        weights = (float(self.codes[0][self.pair[0]]), float(self.codes[0][self.pair[1]]))
        obs, act = super().episode(learner, env, task, rng)
        self.ends.append((weights, float(np.linalg.norm(obs[-1, : len(task.target)] - np.asarray(task.target)))))
        return obs, act

    def refine(self) -> bool:
        w = self._proposal()
        if w is not None and self.proposals < 20 and w not in {c for c, _ in self.ends} and any(w):
            self.codes.append(pair_code(self.actor.num_skills, self.pair, w))
            self.proposals += 1
            return True
        return super().refine()

    def _proposal(self) -> tuple[float, float] | None:
        """The fit's minimum on a 1/32 lattice in [0, 2]² (None: fewer than 6 codes tried, or no minimum)."""
        if len(self.ends) < 6:
            return None
        X = np.array([[1.0, a, b, a * a, a * b, b * b] for (a, b), _ in self.ends])
        coef = np.linalg.lstsq(X, np.array([d * d for _, d in self.ends]), rcond=None)[0]
        hessian = np.array([[2 * coef[3], coef[4]], [coef[4], 2 * coef[5]]])
        if np.linalg.eigvalsh(hessian).min() <= 1e-6:
            return None
        w = np.round(np.clip(np.linalg.solve(hessian, -coef[1:3]), 0.0, 2.0) * 32) / 32
        return float(w[0]), float(w[1])


def ranked_search(learner, env, task, seed: int, design: str, step: float) -> ft.CodeSearch:
    """The search ``design`` over the two skills ``rank_skills`` puts first, as ``finetune`` ranks them."""
    torch.manual_seed(seed + 11)  # as finetune seeds the choice's exploration noise
    search = ft.CodeSearch.over(learner.actor, ft.rank_skills(learner, env, task, seed))
    if design == "compass":
        search.codes, search.step, search.refine_left = search.codes[:1], step, 60
    elif design == "model":
        search = ModelSearch.after(search)
    return search


def main(argv: list[str] | None = None) -> int:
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
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the bench's QUICK budget: a few hundred steps, to check the probe runs (its figures mean nothing)",
    )
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    budget = QUICK if args.quick else FULL
    if args.landscape:
        learner, env, _ = trained_skills(args.method, args.seed, budget, args.cache, 1)
        task = ft.parse_task(TASKS[args.task])
        search = ranked_search(learner, env, task, args.seed, "grid", 0.0)
        first, second = search.pair
        print(
            f"{args.method} seed {args.seed}, {args.task} {TASKS[args.task]}: rows weight on skill {first}, "
            f"columns on skill {second}; each the end x,y of a noise-free episode, * where it succeeds"
        )
        weights = np.arange(0.0, 1.26, 0.125)
        print("      " + " ".join(f"{b:^13.3f}" for b in weights))
        for a in weights:
            cells = []
            for b in weights:
                learner.actor.set_skill_code(
                    first, pair_code(learner.actor.num_skills, search.pair, (a, b)), search.columns
                )
                obs, _ = ft.collect_episode(env, learner, first, explore=False, rng=np.random.default_rng(0))
                cells.append(f"{obs[-1, 0]:+.2f},{obs[-1, 1]:+.2f}{'*' if task.success(obs) else ' '}")
            print(f"{a:5.3f} " + " ".join(cells), flush=True)
        return 0
    for method in args.methods.split(","):
        for seed in map(int, args.seeds.split(",")):
            trained, env, _ = trained_skills(method, seed, budget, args.cache, 1)
            for name in END_STATE_TASKS:
                task = ft.parse_task(TASKS[name])
                learner = copy.deepcopy(trained)
                search = ranked_search(learner, env, task, seed, args.design, args.step)
                rng, episodes = np.random.default_rng(seed + 11), 0
                while search.live and episodes < args.episodes:
                    search.episode(learner, env, task, rng)
                    episodes += 1
                rate = ft.success_rate(learner, env, task, search.skill, 10, seed + 1000)
                print(
                    json.dumps(
                        {
                            "method": method,
                            "seed": seed,
                            "task": name,
                            "design": args.design,
                            "episodes": episodes,
                            "solved": search.solved,
                            "code": ft.skill_text(search.skill, search.found()),
                            "success_rate": rate,
                        }
                    ),
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``vgsd finetune-bench --env kitchen``: phase 3 on each kitchen task, from the skills against
the same budget from scratch.

For each seed the kitchen skills are trained once with the shipped settings (``vgsd pretrain
--config config/kitchen.yaml --prior bags/kitchen_prior --set seed=S``, then ``vgsd train``),
kept in ``SKILLS/seed_S`` (a run directory made elsewhere the same way is taken as it is: the
multi-seed probe's, probes/kitchen_seeds.py). A copy is then finetuned on each task with the
task's success, read from the kitchen's object joints (``finetune.ObjectTask``), as its only
reward, the skill to finetune chosen by its trial rollouts (``finetune.rank_skills``: no label
is read). Scratch is one DDPG policy from nothing on the same camera features and joints (the
run's encoder and projection; its input scaling, which comes with them). Cells (a method and
a seed) are written as they finish, so a stopped bench resumes; the summary, its markdown
table and its figure are ``finetune_bench``'s.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Sequence
from pathlib import Path

from vgsd_ros.data.atomic import atomic_write_text
from vgsd_ros.envs.kitchen import TASKS
from vgsd_ros.evaluation.comparison import run_pool
from vgsd_ros.evaluation.finetune_bench import BenchBudget, bench_over_cells, cell_name, cell_record

METHODS = ("vgsd", "scratch")
PRIOR = "bags/kitchen_prior"
CONFIG = "config/kitchen.yaml"
#: checks that every cell runs end to end (with skills trained elsewhere: ``--skills``); its figures mean nothing
KITCHEN_QUICK = BenchBudget(steps=120, eval_every=60, eval_episodes=1, seed_frames=60, finetune_critic_warmup=0)


def trained_skills(run: Path) -> bool:
    """Whether ``run`` holds phase 2's skills (``vgsd train`` has run)."""
    try:
        return json.loads((run / "run.json").read_text()).get("phase") == "train"
    except (OSError, ValueError):
        return False


def kitchen_skills(seed: int, skills: Path, quiet: bool = True) -> Path:
    """The run directory of seed ``seed``'s kitchen skills in ``skills`` (``seed_S``), pretrained
    and trained with the shipped settings where they are not there yet."""
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.paths import shipped_path
    from vgsd_ros.pipeline import pretrain_run, train_run

    run = skills / f"seed_{seed}"
    if not (run / "run.json").is_file():
        pretrain_run(load_config(shipped_path(CONFIG), {"seed": seed}), [shipped_path(PRIOR)], run, quiet)
    if not trained_skills(run):
        train_run(run, quiet=quiet)
    return run


def scratch_like(agent, env):
    """A DDPG policy from nothing acting as ``agent`` does on ``env`` (its config's phase-2
    settings, its camera features and joints, their scaling)."""
    from vgsd_ros.learning.learner import ScratchDDPG

    scratch = ScratchDDPG(agent.cfg, agent.obs_dim, agent.action_dim, joints=len(env.joint_names))
    scratch.normalizer.load_state_dict(agent.normalizer.state_dict())
    return scratch


def run_kitchen_cell(
    method: str,
    seed: int,
    budget: BenchBudget,
    tasks: Sequence[str],
    out: Path,
    skills: Path,
    threads: int,
) -> dict:
    """Finetune seed ``seed``'s skills (or scratch) on each of ``tasks``; writes ``out/<cell>.json``."""
    import torch

    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.finetune import ObjectTask, finetune
    from vgsd_ros.pipeline import run_env

    torch.set_num_threads(threads)
    t0 = time.perf_counter()
    run = kitchen_skills(seed, skills)
    agent, meta = load_checkpoint(run)
    agent.cfg = agent.cfg.updated({**budget.overrides(), "seed": seed})
    env = run_env(agent.cfg, run, meta)
    # the skills' own training, once for all tasks, made by `vgsd train` (its seconds are the run's)
    result = cell_record(method, seed, budget, 0.0 if method == "scratch" else float(meta.get("train_seconds") or 0.0))
    result["skills_run"] = str(run)
    for name in tasks:
        t1 = time.perf_counter()
        learner = scratch_like(agent, env) if method == "scratch" else copy.deepcopy(agent)
        ran = finetune(
            learner,
            env,
            ObjectTask(name),
            budget.steps,
            pretrained=method != "scratch",
            eval_every=budget.eval_every,
            eval_episodes=budget.eval_episodes,
            seed=seed,
        )
        result["tasks"][name] = {**ran, "spec": name, "seconds": round(time.perf_counter() - t1, 1)}
    env.close()
    result["seconds"] = round(result["train_seconds"] + time.perf_counter() - t0, 1)
    atomic_write_text(out / f"{cell_name(method, seed)}.json", json.dumps(result, indent=1))
    return result


def run_kitchen_bench(
    out: str | Path = "results",
    methods: Sequence[str] = METHODS,
    seeds: Sequence[int] = (0, 1, 2),
    budget: BenchBudget | None = None,
    tasks: Sequence[str] | None = None,
    skills: str | Path | None = None,
    jobs: int = 2,
    force: bool = False,
    quiet: bool = False,
    cluster: str | None = None,
    report_only: bool = False,
) -> dict:
    """Run the cells not already done with this budget, then write
    ``OUT/kitchen_finetune.{json,md,png}`` from all of them (the cells in
    ``OUT/kitchen_finetune/cells``, the skills in ``skills``, default ``OUT/kitchen_finetune/skills``;
    ``report_only``: run nothing, and write them from the cells there are)."""
    from vgsd_ros.evaluation.finetune_bench import shipped_budget

    budget = budget or shipped_budget("kitchen_finetune_bench")
    names = list(TASKS if tasks is None else tasks)
    if unknown := [n for n in names if n not in TASKS]:
        raise ValueError(f"finetune-bench --env kitchen: unknown tasks {unknown}; expected from {list(TASKS)}")
    if unknown := [m for m in methods if m not in METHODS]:
        raise ValueError(f"finetune-bench --env kitchen: unknown methods {unknown}; expected from {list(METHODS)}")
    out = Path(out)
    cell_dir = out / "kitchen_finetune" / "cells"
    skills = Path(skills) if skills is not None else out / "kitchen_finetune" / "skills"
    # each seed's skills once, before the cells share them; one at a time here (a phase 2 acts in
    # processes of its own beside its learner), on a cluster each a task
    untrained = [] if report_only else [s for s in seeds if not trained_skills(skills / f"seed_{s}")]
    run_pool(kitchen_skills, [(s, skills) for s in untrained], 1, "kitchen skills", quiet, cluster=cluster)
    return bench_over_cells(
        out,
        "kitchen_finetune",
        run_kitchen_cell,
        lambda m, s, threads: (m, s, budget, names, cell_dir, skills, threads),
        methods,
        seeds,
        budget,
        {n: n for n in names},
        jobs=jobs,
        force=force,
        quiet=quiet,
        cluster=cluster,
        env="kitchen",
        prior=PRIOR,
        extra={"skills": {str(s): str(skills / f"seed_{s}") for s in seeds}},
        report_only=report_only,
    )

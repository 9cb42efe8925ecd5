"""Running Table 1's cells (in a process pool, resumable from the cells on disk)."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from vgsd_ros.data.pointmass_experts import DISTRIBUTIONS, PRIORS
from vgsd_ros.evaluation.comparison import code_version, prior_bag, run_pool, threads_per_job, trained_learner
from vgsd_ros.evaluation.table1.cells import (
    ABLATIONS,
    FINETUNE_DIST,
    FINETUNE_METHODS,
    FINETUNE_TASK,
    FULL,
    METHODS,
    Budget,
    Cell,
    cells_for,
)
from vgsd_ros.evaluation.table1.report import rescored, summarise, write_outputs


def run_cell(cell: Cell, budget: Budget, finetune: bool, out: Path, threads: int) -> dict:
    """Train, evaluate (and finetune) one cell; writes ``out/<name>.json`` and ``.npz`` (its paths)."""
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.evaluation.rollouts import rollout_skills
    from vgsd_ros.learning.finetune import finetune as finetune_skills
    from vgsd_ros.learning.finetune import parse_task

    t0 = time.perf_counter()
    overrides = {**budget.overrides(), **ABLATIONS.get(cell.method, {})}
    learner, env, prior = trained_learner(cell.method, cell.seed, overrides, prior_bag(cell.dist), threads)
    result: dict[str, Any] = {
        "cell": asdict(cell),
        "budget": asdict(budget),
        "env_steps": learner.cfg.train_steps,
        "code": code_version(),
    }
    if cell.method != "scratch":
        paths, rewards = rollout_skills(learner, env, budget.episodes_per_skill)
        result["metrics"] = evaluate_skills(paths, mode_mean_paths(prior.episodes, prior.labels), rewards)
        np.savez_compressed(
            out / f"{cell.name}.npz", **{str(z): np.stack(p).astype(np.float32) for z, p in paths.items()}
        )
    result["train_seconds"] = round(time.perf_counter() - t0, 1)
    if needs_finetune(cell, finetune):
        t1 = time.perf_counter()
        result["finetune"] = finetune_skills(
            learner,
            env,
            parse_task(FINETUNE_TASK),
            budget.finetune_steps,
            pretrained=cell.method != "scratch",
            eval_every=budget.finetune_eval_every,
            eval_episodes=budget.finetune_eval_episodes,
            seed=cell.seed,
        )
        result["finetune_seconds"] = round(time.perf_counter() - t1, 1)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    from vgsd_ros.data.atomic import atomic_write_text

    atomic_write_text(out / f"{cell.name}.json", json.dumps(result, indent=1))
    return result


def needs_finetune(cell: Cell, finetune: bool) -> bool:
    return finetune and cell.dist == FINETUNE_DIST and cell.method in FINETUNE_METHODS


def _done(path: Path, cell: Cell, budget: Budget, finetune: bool) -> bool:
    """Whether ``path`` holds this cell's result with this budget (and its finetuning, if due)."""
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return result.get("budget") == asdict(budget) and (not needs_finetune(cell, finetune) or "finetune" in result)


def run_table(
    out: str | Path = "results",
    methods: Sequence[str] = METHODS + tuple(ABLATIONS),
    dists: Sequence[str] = DISTRIBUTIONS,
    seeds: Sequence[int] = (0, 1, 2),
    budget: Budget = FULL,
    jobs: int = 2,
    finetune: bool = True,
    force: bool = False,
    quiet: bool = False,
    report_only: bool = False,
    cluster: str | None = None,
) -> dict:
    """Run the cells not already done with this budget, then write the table from all of them
    (``report_only``: run nothing, and write it from the cells there are)."""
    unknown = [m for m in methods if m not in METHODS and m not in ABLATIONS]
    if unknown:
        raise ValueError(f"table1: unknown methods {unknown}; expected from {list(METHODS) + list(ABLATIONS)}")
    bad = [d for d in dists if d not in PRIORS]
    if bad:
        raise ValueError(f"table1: unknown distributions {bad}; expected from {list(PRIORS)}")
    out = Path(out)
    cell_dir = out / "table1" / "cells"
    cell_dir.mkdir(parents=True, exist_ok=True)
    cells = cells_for(methods, dists, seeds, finetune)
    todo = (
        []
        if report_only
        else [c for c in cells if force or not _done(cell_dir / f"{c.name}.json", c, budget, finetune)]
    )
    jobs = max(1, min(jobs, len(todo) or 1))
    t0 = time.perf_counter()
    # heaviest first, so the pool does not end waiting on one long cell
    todo.sort(key=lambda c: (not c.method.startswith("vgsd"), c.method == "scratch"))
    run_pool(
        run_cell,
        [(c, budget, finetune, cell_dir, threads_per_job(jobs, cluster)) for c in todo],
        jobs,
        "table1 cells",
        quiet,
        name=lambda args: args[0].name,
        cluster=cluster,
    )
    found = [c for c in cells if _done(cell_dir / f"{c.name}.json", c, budget, finetune)]
    if not found:
        raise ValueError(f"table1: no cells with this budget in {cell_dir}")
    results = [rescored(json.loads((cell_dir / f"{c.name}.json").read_text()), cell_dir) for c in found]
    table = summarise(results, methods, dists, seeds)
    table["wall_seconds_this_call"] = round(time.perf_counter() - t0, 1)
    table["cells_run_this_call"] = len(todo)
    table["cells_missing"] = [c.name for c in cells if c not in found]
    table["jobs"] = jobs
    write_outputs(out, table, results, cell_dir)
    return table

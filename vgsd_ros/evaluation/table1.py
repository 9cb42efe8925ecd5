"""``vgsd table1``: every method on every PointMass prior distribution, over seeds.

Each (method, distribution, seed) is one *cell*: train with the method's defaults and the same
budget of environment steps, roll out its K skills, score them against the prior's mode labels
(the only place labels are read). Cells are written to ``OUT/table1/cells`` as they finish, so
an interrupted table resumes where it stopped; then ``OUT/table1.{md,json,png}`` are written from
all cells. The finetuning comparison (phase 3) runs inside the cells of the methods it compares.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vgsd_ros.envs.experts import DISTRIBUTIONS, PRIORS

METHODS = ("vgsd", "gcrl", "discern", "gaifo", "diayn")
#: VGSD with one part switched off, or K unlike the number of modes
ABLATIONS: dict[str, dict[str, Any]] = {
    "vgsd-adaptation": {"value_adaptation": True},  # the default has it off (docs/method.md)
    "vgsd-lookahead": {"act_by": "lookahead"},  # the skills act by the planner the actor learns from (opt-in), not the actor
    "vgsd-no-matching": {"match_weight": 0.0},
    "vgsd-K4": {"num_skills": 4},
    "vgsd-K16": {"num_skills": 16},
}
#: phase 3: a target at the end of a cardinal mode, learnt from VGSD skills, DIAYN skills, or nothing
FINETUNE_DIST = "cardinal"
FINETUNE_TASK = "reach:0,0.8"
FINETUNE_METHODS = ("vgsd", "diayn", "scratch")


@dataclass(frozen=True)
class Budget:
    """What every method gets; the defaults are VGSD's own (config.py)."""

    steps: int | None = None  # phase 2 environment steps (None: train_steps)
    pretrain_steps: int | None = None  # VGSD's phase 1 (None: its default)
    seed_frames: int | None = None
    episodes_per_skill: int = 3
    finetune_steps: int = 8000
    finetune_eval_every: int = 500
    finetune_eval_episodes: int = 10

    def overrides(self) -> dict[str, Any]:
        out = {"train_steps": self.steps, "pretrain_steps": self.pretrain_steps, "seed_frames": self.seed_frames}
        return {k: v for k, v in out.items() if v is not None}


FULL = Budget()
#: checks that every cell runs end to end (CI); its figures mean nothing
QUICK = Budget(steps=300, pretrain_steps=10, seed_frames=150, episodes_per_skill=1, finetune_steps=200,
               finetune_eval_every=100, finetune_eval_episodes=2)


@dataclass(frozen=True)
class Cell:
    method: str  # a METHODS or ABLATIONS name, or "scratch" (finetuning only)
    dist: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}_{self.dist}_s{self.seed}"


def cells_for(methods: Sequence[str], dists: Sequence[str], seeds: Sequence[int], finetune: bool) -> list[Cell]:
    cells = [Cell(m, d, s) for d in dists for m in methods for s in seeds]
    if finetune and FINETUNE_DIST in dists:
        cells += [Cell("scratch", FINETUNE_DIST, s) for s in seeds]
    return cells


def prior_bag(dist: str) -> Path:
    from vgsd_ros.paths import shipped_path

    return shipped_path(f"bags/pointmass_{dist}")


def code_version() -> str:
    """``git describe --always --dirty`` of the checkout, so a cell says which code made it."""
    import subprocess

    from vgsd_ros.paths import PACKAGE_ROOT

    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=PACKAGE_ROOT, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_cell(cell: Cell, budget: Budget, finetune: bool, out: Path, threads: int) -> dict:
    """Train, evaluate (and finetune) one cell; writes ``out/<name>.json`` and ``.npz`` (its paths)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(threads)
    from vgsd_ros.paths import default_config_path
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.envs import make_env
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.evaluation.rollouts import rollout_skills
    from vgsd_ros.learning.baselines import ScratchDDPG, make_baseline
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.learning.finetune import finetune as finetune_skills, parse_task
    from vgsd_ros.learning.pretrain import pretrain
    from vgsd_ros.learning.train import train_skills

    t0 = time.perf_counter()
    variant = ABLATIONS.get(cell.method, {})
    cfg = load_config(default_config_path(), {"seed": cell.seed, **budget.overrides(), **variant})
    prior = read_prior(prior_bag(cell.dist), topic=cfg.observation_topic)
    index = EpisodeIndex(prior.episodes)
    env = make_env(cfg.env)
    result: dict[str, Any] = {"cell": asdict(cell), "budget": asdict(budget), "env_steps": cfg.train_steps, "code": code_version()}
    if cell.method == "scratch":
        learner = ScratchDDPG(cfg, index.obs_dim, env.action_spec.dim)
    else:
        if cell.method.startswith("vgsd"):
            learner = pretrain(cfg, prior.episodes, env.action_spec.dim)
        else:
            learner = make_baseline(cell.method, cfg, index, env.action_spec.dim)
        train_skills(learner, env, index, cfg.train_steps)
        paths, rewards = rollout_skills(learner, env, budget.episodes_per_skill)
        result["metrics"] = evaluate_skills(paths, mode_mean_paths(prior.episodes, prior.labels), rewards)
        np.savez_compressed(out / f"{cell.name}.npz", **{str(z): np.stack(p).astype(np.float32) for z, p in paths.items()})
    result["train_seconds"] = round(time.perf_counter() - t0, 1)
    if needs_finetune(cell, finetune):
        t1 = time.perf_counter()
        result["finetune"] = finetune_skills(
            learner, env, parse_task(FINETUNE_TASK), budget.finetune_steps, pretrained=cell.method != "scratch",
            eval_every=budget.finetune_eval_every, eval_episodes=budget.finetune_eval_episodes, seed=cell.seed)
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
) -> dict:
    """Run the cells not already done with this budget, then write the table from all of them
    (``report_only``: run nothing, and write it from the cells there are)."""
    from tqdm import tqdm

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
    todo = [] if report_only else [c for c in cells if force or not _done(cell_dir / f"{c.name}.json", c, budget, finetune)]
    jobs = max(1, min(jobs, len(todo) or 1))
    # one torch thread per core in all: more threads than cores make every process crawl (their
    # OpenMP workers wait on each other); OMP_NUM_THREADS, where set, wins
    threads = int(os.environ.get("OMP_NUM_THREADS") or max(1, (os.cpu_count() or 1) // jobs))
    t0 = time.perf_counter()
    # heaviest first, so the pool does not end waiting on one long cell
    todo.sort(key=lambda c: (not c.method.startswith("vgsd"), c.method == "scratch"))
    with tqdm(total=len(todo), desc="table1 cells", unit="cell", disable=quiet, dynamic_ncols=True) as bar:
        if jobs == 1:
            for c in todo:
                run_cell(c, budget, finetune, cell_dir, threads)
                bar.update(1)
        else:
            import multiprocessing

            with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(run_cell, c, budget, finetune, cell_dir, threads): c for c in todo}
                for f in as_completed(futures):
                    f.result()  # a failed cell stops the table with its error
                    bar.set_postfix_str(futures[f].name)
                    bar.update(1)
    found = [c for c in cells if _done(cell_dir / f"{c.name}.json", c, budget, finetune)]
    if not found:
        raise ValueError(f"table1: no cells with this budget in {cell_dir}")
    results = [json.loads((cell_dir / f"{c.name}.json").read_text()) for c in found]
    table = summarise(results, methods, dists, seeds)
    table["wall_seconds_this_call"] = round(time.perf_counter() - t0, 1)
    table["cells_run_this_call"] = len(todo)
    table["cells_missing"] = [c.name for c in cells if c not in found]
    table["jobs"] = jobs
    write_outputs(out, table, results, cell_dir)
    return table


def _mean_std(values: list[float]) -> dict[str, float] | None:
    return {"mean": float(np.mean(values)), "std": float(np.std(values)), "n": len(values)} if values else None


def summarise(results: list[dict], methods: Sequence[str], dists: Sequence[str], seeds: Sequence[int]) -> dict:
    """Mean ± standard deviation over seeds of coverage, consistency and mean best path distance."""
    by = {(r["cell"]["method"], r["cell"]["dist"]): [] for r in results}
    for r in results:
        by[(r["cell"]["method"], r["cell"]["dist"])].append(r)
    rows: dict[str, dict[str, Any]] = {}
    for m in methods:
        rows[m] = {}
        for d in dists:
            rs = [r for r in by.get((m, d), []) if "metrics" in r]
            rows[m][d] = {
                "coverage": _mean_std([r["metrics"]["coverage"] for r in rs]),
                "consistency": _mean_std([r["metrics"]["consistency"] for r in rs]),
                "path_distance": _mean_std([float(np.mean([v["best_path_distance"] for v in r["metrics"]["modes"].values()])) for r in rs]),
                "modes_reproduced": [sum(bool(v["skills"]) for v in r["metrics"]["modes"].values()) for r in rs],
                "modes": len(next(iter(rs))["metrics"]["modes"]) if rs else None,
                "seconds": _mean_std([r["seconds"] for r in rs]),
            }
    finetune = {}
    for r in results:
        if "finetune" in r:
            finetune.setdefault(r["cell"]["method"], []).append({"seed": r["cell"]["seed"], **r["finetune"]})
    return {
        "methods": list(methods), "distributions": list(dists), "seeds": list(seeds), "rows": rows,
        "finetune": {"task": FINETUNE_TASK, "dist": FINETUNE_DIST, "runs": finetune},
        "cell_seconds_total": round(sum(r["seconds"] for r in results), 1),
    }


def _fmt(stat: dict | None, digits: int = 2) -> str:
    if stat is None:
        return "–"
    if stat["n"] == 1:  # no spread to give: say so rather than print ± 0
        return f"{stat['mean']:.{digits}f} (1 seed)"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def markdown(table: dict) -> str:
    dists, rows = table["distributions"], table["rows"]
    main = [m for m in table["methods"] if m in METHODS]
    ablations = [m for m in table["methods"] if m in ABLATIONS]
    n = len(table["seeds"])
    partial = "; over the seeds run where some are not (listed at the end)" if table.get("cells_missing") else ""
    lines = [f"# Table 1 on PointMass ({n} seed{'s' if n > 1 else ''}: mean ± std over seeds{partial})", ""]

    def block(title: str, methods: list[str], key: str, digits: int = 2) -> None:
        lines.extend([f"## {title}", "", "| method | " + " | ".join(dists) + " |", "|---" * (len(dists) + 1) + "|"])
        for m in methods:
            lines.append(f"| {m} | " + " | ".join(_fmt(rows[m][d][key], digits) for d in dists) + " |")
        lines.append("")

    for group, methods in (("", main), ("ablations: ", ablations)):
        if not methods:
            continue
        block(f"{group}mode coverage (fraction of prior modes some skill reproduces)", methods, "coverage")
        block(f"{group}skill consistency (fraction of skills whose rollouts keep to one mode)", methods, "consistency")
        block(f"{group}path distance to each mode's best skill, mean over modes (m)", methods, "path_distance", 3)
        lines.extend(["modes reproduced per seed:", ""])
        for m in methods:
            lines.append(f"- {m}: " + "; ".join(f"{d} {rows[m][d]['modes_reproduced']} of {rows[m][d]['modes']}" for d in dists if rows[m][d]["modes"]))
        lines.append("")
    ft = table["finetune"]
    if ft["runs"]:
        lines.extend([f"## finetuning on `{ft['task']}` (prior {ft['dist']}): steps to a success rate of 0.8", "",
                      "| start from | steps to 0.8 success, per seed | final success rate |", "|---|---|---|"])
        for m, runs in ft["runs"].items():
            steps = ", ".join("never" if r["steps_to_success"] is None else str(r["steps_to_success"]) for r in runs)
            final = _fmt(_mean_std([r["curve"][-1][1] for r in runs]))
            lines.append(f"| {m} | {steps} | {final} |")
        lines.append("")
    if table.get("cells_missing"):
        lines.append(f"Not run yet ({len(table['cells_missing'])} cells): {', '.join(table['cells_missing'])}.\n")
    lines.append(f"Cells: {table['cell_seconds_total']:.0f} s of compute in all; this call ran "
                 f"{table['cells_run_this_call']} of them in {table['wall_seconds_this_call']:.0f} s wall with {table['jobs']} jobs.")
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, table: dict, results: list[dict], cell_dir: Path) -> None:
    from vgsd_ros.evaluation.plots import plot_finetune
    from vgsd_ros.data.atomic import atomic_write_text

    atomic_write_text(out / "table1.json", json.dumps(table, indent=1))
    atomic_write_text(out / "table1.md", markdown(table))
    main = [m for m in table["methods"] if m in METHODS]
    ablations = [m for m in table["methods"] if m in ABLATIONS]
    if main:
        plot_table(out / "table1.png", table, cell_dir, main)
    if ablations:
        plot_table(out / "table1_ablations.png", table, cell_dir, ablations)
    if table["finetune"]["runs"]:
        plot_finetune(out / "table1_finetune.png", table["finetune"])


def plot_table(path: Path, table: dict, cell_dir: Path, methods: Sequence[str], seed: int | None = None) -> None:
    """A row per method, a column per distribution: the first seed's rollouts over the prior."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.evaluation.plots import plot_trajectories

    dists = table["distributions"]
    seed = table["seeds"][0] if seed is None else seed
    fig, axes = plt.subplots(len(methods), len(dists), figsize=(2.6 * len(dists), 2.6 * len(methods)), squeeze=False)
    for j, d in enumerate(dists):
        prior = read_prior(prior_bag(d), topic="joint_states").episodes
        for i, m in enumerate(methods):
            ax = axes[i, j]
            f = cell_dir / f"{Cell(m, d, seed).name}.npz"
            paths = {int(z): list(v) for z, v in np.load(f).items()} if f.exists() else {}
            cov = table["rows"][m][d]["coverage"]
            plot_trajectories(None, prior, paths, title=f"{m} · {d}" + (f"\ncoverage {cov['mean']:.2f}" if cov else ""), ax=ax)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"Rollouts per skill (seed {seed}; grey: prior data)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / len(methods)))
    fig.savefig(path, dpi=90)
    plt.close(fig)

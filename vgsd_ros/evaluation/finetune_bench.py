"""``vgsd finetune-bench``: phase 3 on PointMass tasks that no prior mode solves.

For each method and seed the skills are trained once on the cardinal prior (VGSD, DIAYN; GCRL
learns to reach goals; "scratch" trains nothing), then a copy is finetuned on each task with the
task reward alone. The skill to finetune is picked without labels (``finetune.rank_skills``: the
one whose trial rollouts succeed most, else earn the most task reward, else end nearest the
target; the seed phase then searches codes mixing it with the second, ``finetune.CodeSearch``);
GCRL is given the task's target as its goal, a reference with more information than the others. Cells (one a
method and seed) are written as they finish, and each cell's trained skills are kept beside them
(``finetune/skills/``), so an interrupted bench resumes and a bench that changes only phase 3's
settings trains nothing again.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from vgsd_ros.data.atomic import atomic_write_text
from vgsd_ros.evaluation.comparison import code_version, prior_bag, run_pool, threads_per_job, trained_learner

PRIOR = "cardinal"  # modes: straight runs to 0.8 m east, north, west and south
#: tasks no mode's skill solves as it is; the names say how they lie to the modes
TASKS: dict[str, str] = {
    "between": "reach:0.57,0.57",  # half way round between the east and north modes' ends, as far out
    "beyond": "reach:0,0.95",  # past the north mode's end (0.8), by the wall at 1
    "off": "reach:-0.4,0.3",  # on no mode's path
    "around": "reach:0,0.8;avoid:0,0.4,r=0.2",  # the north mode's end, round a disc on its path: a path, not an end
}
METHODS = ("vgsd", "diayn", "gcrl", "scratch")


@dataclass(frozen=True)
class BenchBudget:
    """What every method gets; a phase-3 setting left None is the config's (VGSDConfig). The
    bench's own values, each with its reason, are in config/finetune_bench.yaml (``FULL``)."""

    steps: int = 15000  # finetuning env steps per task
    eval_every: int = 500
    eval_episodes: int = 10
    finetune_stddev: float | None = None
    finetune_keep: str | None = None
    finetune_seed: str | None = None
    finetune_actor_lr: float | None = None
    finetune_critic_warmup: int | None = None
    train_steps: int | None = None  # skill training (None: each method's default, train_steps)
    pretrain_steps: int | None = None
    seed_frames: int | None = None  # phase 2's seed phase, and phase 3's with a fresh critic

    def training(self) -> dict[str, Any]:
        """The settings the skills are trained with (phases 1 and 2): cached skills are reused
        only where these match."""
        out = {"train_steps": self.train_steps, "pretrain_steps": self.pretrain_steps, "seed_frames": self.seed_frames}
        return {k: v for k, v in out.items() if v is not None}

    def phase3(self) -> dict[str, Any]:
        """The config's phase-3 settings the bench finetunes with (``vgsd finetune --bench-settings``)."""
        out = {
            "finetune_stddev": self.finetune_stddev,
            "finetune_keep": self.finetune_keep,
            "finetune_seed": self.finetune_seed,
            "finetune_actor_lr": self.finetune_actor_lr,
            "finetune_critic_warmup": self.finetune_critic_warmup,
        }
        return {k: v for k, v in out.items() if v is not None}

    def overrides(self) -> dict[str, Any]:
        return self.training() | self.phase3()


def with_settings(budget: BenchBudget, settings: dict[str, Any], source: str = "finetune-bench --set") -> BenchBudget:
    """``budget`` with ``settings`` (a field of BenchBudget each); a setting the learner's config
    would refuse is refused here, naming it and ``source``."""
    from dataclasses import fields, replace

    from vgsd_ros.learning.config import VGSDConfig, exponent_number

    known = {f.name for f in fields(BenchBudget)}
    if unknown := sorted(set(settings) - known):
        raise ValueError(f"{source}: unknown {unknown}; expected from {sorted(known)}")
    for key in ("steps", "eval_every", "eval_episodes"):
        if key in settings and not (isinstance(settings[key], int) and settings[key] > 0):
            raise ValueError(f"{source}: {key} must be a positive whole number, got {settings[key]!r}")
    out = replace(budget, **{k: exponent_number(v) for k, v in settings.items()})
    try:
        VGSDConfig().updated(out.overrides())  # types and ranges: the config's own checks
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc
    return out


def load_budget(path: str | Path, key: str = "finetune_bench") -> BenchBudget:
    """The budget in the ``key:`` mapping of a YAML file (config/finetune_bench.yaml: the
    PointMass bench's ``finetune_bench``, the kitchen's ``kitchen_finetune_bench``)."""
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: not a readable YAML file ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get(key), dict):
        raise ValueError(f"{path}: expected a mapping '{key}:' of the bench's budget")
    return with_settings(BenchBudget(), doc[key], str(path))


def shipped_budget(key: str = "finetune_bench") -> BenchBudget:
    from vgsd_ros.paths import shipped_path

    return load_budget(shipped_path("config/finetune_bench.yaml"), key)


FULL = shipped_budget()
#: checks that every cell runs end to end (CI); its figures mean nothing
QUICK = replace(
    FULL,
    steps=100,
    eval_every=50,
    eval_episodes=1,
    finetune_critic_warmup=0,
    train_steps=150,
    pretrain_steps=10,
    seed_frames=100,
)


def cell_name(method: str, seed: int) -> str:
    return f"{method}_s{seed}"


def trained_skills(method: str, seed: int, budget: BenchBudget, cache: Path, threads: int, force: bool = False):
    """``method``'s skills trained on the bench's prior with ``budget``'s training settings, from
    ``cache/<cell>`` where a run with those settings was saved there (else trained and saved),
    with ``budget``'s phase-3 settings; returns (learner, env, meta: the code that trained them
    and its seconds)."""
    from vgsd_ros.envs import make_env
    from vgsd_ros.learning.checkpoint import load_learner, save_checkpoint

    run = cache / cell_name(method, seed)
    key = {"method": method, "seed": seed, "training": budget.training()}
    meta: dict[str, Any] = {}
    if not force and (run / "model.pt").is_file():
        try:
            learner, meta = load_learner(run)
        except ValueError:  # unreadable, or of an older layout: trained again below
            meta = {}
    if meta.get("skills") != key:
        t0 = time.perf_counter()
        learner, _, _ = trained_learner(method, seed, budget.overrides(), prior_bag(PRIOR), threads)
        meta = {"skills": key, "code": code_version(), "seconds": round(time.perf_counter() - t0, 1)}
        save_checkpoint(run, learner, meta)
    learner.cfg = learner.cfg.updated({**budget.overrides(), "seed": seed})
    return learner, make_env(learner.cfg.env), meta


def cell_record(method: str, seed: int, budget: BenchBudget, train_seconds: float = 0.0) -> dict[str, Any]:
    """A cell's result before its tasks: what ran it, with which budget and code."""
    return {
        "method": method,
        "seed": seed,
        "budget": asdict(budget),
        "tasks": {},
        "code": code_version(),
        "train_seconds": train_seconds,
    }


def run_bench_cell(
    method: str, seed: int, budget: BenchBudget, tasks: dict[str, str], out: Path, threads: int, force: bool = False
) -> dict:
    """Train ``method``'s skills once (or take them from ``out/../skills``), finetune a copy on
    each task; writes ``out/<cell>.json``."""
    from vgsd_ros.learning.finetune import finetune, parse_task

    trained = env = None
    result = cell_record(method, seed, budget)
    if method != "scratch":
        trained, env, meta = trained_skills(method, seed, budget, out.parent / "skills", threads, force)
        result |= {"skills_code": meta["code"], "train_seconds": meta["seconds"]}
    for name, spec in tasks.items():
        task = parse_task(spec)
        t1 = time.perf_counter()
        if method == "scratch":  # a fresh policy for each task
            learner, env, _ = trained_learner("scratch", seed, budget.overrides(), prior_bag(PRIOR), threads)
        else:
            learner = copy.deepcopy(trained)
        skill = learner.add_goal(np.asarray(task.target)) if method == "gcrl" else None
        run = finetune(
            learner,
            env,
            task,
            budget.steps,
            pretrained=method != "scratch",
            eval_every=budget.eval_every,
            eval_episodes=budget.eval_episodes,
            seed=seed,
            skill=skill,
        )
        result["tasks"][name] = {**run, "spec": spec, "seconds": round(time.perf_counter() - t1, 1)}
    # the skills' training counts whether it ran in this call or in the one that cached them
    result["seconds"] = round(result["train_seconds"] + sum(t["seconds"] for t in result["tasks"].values()), 1)
    atomic_write_text(out / f"{cell_name(method, seed)}.json", json.dumps(result, indent=1))
    return result


def cell_done(path: Path, budget: BenchBudget, tasks: dict[str, str]) -> bool:
    """Whether the cell file ``path`` was run with ``budget`` on ``tasks`` (so it is not run again)."""
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    stored, current = result.get("budget") or {}, asdict(budget)
    # a field added since the cell was written reads as its default, None: "as before"; one
    # removed since is no setting any more, so it is not compared
    same = all(stored.get(k) == v for k, v in current.items() if k in stored or v is not None)
    # a cell from before the skill choice's steps were recorded would count them as none
    return (
        same
        and {n: t.get("spec") for n, t in result["tasks"].items()} == tasks
        and all("selection_steps" in t for t in result["tasks"].values())
    )


def lowest_after_success(curve: Sequence[Sequence[float]], rate: float) -> float | None:
    """The lowest success rate measured after the curve first reached ``rate`` (None if it never
    did): a run that holds its success stays at or above ``rate``."""
    reached = next((i for i, (_, r) in enumerate(curve) if r >= rate), None)
    return None if reached is None else float(min(r for _, r in curve[reached:]))


def summarise(
    cells: list[dict],
    methods: Sequence[str],
    tasks: dict[str, str],
    budget: BenchBudget,
    env: str = "pointmass",
    prior: str = PRIOR,
) -> dict:
    """``{"tasks": {TASK: {METHOD: {steps_to_success, final_success, lowest_after_success, curves}}}}``,
    lists over seeds (ordered by seed). Steps count every env step on the task: the skill
    choice's trial rollouts (``selection_steps``) and then finetuning's, so the curves start at
    the former; a success later than the budget's ``steps`` counts as none."""
    from vgsd_ros.learning.finetune import SUCCESS_RATE

    out: dict[str, Any] = {
        "env": env,
        "prior": prior,
        "success_rate": SUCCESS_RATE,
        "budget": asdict(budget),
        "specs": dict(tasks),
        "seeds": sorted({c["seed"] for c in cells}),
        "tasks": {},
    }
    for name in tasks:
        out["tasks"][name] = {}
        for m in methods:
            runs = sorted((c for c in cells if c["method"] == m), key=lambda c: c["seed"])
            chosen = [c["tasks"][name]["selection_steps"] for c in runs]  # every cell has them (cell_done)
            curves = [[[s + sel, r] for s, r in c["tasks"][name]["curve"]] for c, sel in zip(runs, chosen)]
            after = [c["tasks"][name]["steps_to_success"] for c in runs]  # from finetuning's first step
            out["tasks"][name][m] = {
                "seeds": [c["seed"] for c in runs],
                "steps_to_success": [
                    None if s is None or s + sel > budget.steps else s + sel for s, sel in zip(after, chosen)
                ],
                "selection_steps": chosen,
                "finetune_steps_to_success": after,
                "final_success": [float(curve[-1][1]) for curve in curves],
                "lowest_after_success": [lowest_after_success(curve, SUCCESS_RATE) for curve in curves],
                "first_reward_step": [
                    None if (f := c["tasks"][name]["first_reward_step"]) is None else f + sel
                    for c, sel in zip(runs, chosen)
                ],
                "skill": [c["tasks"][name]["skill"] for c in runs],
                "code": [c["tasks"][name]["code"] for c in runs],  # the code the skill acted as (finetune_seed: search)
                "curves": curves,
            }
    return out


def bench_title(bench: dict) -> str:
    if bench.get("env", "pointmass") == "kitchen":
        return f"Finetuning on each kitchen task (prior {bench['prior']})"
    return f"Finetuning on tasks off the prior's modes (PointMass, prior {bench['prior']})"


def mean_steps(steps: Sequence[int | None], budget: int) -> float:
    """Mean steps to success over seeds, "never" counted as the budget."""
    return float(np.mean([budget if s is None else s for s in steps]))


def markdown(bench: dict) -> str:
    from vgsd_ros.learning.finetune import skill_text

    steps, rate = bench["budget"]["steps"], bench["success_rate"]
    lines = [
        f"# {bench_title(bench)}",
        "",
        f"Steps to a success rate of {rate} (noise-free episodes, every {bench['budget']['eval_every']} steps), "
        "per seed "
        f"{bench['seeds']}, counting every env step on the task: the trial rollouts that choose the skill to finetune "
        "(choice: 3 of each skill, before finetuning's first step; none for GCRL, given its goal, and scratch) and "
        f'finetuning\'s own; "> {steps}": not within the budget, counted as {steps} in the mean. Final: the '
        "success rate "
        f"at the end; lowest after: the lowest rate measured after first reaching {rate} (a run that holds it "
        f"stays ≥ {rate}); "
        "first rewarded episode: the step at which the first episode of finetuning earning task reward began "
        "(–: none did); "
        "skill: the one finetuned, per seed, as `skill×weight + …` where it acted as a code mixing two "
        "(the seed phase's code search).",
        "",
    ]
    names = list(next(iter(bench["tasks"].values()), {}))  # the methods, as every task lists them
    lines.extend(
        [
            f'Mean steps to success over seeds ("> {steps}" counted as {steps}):',
            "",
            "| task | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
        ]
    )
    for name, runs in bench["tasks"].items():
        lines.append(
            f"| `{name}` | " + " | ".join(f"{mean_steps(runs[m]['steps_to_success'], steps):.0f}" for m in names) + " |"
        )
    lines.extend(
        [
            "",
            "The same from finetuning's first step (the skill choice's trials not counted):",
            "",
            "| task | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
        ]
    )
    for name, runs in bench["tasks"].items():
        lines.append(
            f"| `{name}` | "
            + " | ".join(f"{mean_steps(runs[m]['finetune_steps_to_success'], steps):.0f}" for m in names)
            + " |"
        )
    lines.append("")
    for name, methods in bench["tasks"].items():
        lines.extend(
            [
                f"## `{name}`: `{bench['specs'][name]}`",
                "",
                "| method | steps to success, per seed | mean | choice | final success | lowest after success | "
                "first rewarded episode | skill |",
                "|---|---|---|---|---|---|---|---|",
            ]
        )
        for m, r in methods.items():
            per_seed = ", ".join(f"> {steps}" if s is None else str(s) for s in r["steps_to_success"])
            final = ", ".join(f"{v:.1f}" for v in r["final_success"])
            low = ", ".join("–" if v is None else f"{v:.1f}" for v in r["lowest_after_success"])
            found = ", ".join("–" if v is None else str(v) for v in r["first_reward_step"])
            skills = {"gcrl": "the goal", "scratch": "–"}.get(m) or ", ".join(
                skill_text(z, c) for z, c in zip(r["skill"], r["code"])
            )
            choice = ", ".join(str(v) for v in r["selection_steps"])
            lines.append(
                f"| {m} | {per_seed} | {mean_steps(r['steps_to_success'], steps):.0f} | {choice} | {final} | "
                f"{low} | {found} | {skills} |"
            )
        lines.append("")
    return "\n".join(lines)


def plot_bench(path: Path, bench: dict) -> None:
    """A panel per task: each method's mean success rate over seeds, its range shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(bench["tasks"])
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.4 * len(tasks), 3.2), squeeze=False, sharey=True)
    for ax, name in zip(axes[0], tasks):
        for i, (m, r) in enumerate(bench["tasks"][name].items()):
            if not r["curves"]:
                continue
            steps = np.array([s for s, _ in r["curves"][0]])
            rates = np.array([[v for _, v in c] for c in r["curves"]])
            colour = plt.get_cmap("tab10")(i)
            ax.plot(
                steps,
                rates.mean(0),
                color=colour,
                lw=1.6,
                label=f"{m} ({len(rates)} seed{'s' if len(rates) > 1 else ''})",
            )
            ax.fill_between(steps, rates.min(0), rates.max(0), color=colour, alpha=0.15, lw=0)
        ax.axhline(bench["success_rate"], color="0.5", ls=":", lw=1)
        ax.set_title(f"{name}: {bench['specs'][name]}", fontsize=8)
        ax.set_xlabel("env steps on the task (the skill choice's included)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("success rate (mean, range over seeds)", fontsize=8)
    legend = {}  # every method once, from whichever panel has its curve
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    handles, labels = list(legend.values()), list(legend)
    # below the panels: inside one it hid that panel's curves
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=len(labels), frameon=False)
    fig.suptitle(bench_title(bench), fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_bench(
    out: str | Path = "results",
    methods: Sequence[str] = METHODS,
    seeds: Sequence[int] = (0, 1, 2),
    budget: BenchBudget = FULL,
    tasks: dict[str, str] | None = None,
    jobs: int = 2,
    force: bool = False,
    quiet: bool = False,
    cluster: str | None = None,
    report_only: bool = False,
) -> dict:
    """Run the cells not already done with this budget, then write ``OUT/finetune.{json,md,png}``
    from all of them (``report_only``: from those there are)."""
    from vgsd_ros.learning.finetune import parse_task

    tasks = dict(TASKS if tasks is None else tasks)
    for spec in tasks.values():
        parse_task(spec)  # a bad task fails here, not in a worker an hour in
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"finetune-bench: unknown methods {unknown}; expected from {list(METHODS)}")
    out = Path(out)
    cell_dir = out / "finetune" / "cells"
    return bench_over_cells(
        out,
        "finetune",
        run_bench_cell,
        lambda m, s, threads: (m, s, budget, tasks, cell_dir, threads, force),
        methods,
        seeds,
        budget,
        tasks,
        jobs=jobs,
        force=force,
        quiet=quiet,
        cluster=cluster,
        report_only=report_only,
    )


def bench_over_cells(
    out: Path,
    stem: str,
    cell_fn: Callable[..., dict],
    cell_args: Callable[[str, int, int], tuple],
    methods: Sequence[str],
    seeds: Sequence[int],
    budget: BenchBudget,
    tasks: dict[str, str],
    *,
    jobs: int,
    force: bool,
    quiet: bool,
    cluster: str | None,
    env: str = "pointmass",
    prior: str = PRIOR,
    extra: dict[str, Any] | None = None,
    report_only: bool = False,
) -> dict:
    """Run the cells (a method and a seed each) not already done with ``budget`` on ``tasks``,
    ``cell_fn(*cell_args(method, seed, threads))`` each writing ``OUT/STEM/cells/<cell>.json``,
    the longest (VGSD's) first; then write ``OUT/STEM.{json,md,png}`` from all of them
    (``report_only``: run nothing, and write it from the cells there are, naming those missing)."""
    cell_dir = out / stem / "cells"
    cell_dir.mkdir(parents=True, exist_ok=True)
    cells = [(m, s) for m in methods for s in seeds]
    done = [c for c in cells if cell_done(cell_dir / f"{cell_name(*c)}.json", budget, tasks)]
    todo = [] if report_only else [c for c in cells if force or c not in done]
    todo.sort(key=lambda c: c[0] != "vgsd")
    jobs = max(1, min(jobs, len(todo) or 1))
    t0 = time.perf_counter()
    run_pool(
        cell_fn,
        [cell_args(m, s, threads_per_job(jobs, cluster)) for m, s in todo],
        jobs,
        f"{stem} cells",
        quiet,
        name=lambda args: cell_name(args[0], args[1]),
        cluster=cluster,
    )
    found = done if report_only else cells
    if not found:
        raise ValueError(f"{stem}: no cells with this budget in {cell_dir}")
    results = [json.loads((cell_dir / f"{cell_name(*c)}.json").read_text()) for c in found]
    methods = [m for m in methods if any(c[0] == m for c in found)]
    bench = summarise(results, methods, tasks, budget, env=env, prior=prior)
    bench |= {
        "cells_missing": [cell_name(*c) for c in cells if c not in found],
        "wall_seconds_this_call": round(time.perf_counter() - t0, 1),
        "cells_run_this_call": len(todo),
        "jobs": jobs,
        "cell_seconds_total": round(sum(r["seconds"] for r in results), 1),
        "code": sorted({r["code"] for r in results}),
        **(extra or {}),
    }
    atomic_write_text(out / f"{stem}.json", json.dumps(bench, indent=1))
    atomic_write_text(out / f"{stem}.md", markdown(bench))
    plot_bench(out / f"{stem}.png", bench)
    return bench

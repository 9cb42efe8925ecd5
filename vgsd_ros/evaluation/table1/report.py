"""Table 1's report from its cells: mean ± std over seeds, markdown, JSON and the figures."""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vgsd_ros.evaluation.comparison import prior_bag
from vgsd_ros.evaluation.table1.cells import ABLATIONS, FINETUNE_DIST, FINETUNE_TASK, METHODS, Cell


@functools.lru_cache(maxsize=None)
def _mode_paths(dist: str) -> dict[str, np.ndarray]:
    """The mean path of each mode of prior ``dist``, read once however many cells re-score on it."""
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.evaluation.metrics import mode_mean_paths

    prior = read_prior(prior_bag(dist), topic="joint_states")
    return mode_mean_paths(prior.episodes, prior.labels)


def rescored(result: dict, cell_dir: Path) -> dict:
    """``result`` (a cell) scored with the thresholds of evaluation.metrics as they are now, from the
    rollouts its .npz kept (each skill's intrinsic reward as it was): a cell scored before the
    thresholds last changed then counts as its training earned under today's rules, not those
    of its day. Unchanged where the thresholds are the same or the cell kept no rollouts."""
    from vgsd_ros.evaluation import metrics as mt

    m = result.get("metrics")
    f = cell_dir / f"{Cell(**result['cell']).name}.npz"
    now = {
        "path_threshold_m": mt.PATH_THRESHOLD,
        "end_threshold_m": mt.END_THRESHOLD,
        "timed_threshold_m": mt.TIMED_THRESHOLD,
    }
    if m is None or all(m.get(k) == v for k, v in now.items()) or not f.exists():
        return result
    modes = _mode_paths(result["cell"]["dist"])
    paths = {int(z): list(v.astype(np.float64)) for z, v in np.load(f).items()}
    rewards = {
        s["skill"]: [s["mean_intrinsic_reward"]] for s in m["skills"] if s.get("mean_intrinsic_reward") is not None
    }
    return result | {"metrics": mt.evaluate_skills(paths, modes, rewards), "scored_before": {k: m.get(k) for k in now}}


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
                "path_distance": _mean_std(
                    [float(np.mean([v["best_path_distance"] for v in r["metrics"]["modes"].values()])) for r in rs]
                ),
                "modes_reproduced": [sum(bool(v["skills"]) for v in r["metrics"]["modes"].values()) for r in rs],
                "modes": len(next(iter(rs))["metrics"]["modes"]) if rs else None,
                "seconds": _mean_std([r["seconds"] for r in rs]),
            }
    finetune = {}
    for r in results:
        if "finetune" in r:
            finetune.setdefault(r["cell"]["method"], []).append({"seed": r["cell"]["seed"], **r["finetune"]})
    return {
        "methods": list(methods),
        "distributions": list(dists),
        "seeds": list(seeds),
        "rows": rows,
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
            lines.append(
                f"- {m}: "
                + "; ".join(
                    f"{d} {rows[m][d]['modes_reproduced']} of {rows[m][d]['modes']}"
                    for d in dists
                    if rows[m][d]["modes"]
                )
            )
        lines.append("")
    ft = table["finetune"]
    if ft["runs"]:
        lines.extend(
            [
                f"## finetuning on `{ft['task']}` (prior {ft['dist']}): steps to a success rate of 0.8",
                "",
                "| start from | steps to 0.8 success, per seed | final success rate |",
                "|---|---|---|",
            ]
        )
        for m, runs in ft["runs"].items():
            steps = ", ".join("never" if r["steps_to_success"] is None else str(r["steps_to_success"]) for r in runs)
            final = _fmt(_mean_std([r["curve"][-1][1] for r in runs]))
            lines.append(f"| {m} | {steps} | {final} |")
        lines.append("")
    if table.get("cells_missing"):
        lines.append(f"Not run yet ({len(table['cells_missing'])} cells): {', '.join(table['cells_missing'])}.\n")
    lines.append(
        f"Cells: {table['cell_seconds_total']:.0f} s of compute in all; this call ran "
        f"{table['cells_run_this_call']} of them in {table['wall_seconds_this_call']:.0f} s wall with "
        f"{table['jobs']} jobs."
    )
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, table: dict, results: list[dict], cell_dir: Path) -> None:
    from vgsd_ros.data.atomic import atomic_write_text
    from vgsd_ros.evaluation.plots import plot_finetune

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
            plot_trajectories(
                None, prior, paths, title=f"{m} · {d}" + (f"\ncoverage {cov['mean']:.2f}" if cov else ""), ax=ax
            )
            if not f.exists():  # say so, rather than an empty panel that reads as skills that went nowhere
                ax.text(
                    0,
                    0,
                    "not run",
                    ha="center",
                    va="center",
                    fontsize=9,
                    color="0.3",
                    bbox={"facecolor": "white", "edgecolor": "none"},
                )
            ax.set_xticks([-1, 0, 1])  # the walls and the start: enough to read where a path ends
            ax.set_yticks([-1, 0, 1])
            ax.tick_params(labelsize=7)
    fig.suptitle(f"Rollouts per skill (seed {seed}; grey: prior data)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / len(methods)))
    fig.savefig(path, dpi=90)
    plt.close(fig)

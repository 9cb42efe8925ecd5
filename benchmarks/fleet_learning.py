"""What the learner achieves from a fleet against one robot, with the same env steps (PointMass).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/fleet_learning.py --pretrained 'runs/fleet_learning/pre_s{seed}' \\
        --seeds 0,1,2 --robots 1,2 --steps 30000 --work runs/fleet_learning --out results/fleet_learning.json

For each seed and number of robots: ``vgsd fleet`` (every sim in lockstep, the learner in
trainer_node) on a copy of the seed's pretrained run for ``--steps`` env steps in all, then
``vgsd eval``: the prior's modes the skills reproduce (coverage) and how consistently. A cell
already done (its eval's metrics.json) is read back, so the script continues where it stopped.
Writes ``--out`` (JSON) and the same name with .md (a table).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def cell(pretrained: Path, robots: int, steps: int, work: Path, seed: int) -> dict:
    from vgsd_ros.fleet import run_fleet
    from vgsd_ros.pipeline import eval_run

    out = work / f"robots_{robots}_s{seed}"
    metrics_file = out / "eval" / "metrics.json"
    if not metrics_file.exists():
        # the fleet's skill and episode draws follow the run's seed: each seed its own pretraining
        report = run_fleet(robots, pretrained, out, steps, quiet=True)
        eval_run(out / "run", out / "eval", quiet=True)
        (out / "cell.json").write_text(json.dumps(report, indent=2))
    report = json.loads((out / "cell.json").read_text())
    metrics = json.loads(metrics_file.read_text())
    return {
        "robots": robots,
        "seed": seed,
        "coverage": metrics["coverage"],
        "consistency": round(metrics["consistency"], 3),
        "modes": {m: v["skills"] for m, v in metrics["modes"].items()},
        "env_steps": report["env_steps"],
        "env_steps_by_robot": report["env_steps_by_robot"],
        "learner_env_steps_per_s": report["learner_env_steps_per_s"],
        "wall_seconds": report["wall_seconds"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pretrained", required=True, help="the pretrained run of each seed, with {seed}")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--robots", default="1,2")
    ap.add_argument("--steps", type=int, default=30000)
    ap.add_argument("--work", default="runs/fleet_learning")
    ap.add_argument("--out", default="results/fleet_learning.json")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    seeds = [int(s) for s in args.seeds.split(",")]
    fleets = [int(n) for n in args.robots.split(",")]
    cells = [
        cell(Path(args.pretrained.format(seed=s)), n, args.steps, Path(args.work), s) for s in seeds for n in fleets
    ]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = {
        str(n): {
            "coverage_by_seed": [c["coverage"] for c in cells if c["robots"] == n],
            "mean_coverage": round(sum(c["coverage"] for c in cells if c["robots"] == n) / len(seeds), 3),
            "learner_env_steps_per_s_by_seed": [c["learner_env_steps_per_s"] for c in cells if c["robots"] == n],
        }
        for n in fleets
    }
    out.write_text(json.dumps({"steps": args.steps, "seeds": seeds, "by_robots": summary, "cells": cells}, indent=2))
    lines = [
        f"PointMass (cardinal prior), {args.steps} env steps in all per run, `benchmarks/fleet_learning.py`",
        "",
        "| robots | coverage by seed | mean | learner env steps/s by seed |",
        "|---|---|---|---|",
    ]
    for n in fleets:
        s = summary[str(n)]
        lines.append(
            f"| {n} | {', '.join(f'{c:.2f}' for c in s['coverage_by_seed'])} | {s['mean_coverage']:.2f} | "
            f"{', '.join(f'{r:.0f}' for r in s['learner_env_steps_per_s_by_seed'])} |"
        )
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The shipped kitchen settings on several seeds: phase 1, phase 2 and the evaluation of each.

    MUJOCO_GL=egl .venv/bin/python probes/kitchen_seeds.py [--work runs/kitchen_seeds] [--seeds 0,1,2] \
        [--set KEY=VALUE ...]

For each seed S, in WORK/seed_S: `vgsd pretrain --config config/kitchen.yaml --prior
bags/kitchen_prior --set seed=S`, `vgsd train` (the settings' train_steps), `vgsd eval
--episodes-per-skill 5`; a step whose output is already there is not run again, so a stopped
probe continues. `--set` goes to `vgsd train`. Prints each seed's tasks by their own skill and
writes WORK/seeds.json (per seed: the tasks, each skill's success rates, phase 2's seconds).
About 9 minutes a seed on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def run_seed(
    work: Path,
    seed: int,
    train_set: list[str],
    pretrain_set: list[str] = (),
    episodes_per_skill: int = 5,
    prior: Path = ROOT / "bags/kitchen_prior",
    train_args: tuple[str, ...] = (),
) -> dict:
    from vgsd_ros.cli import main

    run = work / f"seed_{seed}"
    if not (run / "model.pt").exists():
        assert (
            main(
                [
                    "pretrain",
                    "--config",
                    str(ROOT / "config/kitchen.yaml"),
                    "--prior",
                    str(prior),
                    "--out",
                    str(run),
                    "--quiet",
                    "--set",
                    f"seed={seed}",
                    *[a for kv in pretrain_set for a in ("--set", kv)],
                ]
            )
            == 0
        )
    meta = json.loads((run / "run.json").read_text())
    if meta["phase"] != "train":
        assert (
            main(["train", "--run", str(run), "--quiet", *[a for kv in train_set for a in ("--set", kv)], *train_args])
            == 0
        )
        meta = json.loads((run / "run.json").read_text())
    metrics_file = run / "eval" / "metrics.json"
    if not metrics_file.exists():
        assert (
            main(
                ["eval", "--run", str(run), "--out", str(run / "eval"), "--episodes-per-skill", str(episodes_per_skill)]
            )
            == 0
        )
    metrics = json.loads(metrics_file.read_text())
    return {
        "seed": seed,
        "tasks_with_own_skill": metrics["tasks_with_own_skill"],
        "task_skill": metrics["task_skill"],
        "success_rate": {s["skill"]: {t: r for t, r in s["success_rate"].items() if r > 0} for s in metrics["skills"]},
        "train_seconds": meta.get("train_seconds"),
        "env_steps": meta.get("env_steps"),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", type=Path, default=ROOT / "runs/kitchen_seeds")
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--set", action="append", default=[], help="a phase-2 setting for vgsd train, KEY=VALUE")
    p.add_argument("--pretrain-set", action="append", default=[], help="a phase-1 setting for vgsd pretrain, KEY=VALUE")
    p.add_argument("--episodes-per-skill", type=int, default=5, help="vgsd eval's rollouts a skill (R3M's rule: 5)")
    p.add_argument("--prior", type=Path, default=ROOT / "bags/kitchen_prior")
    p.add_argument("--actor", default="auto", help="vgsd train --actor: auto, process or inline")
    args = p.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    rows = [
        run_seed(
            args.work, int(s), args.set, args.pretrain_set, args.episodes_per_skill, args.prior, ("--actor", args.actor)
        )
        for s in args.seeds.split(",")
    ]
    for r in rows:
        rates = "; ".join(
            f"{z}: " + ", ".join(f"{t} {v:.1f}" for t, v in tasks.items())
            for z, tasks in r["success_rate"].items()
            if tasks
        )
        print(
            f"seed {r['seed']}: {r['tasks_with_own_skill']} of 6 tasks by their own skill {r['task_skill']}  "
            f"(successes: {rates or 'none'}; phase 2 {r['train_seconds']} s)"
        )
    counts = [r["tasks_with_own_skill"] for r in rows]
    print(f"mean {sum(counts) / len(counts):.2f} of 6, lowest {min(counts)}")
    (args.work / "seeds.json").write_text(
        json.dumps(
            {"settings": args.set, "seeds": rows, "mean": sum(counts) / len(counts), "lowest": min(counts)}, indent=1
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

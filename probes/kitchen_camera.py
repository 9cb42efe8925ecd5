"""Skills from video through a camera that is not the robot's: `vgsd skills` on unseen expert video
seen through moved, recoloured and re-exposed cameras.

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_camera.py \\
        [--work runs/kitchen_camera] [--run RUN ...] [--pretrain NAME[:K=V,...] ...] [--seeds 0]

Records the unseen expert episodes (seeds 100-104 of each task, video topics only, raw Image in
sqlite3) once as the robot's camera sees them and once through each of ``LOOKS`` (each kind of
change alone at several sizes, and combined), then reports for each run — given with ``--run``,
or pretrained here with ``vgsd pretrain --config config/kitchen.yaml --prior bags/kitchen_prior``
and the settings after NAME (``--pretrain aug:augment_views=8``; ``--seeds`` seeds of each) —
the purity and the tasks on a skill of their own on every one of them. Writes WORK/camera.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: name → `vgsd prior kitchen` options of the camera the test video comes through (``--opt=VALUE``
#: where a value may start with a minus)
LOOKS: dict[str, list[str]] = {
    "same": [],
    "shift_1_0": ["--pixel-shift=1,0"],
    "shift_0_1": ["--pixel-shift=0,1"],
    "shift_-2_1": ["--pixel-shift=-2,1"],
    "shift_3_-2": ["--pixel-shift=3,-2"],
    "warm": ["--colour-gain", "1.1,1.0,0.9"],
    "cool": ["--colour-gain", "0.92,1.0,1.1"],
    "dark": ["--exposure", "0.8"],
    "bright": ["--exposure", "1.2"],
    "turned_1deg": ["--view-offset=1,-1"],
    "shift_warm_dark": ["--pixel-shift=2,1", "--colour-gain", "1.08,1.0,0.92", "--exposure", "0.9"],
    "turned_cool_bright": ["--view-offset=-1.5,0.5", "--colour-gain", "0.94,1.0,1.06", "--exposure", "1.1"],
}


def record_looks(
    work: Path, looks: dict[str, list[str]], episodes: int = 5, tasks: str = "all", steps: list[str] = ()
) -> dict[str, Path]:
    from vgsd_ros.cli import main

    bags = {}
    for name, options in looks.items():
        bags[name] = work / "video" / name
        if not bags[name].exists():
            main(
                ["prior", "kitchen", "--tasks", tasks, "--episodes", str(episodes), "--seed", "100", "--video-only"]
                + ["--storage", "sqlite3", *steps, *options, "--out", str(bags[name])]
            )
    return bags


def skills_on(run: Path, bags: dict[str, Path]) -> dict[str, dict]:
    """`vgsd skills` on each bag, without and with ``--centre-video``."""
    from vgsd_ros.pipeline import skills_run

    out = {}
    for name, bag in bags.items():
        report = skills_run(run, [bag])
        own = len(report["own_skill"])
        centred = skills_run(run, [bag], centre_video=True)
        out[name] = {
            "purity": report["purity"],
            "own_skill": own,
            "centred_purity": centred["purity"],
            "centred_own_skill": len(centred["own_skill"]),
        }
        print(
            f"{run}: {name:20s} purity {report['purity']:.2f}, {own} of 6 on their own; per-video centred "
            f"{centred['purity']:.2f}, {len(centred['own_skill'])}",
            flush=True,
        )
    return out


def pretrained(work: Path, spec: str, seed: int) -> Path:
    from vgsd_ros.cli import main

    name, _, sets = spec.partition(":")
    run = work / "runs" / f"{name}_s{seed}"
    if not (run / "model.pt").exists():
        options = [f"seed={seed}"] + [s for s in sets.split(",") if s]
        main(
            ["pretrain", "--config", str(ROOT / "config/kitchen.yaml"), "--prior", str(ROOT / "bags/kitchen_prior")]
            + ["--out", str(run), "--force"]
            + [a for s in options for a in ("--set", s)]
        )
    return run


def markdown_table(results: dict[str, dict], groups: list[str]) -> str:
    """Per look, per group of runs: the tasks on a skill of their own of each run, without and
    with ``--centre-video``, and the lowest purity."""
    named = [(g.split("=", 1)[0], g.split("=", 1)[1].split(",")) for g in groups]
    head = "| look | " + " | ".join(f"{n}: own skill | {n}, centred" for n, _ in named) + " |"
    lines = [head, "|---|" + "---|---|" * len(named)]
    for look in LOOKS:
        cells = []
        for _, runs in named:
            rows = [results[r][look] for r in runs if look in results.get(r, {})]
            if not rows:
                cells += ["", ""]
                continue
            for key in ("", "centred_"):
                counts = ", ".join(str(r[f"{key}own_skill"]) for r in rows)
                cells.append(f"{counts} (purity ≥ {min(r[f'{key}purity'] for r in rows):.2f})")
        lines.append(f"| {look} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "runs/kitchen_camera")
    ap.add_argument("--run", action="append", default=[], type=Path)
    ap.add_argument("--pretrain", action="append", default=[])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--looks", default=",".join(LOOKS), help="comma-separated names of LOOKS")
    ap.add_argument("--episodes", type=int, default=5, help="unseen episodes of each task")
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--steps", type=int, help="control steps an episode (default: each task's own)")
    ap.add_argument(
        "--table",
        action="append",
        default=[],
        metavar="NAME=RUN,RUN,...",
        help="print a markdown table of camera.json: per look, each group's tasks on a skill of their own per run",
    )
    args = ap.parse_args()
    if args.table:
        print(markdown_table(json.loads((args.work / "camera.json").read_text()), args.table))
        return
    steps = ["--steps", str(args.steps)] if args.steps else []
    bags = record_looks(args.work, {k: LOOKS[k] for k in args.looks.split(",")}, args.episodes, args.tasks, steps)
    out_path = args.work / "camera.json"
    results = json.loads(out_path.read_text()) if out_path.exists() else {}
    seeds = [int(s) for s in args.seeds.split(",")]
    runs = list(args.run) + [pretrained(args.work, spec, s) for spec in args.pretrain for s in seeds]
    for run in runs:
        results[str(run)] = skills_on(run, bags)
        out_path.write_text(json.dumps(results, indent=1))
    for run, rows in results.items():
        cells = ", ".join(f"{k} {v['purity']:.2f}/{v['own_skill']} ({v['centred_own_skill']})" for k, v in rows.items())
        print(f"{run}: {cells}")


if __name__ == "__main__":
    main()

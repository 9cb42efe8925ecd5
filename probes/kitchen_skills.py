"""Skills from kitchen video: which encoder settings give one skill per task, on episodes never seen.

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_skills.py [--work runs/kitchen_skills_bench]

Records the unseen expert episodes (seeds 100-104 of each task, video topics only) twice, as raw
sensor_msgs/Image in sqlite3 and as the JPEG CompressedImage of the shipped prior; measures how far
JPEG compression moves the encoder's features at each frame size (against the spread of the
features); then, for each variant of the settings, `vgsd pretrain --config config/kitchen.yaml`
on bags/kitchen_prior and `vgsd skills` on the prior and on both unseen bags. Writes
probes/kitchen_skills.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: name → settings over config/kitchen.yaml's
VARIANTS = {
    "default": {},
    "84px": {"encoder_size": 0},
    "84px_all_features": {"encoder_size": 0, "feature_dim": 0, "obs_scaling": "per_dimension"},
    "all_features": {"feature_dim": 0, "obs_scaling": "per_dimension"},
    "pointmass_gap": {"skill_gap": 7.0},
}


def unseen_bags(work: Path, tasks: str = "all", episodes: int = 5) -> dict[str, Path]:
    from vgsd_ros.cli import main

    bags = {"unseen_raw": work / "unseen_raw", "unseen_jpeg": work / "unseen_jpeg"}
    common = ["prior", "kitchen", "--tasks", tasks, "--episodes", str(episodes), "--seed", "100", "--video-only"]
    if not bags["unseen_raw"].exists():
        main([*common, "--storage", "sqlite3", "--out", str(bags["unseen_raw"])])
    if not bags["unseen_jpeg"].exists():
        main([*common, "--compressed", "jpeg", "--out", str(bags["unseen_jpeg"])])
    return bags


def compression_shift(bags: dict[str, Path], sizes: list[int]) -> dict[str, dict[str, float]]:
    """Mean feature distance between each raw frame and its JPEG copy, over the mean distance of
    the features from their mean (the prior's spread), per encoder input size."""
    import numpy as np

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.learning.encoders import load_encoder

    raw = np.concatenate(read_prior(bags["unseen_raw"], topic="camera/image_raw").episodes)
    jpeg = np.concatenate(read_prior(bags["unseen_jpeg"], topic="camera/image_raw").episodes)
    out = {}
    for size in sizes:
        enc = load_encoder("efficientnet-lite0", size)
        fr, fj = enc(raw), enc(jpeg)
        shift = float(np.linalg.norm(fr - fj, axis=1).mean())
        spread = float(np.linalg.norm(fr - fr.mean(0), axis=1).mean())
        out[str(size or raw.shape[1])] = {
            "shift": round(shift, 3),
            "spread": round(spread, 3),
            "ratio": round(shift / spread, 3),
        }
        print(
            f"frames at {size or raw.shape[1]} px: JPEG moves features {shift:.2f}, spread {spread:.2f}, ratio "
            f"{shift / spread:.2f}",
            flush=True,
        )
    return out


def gap_ratios(run: Path, prior: Path) -> dict[str, list[float]]:
    """The skill-merge gap (``skill_gaps.gap_ratio``) on the run's observations of the prior:
    between every two tasks, and between the two halves of each task's episodes (what a split
    of one behaviour looks like), from which ``skill_gap`` is chosen."""
    import numpy as np

    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio
    from vgsd_ros.pipeline import observed_prior

    agent, _ = load_checkpoint(run)
    data = observed_prior(agent.cfg, run, [prior])
    dist = episode_distances(data.episodes)
    labels = np.array(data.labels)
    tasks = {t: np.flatnonzero(labels == t) for t in sorted(set(labels))}
    # None: a group of one episode has no spacing of its own to measure the gap by
    between = [gap_ratio(dist, tasks[a], tasks[b]) for a in tasks for b in tasks if a < b]
    between = sorted(round(r, 2) for r in between if r is not None)
    halves = [gap_ratio(dist, g[: len(g) // 2], g[len(g) // 2 :]) for g in tasks.values()]
    halves = sorted(round(r, 2) for r in halves if r is not None)
    return {"between_tasks": between, "halves_of_a_task": halves}


def main() -> int:
    import torch

    from vgsd_ros.learning.config import load_config
    from vgsd_ros.pipeline import pretrain_run, skills_run

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=str(ROOT / "runs/kitchen_skills_bench"))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--out", default=str(ROOT / "probes/kitchen_skills.json"))
    ap.add_argument("--gaps", help="print the gap ratios of this run on the prior, and do nothing else")
    ap.add_argument("--prior", type=Path, default=ROOT / "bags/kitchen_prior")
    ap.add_argument("--tasks", default="all", help="the unseen episodes' tasks, comma-separated")
    ap.add_argument("--unseen-episodes", type=int, default=5, help="unseen episodes a task")
    ap.add_argument("--set", action="append", default=[], help="a setting over every variant's, KEY=VALUE")
    args = ap.parse_args()
    prior = args.prior
    if args.gaps:
        print(json.dumps(gap_ratios(Path(args.gaps), prior)))
        return 0
    from vgsd_ros.cli import parse_overrides

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    bags = unseen_bags(work, args.tasks, args.unseen_episodes)
    report = {"compression_shift": compression_shift(bags, [0, 56, 42]), "variants": {}}
    os.environ["VGSD_CACHE_DIR"] = str(work / "cache")  # the encoded priors of this probe's work only
    for name in args.variants.split(","):
        settings = VARIANTS[name] | parse_overrides(args.set)
        cfg = load_config(ROOT / "config/kitchen.yaml", settings)
        t = time.perf_counter()
        run = pretrain_run(cfg, [prior], work / name, quiet=True, force=True)
        seconds = time.perf_counter() - t
        result = {
            "settings": VARIANTS[name],
            "pretrain_seconds": round(seconds, 1),
            "gap_ratios": gap_ratios(run, prior),
        }
        for label, bag in (("prior", prior), *bags.items()):
            r = skills_run(run, [bag])
            result[label] = {
                "purity": round(r["purity"], 3),
                "own_skill": len(r["own_skill"]),
                "tasks": {t: v["skill"] for t, v in r["tasks"].items()},
            }
        report["variants"][name] = result
        own = {k: f"{result[k]['own_skill']}/{len(result[k]['tasks'])}" for k in ("prior", *bags)}
        print(
            f"{name:20s} "
            + "  ".join(f"{k}: purity {result[k]['purity']:.2f}, {own[k]} own" for k in ("prior", *bags))
            + f"  ({seconds:.0f} s)",
            flush=True,
        )
        Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

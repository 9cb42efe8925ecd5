"""Success rate of each scripted Franka Kitchen expert over seeds 0..N-1 (default 50).

    MUJOCO_GL=egl .venv/bin/python probes/kitchen_experts.py [--seeds 50] [--tasks a,b]

An episode succeeds when the task's object joint is within its tolerance of the goal on more
than five steps (R3M's rule). Writes probes/kitchen_experts.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from vgsd_ros.data.kitchen_experts import rollout_kitchen_expert
    from vgsd_ros.envs.kitchen import TASKS, Kitchen

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--out", default=str(ROOT / "probes/kitchen_experts.json"))
    args = ap.parse_args()
    env = Kitchen()
    report = {}
    for task in args.tasks.split(","):
        t = time.perf_counter()
        wins = sum(bool(rollout_kitchen_expert(env, task, seed)["success"]) for seed in range(args.seeds))
        report[task] = {"successes": wins, "seeds": args.seeds, "rate": round(wins / args.seeds, 3)}
        print(f"{task:12s} {wins}/{args.seeds} ({wins / args.seeds:.0%})  {time.perf_counter() - t:.0f} s", flush=True)
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

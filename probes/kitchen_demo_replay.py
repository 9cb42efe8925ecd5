"""Are the commands phase 2 reads from a kitchen prior's joints ones that do its tasks? Each prior
episode's commands (``Kitchen.commands_between`` on its joint readings, what phase 2's
demonstrations carry) are replayed open loop from that episode's first joint reading, and the
episode's task is scored as evaluation scores it (R3M's rule on the task's own steps).

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_demo_replay.py [BAG] \
        [--episodes N] [--out FILE.json]

BAG defaults to bags/kitchen_prior; ``--episodes`` keeps the first N episodes of each task. The
episode markers' task names are read here to score (phase 2 never reads them). Prints per task
the replays that succeed and the largest joint error against the recording.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def replay(env, joints: np.ndarray, task) -> tuple[bool, float]:
    """Replay ``joints``' commands from its first reading: (the task succeeded, the largest arm joint error)."""
    commands = env.commands_between(joints)
    env.start_at(joints[0])
    solved, error = 0, 0.0
    for t, a in enumerate(commands):
        q = env.step(a)
        error = max(error, float(np.abs(q[:7] - joints[t + 1, :7]).max()))
        solved += t < task.episode_length and env.task_solved(task.name)
    return solved > 5, error


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bag", nargs="?", type=Path, default=ROOT / "bags/kitchen_prior")
    p.add_argument("--episodes", type=int, default=0, help="the first N episodes of each task (0: all)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.envs.kitchen import ROBOT_JOINTS, Kitchen, task_by_name

    prior = read_prior(args.bag, joint_names=list(ROBOT_JOINTS))
    env = Kitchen()
    results: dict[str, dict] = {}
    for joints, label in zip(prior.episodes, prior.labels):
        row = results.setdefault(label, {"episodes": 0, "succeeded": 0, "max_joint_error_rad": 0.0})
        if args.episodes and row["episodes"] >= args.episodes:
            continue
        ok, error = replay(env, np.asarray(joints, dtype=np.float64), task_by_name(label))
        row["episodes"] += 1
        row["succeeded"] += ok
        row["max_joint_error_rad"] = round(max(row["max_joint_error_rad"], error), 3)
    for task, row in results.items():
        print(
            f"{task:12s} {row['succeeded']} of {row['episodes']} replays succeed; "
            f"largest joint error {row['max_joint_error_rad']:.3f} rad"
        )
    total = sum(r["succeeded"] for r in results.values())
    print(f"all: {total} of {sum(r['episodes'] for r in results.values())}")
    if args.out:
        args.out.write_text(json.dumps({"bag": str(args.bag), "tasks": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

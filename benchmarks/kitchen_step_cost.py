"""What one kitchen environment step costs a video run's phase 2: physics, rendering, encoding.

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python benchmarks/kitchen_step_cost.py [--run RUN] [--steps 200]

RUN is a run pretrained on kitchen video (default: one pretrained here for 50 steps, which is
enough for the cost: the encoder and projection are what a step runs). Random actions, the
camera at 84 × 84 as the prior was recorded. Writes benchmarks/kitchen_step_cost.json.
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
    import numpy as np
    import torch

    from vgsd_ros.envs.kitchen import Kitchen
    from vgsd_ros.learning.camera_env import CameraEnv
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.learning.frame_features import FrameObserver
    from vgsd_ros.pipeline import pretrain_run

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default=str(ROOT / "runs/kitchen_step_cost"))
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/kitchen_step_cost.json"))
    args = ap.parse_args()
    run = Path(args.run)
    if not (run / "model.pt").exists():
        pretrain_run(
            load_config(ROOT / "config/kitchen.yaml", {"pretrain_steps": 50}),
            [ROOT / "bags/kitchen_prior"],
            run,
            quiet=True,
        )
    agent, _ = load_checkpoint(run)
    env = CameraEnv(Kitchen(), FrameObserver.for_run(run, agent.cfg))
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(5):  # warm-up: the renderer's first frames and torch's first calls
        env.step(rng.uniform(-1, 1, 9))
    env.seconds = dict.fromkeys(env.seconds, 0.0)
    t0 = time.perf_counter()
    for i in range(args.steps):
        if i and i % env.episode_length == 0:
            env.reset(seed=i)
        obs = env.step(rng.uniform(-1, 1, 9))
    wall = time.perf_counter() - t0
    split = {k: round(v / args.steps * 1e3, 2) for k, v in env.seconds.items()}
    report = {
        "run": str(run),
        "steps": args.steps,
        "image": [env.width, env.height],
        "observation_dim": int(obs.size),
        "encoder": env.observer.encoder.identity,
        "ms_per_step": split,
        "env_steps_per_second": round(args.steps / wall, 2),
    }
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

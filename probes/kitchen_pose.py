"""Can the robot read its own joints off its camera well enough to label a video-only prior?

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_pose.py [--frames 12000] \
        [--epochs 15] [--objects random|closed] [--prior bags/kitchen_prior] [--out FILE.json]

The robot's own play: ``--frames`` postures drawn uniformly round its start posture (each arm
joint within ``SPREAD`` rad, clipped to its range; the fingers anywhere), the cabinet's doors, the
knobs and the microwave left closed or (``--objects random``) each moved to a random place in its
range half the time, seen through its camera at the prior's frame size and coded as the prior's
frames are (``bag_reader.frame_codec``: JPEG q90 for the shipped one). A small CNN (four
convolutions, shifts of up to 2 px as pixel-based RL augments) regresses the 9 joint readings
from the frame. Reported every 3 epochs: the mean
absolute error per joint on a tenth of the play held out, and on every frame of ``--prior``
against the joints that bag recorded — read here to score, never to train (a video-only prior
has none). The demonstrations' commands need the arm's joints to about 0.08 rad (docs/kitchen.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vgsd_ros.data.bag_reader import frame_codec, read_prior  # noqa: E402
from vgsd_ros.envs.kitchen import OBJECT_JOINTS, Kitchen  # noqa: E402
from vgsd_ros.learning.frame_features import coded_like_the_prior  # noqa: E402
from vgsd_ros.learning.nets import adam  # noqa: E402

SPREAD = np.array([2.2, 1.2, 2.0, 1.4, 2.0, 1.4, 2.2])  # rad each arm joint is drawn within
SIZE = 84


class PoseNet(nn.Module):
    """84 × 84 RGB frame → 9 standardised joint positions."""

    def __init__(self) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 32, 5, 2), nn.ReLU(), nn.Conv2d(32, 64, 3, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten(),
        )  # fmt: skip
        self.head = nn.Sequential(nn.Linear(64 * 15 * 15, 256), nn.ReLU(), nn.Linear(256, 9))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv(frames.permute(0, 3, 1, 2).float() / 255 - 0.5))


def play_frames(n: int, objects: str, codec: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` frames of random postures of the robot's own, coded by ``codec``, and the joint
    readings beside them."""
    import mujoco

    env = Kitchen(lean_geometry=True, fast_render=True)
    home = env.model.key_qpos[0][env.robot_qpos].copy()
    ids = [mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in OBJECT_JOINTS]
    frames, joints = np.empty((n, SIZE, SIZE, 3), np.uint8), np.empty((n, 9), np.float32)
    for i in range(n):
        q = home.copy()
        q[:7] += rng.uniform(-1.0, 1.0, 7) * SPREAD
        q[7:] = rng.uniform(0.0, 0.04, 2)
        env.start_at(q)
        if objects == "random":
            for j in ids:
                low, high = env.model.jnt_range[j]
                if high > low and rng.random() < 0.5:
                    env.data.qpos[env.model.jnt_qposadr[j]] = rng.uniform(low, high)
            mujoco.mj_forward(env.model, env.data)
        frames[i], joints[i] = env.render(SIZE, SIZE), env.joint_positions()
    return coded_like_the_prior(frames, codec), joints


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=12000)
    p.add_argument("--epochs", type=int, default=15)
    p.add_argument("--objects", choices=("random", "closed"), default="random")
    p.add_argument("--prior", type=Path, default=ROOT / "bags/kitchen_prior")
    p.add_argument("--out", type=Path, default=ROOT / "probes/kitchen_pose.json")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    video = read_prior(args.prior, topic="camera/image_raw")
    recorded = read_prior(args.prior, topic="joint_states", joint_names=Kitchen.joint_names)  # to score only
    t0 = time.time()
    X, Y = play_frames(args.frames, args.objects, frame_codec(args.prior, "camera/image_raw"), rng)
    print(f"{args.frames} play frames in {time.time() - t0:.0f} s", flush=True)
    PX, PY = np.concatenate(video.episodes), np.concatenate(recorded.episodes).astype(np.float32)
    net, mean, std = PoseNet(), Y.mean(0), Y.std(0) + 1e-3
    opt = adam(net.parameters(), 1e-3)
    held = max(args.frames // 10, 1)
    Xt, Yt = torch.from_numpy(X), torch.from_numpy((Y - mean) / std)

    def error(frames: np.ndarray, truth: np.ndarray) -> list[float]:
        with torch.no_grad():
            pred = torch.cat([net(torch.from_numpy(frames[i : i + 256])) for i in range(0, len(frames), 256)])
        return np.abs(pred.numpy() * std + mean - truth).mean(0).astype(float).round(3).tolist()

    report = {"frames": args.frames, "objects": args.objects, "prior": str(args.prior), "epochs": []}
    t0 = time.time()
    for epoch in range(1, args.epochs + 1):
        order = torch.randperm(args.frames - held) + held
        for b in range(0, len(order), 128):
            idx = order[b : b + 128]
            batch = nn.functional.pad(Xt[idx].permute(0, 3, 1, 2), (2, 2, 2, 2), mode="replicate").permute(0, 2, 3, 1)
            dx, dy = rng.integers(0, 5, 2)
            loss = ((net(batch[:, dy : dy + SIZE, dx : dx + SIZE]) - Yt[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        if epoch % 3 == 0 or epoch == args.epochs:
            row = {"epoch": epoch, "seconds": round(time.time() - t0), "play": error(X[:held], Y[:held])}
            row["prior"] = error(PX, PY)
            report["epochs"].append(row)
            print(
                f"epoch {epoch} ({row['seconds']} s): MAE held-out play {row['play']}, prior {row['prior']}", flush=True
            )
    report["prior_spread"] = PY.std(0).astype(float).round(3).tolist()
    print(f"the prior's own spread (std) {report['prior_spread']}")
    args.out.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()

"""Can the robot read its joints off a video's frame features, from what it sees of itself?

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_joint_reading.py \
        [--run checkpoints/kitchen] [--prior BAG] [--play 6000] [--rounds 0.3,0.2,0.12,0.08,0.05] \
        [--per-round 2500] [--label VIDEO_BAG --labelled OUT_BAG] [--out FILE.json]

A video-only prior has no joint readings to pair its frames with (phase 2's demonstrations need
them to about 0.08 rad, docs/kitchen.md). Here a reader, an MLP from the run's frame features
(the encoder and projection every reader of frames applies) to the 9 joints, learns from the
robot's frames of itself, three ways, each scored on every frame of ``--prior`` against the joints
that bag recorded (read to score only, never to train). The reader, the reaching play and the
re-enactment are phase 2's own (learning/joint_reading.py, ``demo_joints``); this probe scores
them on a bag with joints, where phase 2 cannot:

- ``replay``: the run's own phase-2 replay (its camera's features beside its joints): what a
  reader kept learning on a run's replay reaches once that run's arm goes where the video's does
  (``checkpoints/kitchen`` learnt from the recorded joints, so this is a bound, not a result);
- ``play``: ``--play`` postures of reaching play — gripper targets drawn within the arm's reach in
  front of it, turned at random, solved by damped least squares on the robot's own model, the
  objects moved at random half the time — rendered and encoded;
- ``synthesis``: analysis by synthesis from ``play`` — the reader reads the prior, the robot
  re-enacts each read posture (smoothed along its episode, moved by Gaussian noise of each
  ``--rounds`` rad in turn), sees itself and learns from that; ``--per-round`` postures a round.

``--label VIDEO_BAG`` re-enacts from that bag's frames instead (a video alone: none of its joints is
read, it has none) and ``--labelled OUT_BAG`` writes it again with the last reader's joints beside
each frame: a prior phase 2 takes demonstrations from (``vgsd train`` on a run pretrained on it).
``--reading RUN/joint_reading.npz`` scores what a phase 2 on the video alone (``demo_joints``)
read last, against the joints ``--prior`` (the same episodes, with joints) recorded.
``--keep-replay`` keeps the run's replay in the reader's frames beside play and re-enactments (a
run trained on such a prior: the robot's own phase 2, where it went, teaches the next reader).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vgsd_ros.learning.joint_reading import JointReader, reenacted_postures, saved_readings, smoothed  # noqa: E402


def write_labelled(video: Path, out: Path, joints: list[np.ndarray], stamps: list[np.ndarray], names) -> None:
    """``video``'s messages, and a ``joint_states`` message of ``joints`` at each frame's stamp."""
    from msg_adapters.arrays import array_to_joint_state
    from vgsd_ros.data.bag_reader import bag_messages, open_bag
    from vgsd_ros.data.bag_writer import BagWriter

    reader = open_bag(video)
    with BagWriter(out) as bag:
        for conn, t_ns, raw in bag_messages(reader, reader.connections, video):
            bag.write(conn.topic, reader.deserialize(raw, conn.msgtype), t_ns)
        for q_episode, t_episode in zip(joints, stamps):
            for q, t_ns in zip(q_episode, t_episode):
                bag.write("/joint_states", array_to_joint_state(names, q, bag.types, stamp_ns=int(t_ns)), int(t_ns))
    reader.close()


def main() -> None:
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.prior_demos import first_steps, prior_demo_observations
    from vgsd_ros.pipeline import observed_prior, prior_paths, run_env

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, default=ROOT / "checkpoints/kitchen")
    p.add_argument("--prior", type=Path, default=None, help="the video to read (default: the run's prior)")
    p.add_argument("--play", type=int, default=6000, help="0: the replay's reader alone")
    p.add_argument("--rounds", default="0.3,0.2,0.12,0.08,0.05", help="rad of noise on each round's re-enactments")
    p.add_argument("--per-round", type=int, default=2500)
    p.add_argument("--fit-steps", type=int, default=8000)
    p.add_argument("--keep-replay", action="store_true", help="play and re-enactments add to the replay's frames")
    p.add_argument("--out", type=Path, default=ROOT / "probes/kitchen_joint_reading.json")
    p.add_argument("--label", type=Path, default=None, help="a video-only bag: re-enacted from and labelled")
    p.add_argument("--labelled", type=Path, default=None, help="with --label: the bag written, it and the read joints")
    p.add_argument(
        "--reading",
        type=Path,
        default=None,
        help="a phase-2 run's joint_reading.npz (demo_joints: read) of a video of --prior's episodes: scored alone",
    )
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent, meta = load_checkpoint(args.run)
    env = run_env(agent.cfg, args.run, meta)
    paths = [args.prior] if args.prior else prior_paths(meta, None)
    demos = prior_demo_observations(observed_prior(agent.cfg, args.run, paths), paths, env)
    d = env.feature_dim
    video, recorded = demos[..., :d].reshape(-1, d), demos[..., d:]  # recorded: to score only
    report: dict = {"run": str(args.run), "prior": [str(x) for x in paths], "frames": len(video), "readers": {}}

    # what the reader reads and the robot re-enacts: with --label that bag's frames alone (no joints
    # of it are read), else the scored prior's
    label = observed_prior(agent.cfg, args.run, [args.label]) if args.label else None

    def read_episodes(reader: JointReader) -> list[np.ndarray]:
        return [smoothed(reader(f)[None])[0] for f in label.episodes]

    def score(name: str, reader: JointReader, frames: int) -> list[np.ndarray]:
        """Scores ``reader`` on the prior; returns its readings of each episode it labels."""
        read = smoothed(reader(video).reshape(recorded.shape))
        err = np.abs(read - recorded).reshape(-1, recorded.shape[-1]).mean(0)
        report["readers"][name] = {"trained_on_frames": frames, "mae_per_joint": err.astype(float).round(3).tolist()}
        print(f"{name:14s} {frames:6d} frames  MAE per joint {err.round(3)}  arm {err[:7].mean():.3f} rad", flush=True)
        return read_episodes(reader) if label else list(read)

    if args.reading:  # the readings phase 2 labelled its demonstrations with, as they stood at its last checkpoint
        read = first_steps(saved_readings(args.reading), env.episode_length)
        err = np.abs(read - recorded).reshape(-1, recorded.shape[-1]).mean(0)
        report["readers"]["phase 2"] = {
            "reading": str(args.reading),
            "mae_per_joint": err.astype(float).round(3).tolist(),
        }
        print(f"phase 2's reading  MAE per joint {err.round(3)}  arm {err[:7].mean():.3f} rad", flush=True)
        report["command"] = " ".join(sys.argv)
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        return

    replay = np.load(args.run / "replay.npz")["obs"]
    own = replay.reshape(-1, replay.shape[-1])
    x, q = own[:, :d], own[:, d:]
    reader = JointReader(x, q, args.fit_steps, rng)
    read = score("replay", reader, len(x))
    if args.play:  # 0: the replay's reader alone
        t0 = time.time()
        px, pq = env.seen_at(env.reaching_postures(args.play, rng), rng)
        print(f"{args.play} play frames in {time.time() - t0:.0f} s", flush=True)
        x, q = (np.concatenate([x, px]), np.concatenate([q, pq])) if args.keep_replay else (px, pq)
        reader = JointReader(x, q, args.fit_steps, rng)
        read = score("play", reader, len(x))
        for r, sigma in enumerate(float(s) for s in args.rounds.split(",")):
            nx, nq = env.seen_at(reenacted_postures(np.concatenate(read), args.per_round, sigma, rng), rng)
            x, q = np.concatenate([x, nx]), np.concatenate([q, nq])
            reader = JointReader(x, q, args.fit_steps, rng)
            read = score(f"synthesis {r + 1}", reader, len(x))
    if args.labelled:
        write_labelled(args.label, args.labelled, read, label.stamps_ns, env.joint_names)
        print(f"wrote {args.labelled}: {args.label} and the joints read off its frames", flush=True)
    report["command"] = " ".join(sys.argv)
    args.out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()

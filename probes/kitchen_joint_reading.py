"""Can the robot read its joints off a video's frames, from what it sees of itself?

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_joint_reading.py \
        [--run checkpoints/kitchen] [--prior BAG] [--play 6000] [--rounds 0.3,0.2,0.12] \
        [--per-round 2500] [--fit-steps 3000] [--refine-steps 1000] [--compare-every 5] [--compare-hops 0] \
        [--label VIDEO_BAG --labelled OUT_BAG] \
        [--out FILE.json]

A video-only prior has no joint readings to pair its frames with (phase 2's demonstrations need
them to about 0.08 rad, docs/kitchen.md). Here the reader, a CNN from the robot's camera frames
(coded as the prior's were) to the 9 joints, learns from the robot's frames of itself, and is
scored on every frame of ``--prior`` against the joints that bag recorded (read to score only,
never to train). The reader, the reaching play and the re-enactment are phase 2's own
(learning/joint_reading.py, ``demo_joints``); this probe scores them on a bag with joints, where
phase 2 cannot, after each stage:

- ``play``: ``--play`` postures of reaching play — gripper targets drawn within the arm's reach in
  front of it, turned at random, solved by damped least squares on the robot's own model, the
  objects moved at random half the time — rendered;
- ``synthesis``: analysis by synthesis from ``play`` — the reader reads the prior, the robot
  re-enacts each read posture (smoothed along its episode, moved by Gaussian noise of each
  ``--rounds`` rad in turn), sees itself and the reader goes on learning from all it has seen;
  ``--per-round`` postures a round;
- ``render and compare``: the last reading corrected at every ``--compare-every``-th frame, the
  robot's own rendering at a posture moved until it comes closest to the video's frame (0: none),
  with ``--compare-hops`` basin hops a frame.

``--label VIDEO_BAG`` re-enacts from that bag's frames instead (a video alone: none of its joints is
read, it has none) and ``--labelled OUT_BAG`` writes it again with the last reader's joints beside
each frame: a prior phase 2 takes demonstrations from (``vgsd train`` on a run pretrained on it).
``--reading RUN/joint_reading.npz`` scores what a phase 2 on the video alone (``demo_joints``)
read, against the joints ``--prior`` (the same episodes, with joints) recorded; with
``--compared-out FILE`` also that reading after render and compare, saved to FILE. ``--visibility N``
asks what a frame shows at all: at N of ``--prior``'s frames, how far (``frame_distance``) the
robot's own rendering at the recorded posture moves when the fingers go from shut to open,
against when the first joint moves by 0.02 rad.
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

from vgsd_ros.learning.joint_reading import (  # noqa: E402
    JointReader,
    compared_readings,
    reenacted_postures,
    save_readings,
    saved_readings,
    scored_joints,
    smoothed,
)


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
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.learning.prior_demos import first_steps, prior_demo_observations
    from vgsd_ros.pipeline import observed_prior, prior_paths, run_env

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, default=ROOT / "checkpoints/kitchen")
    p.add_argument("--prior", type=Path, default=None, help="the video to read (default: the run's prior)")
    p.add_argument("--play", type=int, default=6000)
    p.add_argument("--rounds", default="0.3,0.2,0.12", help="rad of noise on each round's re-enactments")
    p.add_argument("--per-round", type=int, default=2500)
    p.add_argument("--fit-steps", type=int, default=3000)
    p.add_argument("--refine-steps", type=int, default=1000)
    p.add_argument("--compare-every", type=int, default=5, help="render and compare at every Nth frame; 0: none")
    p.add_argument("--compare-hops", type=int, default=0, help="render and compare's basin hops a frame")
    p.add_argument("--out", type=Path, default=ROOT / "probes/kitchen_joint_reading.json")
    p.add_argument("--label", type=Path, default=None, help="a video-only bag: re-enacted from and labelled")
    p.add_argument("--labelled", type=Path, default=None, help="with --label: the bag written, it and the read joints")
    p.add_argument(
        "--reading",
        type=Path,
        default=None,
        help="a phase-2 run's joint_reading.npz (demo_joints: read) of a video of --prior's episodes: scored alone",
    )
    p.add_argument(
        "--compared-out", type=Path, default=None, help="with --reading: that reading after render and compare, saved"
    )
    p.add_argument("--visibility", type=int, default=0, help="frames to measure what the fingers change in, alone")
    args = p.parse_args()
    if args.compared_out and args.compare_every <= 0:
        p.error("--compared-out: render and compare needs --compare-every of at least 1")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent, meta = load_checkpoint(args.run)
    env = run_env(agent.cfg, args.run, meta)
    topic = agent.cfg.observation_topic
    paths = [args.prior] if args.prior else prior_paths(meta, None)
    demos = prior_demo_observations(observed_prior(agent.cfg, args.run, paths), paths, env)
    recorded = demos[..., env.feature_dim :]  # to score only
    report: dict = {"run": str(args.run), "prior": [str(x) for x in paths], "frames": int(np.prod(recorded.shape[:2]))}
    report["readers"] = {}

    from vgsd_ros.data.kitchen_experts import KitchenExpert

    kinematics = KitchenExpert(env.env, "light_on", np.random.default_rng(0))  # a kinematic copy of the arm

    def gripper_at(q: np.ndarray) -> np.ndarray:
        return np.stack([kinematics._gripper_pose(kinematics._kin, j[:7])[0] for j in q.reshape(-1, q.shape[-1])])

    true_gripper = gripper_at(recorded)

    def scored(name: str, read: np.ndarray, **about) -> None:
        read = first_steps(list(read), env.episode_length)
        err = np.abs(read - recorded).reshape(-1, recorded.shape[-1]).mean(0)
        # where the gripper is at the read joints against the recorded: what a demonstration's reach misses by
        gripper = float(np.linalg.norm(gripper_at(read) - true_gripper, axis=1).mean())
        report["readers"][name] = about | {"mae_per_joint": err.astype(float).round(3).tolist(), "gripper_m": gripper}
        arm = err[:7].mean()
        print(f"{name:14s} MAE per joint {err.round(3)}  arm {arm:.3f} rad  gripper {gripper:.3f} m", flush=True)

    if args.visibility:  # what the camera shows of the fingers, against a small move of the arm
        from vgsd_ros.learning.joint_reading import frame_distance

        video = read_prior(paths, topic=topic).episodes
        pairs = [(e[t], d[t]) for e, d in zip(video, recorded) for t in range(min(len(e), len(d)))]
        frames, postures = [f for f, _ in pairs], [q for _, q in pairs]
        picked = np.random.default_rng(0).choice(len(frames), size=min(args.visibility, len(frames)), replace=False)
        fingers, arm = [], []
        for i in picked:
            q = postures[i].astype(np.float64)
            shut, wide, moved = q.copy(), q.copy(), q.copy()
            shut[7:], wide[7:] = env.env.joint_low[7:], env.env.joint_high[7:]
            moved[0] += 0.02
            at = env.frame_at(q)[0]
            fingers.append(frame_distance(env.frame_at(shut)[0], env.frame_at(wide)[0]))
            arm.append(frame_distance(at, env.frame_at(moved)[0]))
        report["visibility"] = {
            "frames": len(picked),
            "fingers_shut_to_open": float(np.mean(fingers)),
            "joint1_by_0.02_rad": float(np.mean(arm)),
        }
        print(f"frame distance, fingers shut to open: {np.mean(fingers):.3f}; joint 1 by 0.02 rad: {np.mean(arm):.3f}")
        report["command"] = " ".join(sys.argv)
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        return

    if args.reading:  # the readings phase 2 labelled its demonstrations with
        saved = saved_readings(args.reading)
        scored("phase 2", saved, reading=str(args.reading))
        if args.compared_out:  # that reading corrected by render and compare, as phase 2 would
            video = read_prior(paths, topic=topic).episodes
            read = compared_readings(
                video, saved, env.frame_at, args.compare_every, bar=True, hops=args.compare_hops, rng=rng
            )
            scored("render and compare", read, every=args.compare_every, hops=args.compare_hops)
            save_readings(args.compared_out, read)
        report["command"] = " ".join(sys.argv)
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        return

    prior_frames = read_prior(paths, topic=topic).episodes
    # what the reader reads and the robot re-enacts: with --label that bag's frames alone (no joints
    # of it are read), else the scored prior's
    label = read_prior([args.label], topic=topic) if args.label else None
    episodes = label.episodes if label else prior_frames

    def read_all(reader: JointReader, name: str, frames: int) -> list[np.ndarray]:
        """Scores ``reader`` on the prior; returns its readings of the episodes it re-enacts from."""
        read = [smoothed(reader(f)[None])[0] for f in prior_frames]
        scored(name, read, trained_on_frames=frames)
        return [smoothed(reader(f)[None])[0] for f in episodes] if label else read

    t0 = time.time()
    x, q = env.frames_at(env.reaching_postures(args.play, rng), rng)
    print(f"{args.play} play frames in {time.time() - t0:.0f} s", flush=True)
    reader = JointReader(x, q, args.fit_steps, rng)
    read = read_all(reader, "play", len(x))
    for r, sigma in enumerate(float(s) for s in args.rounds.split(",")):
        nx, nq = env.frames_at(reenacted_postures(np.concatenate(read), args.per_round, sigma, rng), rng)
        x, q = np.concatenate([x, nx]), np.concatenate([q, nq])
        reader.refine(x, q, args.refine_steps)
        read = read_all(reader, f"synthesis {r + 1}", len(x))
    # what phase 2 leaves to the critic: the joints the reader explains little of on postures of its own
    explained = scored_joints(reader, env, args.play, rng)
    report["explained_on_fresh_postures"] = dict(zip(env.joint_names, explained.round(3).tolist()))
    print("share of each joint's variance read on fresh postures:", explained.round(2), flush=True)
    if args.compare_every > 0:

        def compared_all(episodes: list[np.ndarray]) -> list[np.ndarray]:
            read = [smoothed(reader(f)[None])[0] for f in episodes]
            return compared_readings(
                episodes, read, env.frame_at, args.compare_every, bar=True, hops=args.compare_hops, rng=rng
            )

        t0 = time.time()
        prior_read = compared_all(prior_frames)
        scored("render and compare", prior_read, every=args.compare_every, hops=args.compare_hops)
        print(f"render and compare in {time.time() - t0:.0f} s", flush=True)
        read = compared_all(episodes) if label else prior_read
    if args.labelled:
        write_labelled(args.label, args.labelled, read, label.stamps_ns, env.joint_names)
        print(f"wrote {args.labelled}: {args.label} and the joints read off its frames", flush=True)
    report["command"] = " ".join(sys.argv)
    args.out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()

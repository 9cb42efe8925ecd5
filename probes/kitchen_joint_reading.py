"""Can the robot read its joints off a video's frame features, from what it sees of itself?

    OMP_NUM_THREADS=1 MUJOCO_GL=egl .venv/bin/python probes/kitchen_joint_reading.py \
        [--run checkpoints/kitchen] [--prior BAG] [--play 6000] [--rounds 0.3,0.2,0.12,0.08,0.05] \
        [--per-round 2500] [--label VIDEO_BAG --labelled OUT_BAG] [--out FILE.json]

A video-only prior has no joint readings to pair its frames with (phase 2's demonstrations need
them to about 0.08 rad, docs/kitchen.md). Here a reader, an MLP from the run's frame features
(the encoder and projection every reader of frames applies) to the 9 joints, learns from the
robot's frames of itself, three ways, each scored on every frame of ``--prior`` against the joints
that bag recorded (read to score only, never to train):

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

from vgsd_ros.learning.nets import adam, mlp  # noqa: E402

REACH = 0.85  # m from the Panda's shoulder its gripper reaches
SHOULDER_HEIGHT = 0.333  # m above the arm's base
IK_MISS = 0.02  # m: a target the IK misses by more is drawn again


class JointReader:
    """Frame features → joint readings: an MLP on standardised inputs and targets."""

    def __init__(self, features: np.ndarray, joints: np.ndarray, steps: int, rng: np.random.Generator) -> None:
        x, y = torch.as_tensor(features, dtype=torch.float32), torch.as_tensor(joints, dtype=torch.float32)
        self.x_mean, self.x_std = x.mean(0), x.std(0) + 1e-6
        self.y_mean, self.y_std = y.mean(0), y.std(0) + 1e-6
        self.net = mlp(x.shape[1], 512, y.shape[1], layernorm_trunk=False)
        opt = adam(self.net.parameters(), 1e-3)
        xn, yn = (x - self.x_mean) / self.x_std, (y - self.y_mean) / self.y_std
        for _ in range(steps):
            i = torch.as_tensor(rng.integers(len(x), size=256))
            loss = (self.net(xn[i]) - yn[i]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()

    @torch.no_grad()
    def __call__(self, features: np.ndarray) -> np.ndarray:
        x = (torch.as_tensor(features, dtype=torch.float32) - self.x_mean) / self.x_std
        return (self.net(x) * self.y_std + self.y_mean).numpy()


class SelfView:
    """The robot placed at postures, its objects moved at random half the time, seen through the
    run's camera and encoder."""

    def __init__(self, env, rng: np.random.Generator) -> None:
        import mujoco

        from vgsd_ros.envs.kitchen import GRIPPER_SITE, OBJECT_JOINTS

        self.mujoco, self.env, self.k, self.rng = mujoco, env, env.env, rng
        m = self.k.model
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRIPPER_SITE)
        self.objects = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in OBJECT_JOINTS]
        self.home = m.key_qpos[0][self.k.robot_qpos].copy()
        self.kin = mujoco.MjData(m)
        self.kin.qpos[:] = m.key_qpos[0]

    def features(self, postures: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each posture's frame features, and the joints the robot reads there."""
        mj, k, frames, joints = self.mujoco, self.k, [], []
        for q in postures:
            k.start_at(q)
            for j in self.objects:
                low, high = k.model.jnt_range[j]
                if high > low and self.rng.random() < 0.5:
                    k.data.qpos[k.model.jnt_qposadr[j]] = self.rng.uniform(low, high)
            mj.mj_forward(k.model, k.data)
            frames.append(k.render(self.env.width, self.env.height))
            joints.append(k.joint_positions())
        frames = np.stack(frames)
        x = np.concatenate([self.env.observer(frames[i : i + 256]) for i in range(0, len(frames), 256)])
        return x, np.stack(joints).astype(np.float32)

    def _pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.kin.qpos[self.k.robot_qpos[:7]] = q
        self.mujoco.mj_kinematics(self.k.model, self.kin)
        self.mujoco.mj_comPos(self.k.model, self.kin)
        return self.kin.site_xpos[self.site].copy(), self.kin.site_xmat[self.site].reshape(3, 3).copy()

    def reaching_postures(self, n: int) -> np.ndarray:
        """``n`` arm postures whose gripper is at a random point within reach in front of the arm,
        above its base, turned up to 70° in yaw, 45° in pitch and 90° about its own axis."""
        from vgsd_ros.data.kitchen_experts import _axis_angle, _rotation_error, _rz

        m, k, rng = self.k.model, self.k, self.rng
        dofs = k.robot_dofs[:7]
        base = self.k.data.xpos[self.mujoco.mj_name2id(m, self.mujoco.mjtObj.mjOBJ_BODY, "panda0_link0")].copy()
        shoulder = base + [0.0, 0.0, SHOULDER_HEIGHT]
        _, start_rot = self._pose(self.home[:7])
        out = []
        while len(out) < n:
            target = shoulder + rng.uniform(-1.0, 1.0, 3) * REACH
            if np.linalg.norm(target - shoulder) > REACH or target[1] < base[1] or target[2] < base[2]:
                continue
            pitch = _axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(45) * rng.uniform(-1, 1))
            rot = _rz(np.radians(70) * rng.uniform(-1, 1)) @ pitch @ start_rot
            rot = _axis_angle(rot[:, 2], np.radians(90) * rng.uniform(-1, 1)) @ rot
            q = self.home[:7] + rng.normal(0.0, 0.1, 7)
            for _ in range(200):
                pos, cur = self._pose(q)
                err = np.concatenate([target - pos, _rotation_error(cur, rot)])
                if np.linalg.norm(err) < 1e-3:
                    break
                jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
                self.mujoco.mj_jacSite(m, self.kin, jacp, jacr, self.site)
                jac = np.vstack([jacp, jacr])[:, dofs]
                pinv = jac.T @ np.linalg.inv(jac @ jac.T + 3e-3 * np.eye(6))
                q = q + pinv @ err + (np.eye(7) - pinv @ jac) @ (0.05 * (self.home[:7] - q))
                q = np.clip(q, k.joint_low[:7], k.joint_high[:7])
            if np.linalg.norm(err[:3]) <= IK_MISS:
                out.append(np.concatenate([q, rng.uniform(0.0, 0.04, 2)]))
        return np.stack(out)


def smoothed(q: np.ndarray, window: int = 5) -> np.ndarray:
    """A moving average along each episode (E × T × J), its ends held."""
    pad = window // 2
    padded = np.concatenate([q[:, :1].repeat(pad, 1), q, q[:, -1:].repeat(pad, 1)], 1)
    return np.mean([padded[:, i : i + q.shape[1]] for i in range(window)], 0)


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
    from vgsd_ros.learning.prior_demos import prior_demo_observations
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

    replay = np.load(args.run / "replay.npz")["obs"]
    own = replay.reshape(-1, replay.shape[-1])
    x, q = own[:, :d], own[:, d:]
    reader = JointReader(x, q, args.fit_steps, rng)
    read = score("replay", reader, len(x))
    if args.play:  # 0: the replay's reader alone
        view = SelfView(env, rng)
        t0 = time.time()
        px, pq = view.features(view.reaching_postures(args.play))
        print(f"{args.play} play frames in {time.time() - t0:.0f} s", flush=True)
        x, q = (np.concatenate([x, px]), np.concatenate([q, pq])) if args.keep_replay else (px, pq)
        reader = JointReader(x, q, args.fit_steps, rng)
        read = score("play", reader, len(x))
        for r, sigma in enumerate(float(s) for s in args.rounds.split(",")):
            readings = np.concatenate(read)
            postures = readings[rng.integers(len(readings), size=args.per_round)]
            postures[:, :7] += rng.normal(0.0, sigma, (len(postures), 7))
            postures[:, 7:] = np.clip(postures[:, 7:], 0.0, 0.04)
            nx, nq = view.features(postures)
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

"""A video's joints, read off its frames by a reader the robot trains on what it sees of itself.

A prior that is only video has no joint readings for phase 2's demonstrations to pair its frames
with (prior_demos.py). The robot, though, sees its own camera beside its own joints. A reader, an
MLP from a frame's features (the run's encoder and projection, as every reader of frames applies
them) to the joints, learns from that in three stages:

1. reaching play: postures all about the robot's workspace (``Env.reaching_postures``), seen with
   the scene's objects moved at random;
2. analysis by synthesis: the robot re-enacts the postures the reader reads off the video, moved by
   noise that falls round by round (``SYNTHESIS_NOISE``), sees itself there and the reader refits;
3. in phase 2, the robot's own replay, refitted every ``joint_reader_every`` env steps: as its
   skills go where the video's arm goes, the reader sees the robot there and reads the video
   better, and the demonstrations are relabelled from it (docs/kitchen_video_only.md).

No joint reading, label or object state of the prior is read.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from vgsd_ros.data.atomic import atomic_write_bytes
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.nets import adam, mlp

#: rad of Gaussian noise on the arm joints of each synthesis round's re-enacted postures, in turn
SYNTHESIS_NOISE = (0.3, 0.2, 0.12, 0.08, 0.05)
SYNTHESIS_SHARE = 5 / 12  # postures re-enacted a round, as a share of the play's (2500 of 6000)
READER_HIDDEN = 512
SMOOTHING = 5  # steps of the moving average along each episode's readings
ARM_JOINTS = 7  # the noise moves the arm; a gripper's fingers stay within their range
JOINT_READING_FILE = "joint_reading.npz"  # a run's reading, saved at each phase-2 checkpoint


class JointReader:
    """Frame features → joint readings: an MLP on standardised inputs and targets, fitted on
    construction."""

    def __init__(self, features: np.ndarray, joints: np.ndarray, steps: int, rng: np.random.Generator) -> None:
        x, y = torch.as_tensor(features, dtype=torch.float32), torch.as_tensor(joints, dtype=torch.float32)
        self.x_mean, self.x_std = x.mean(0), x.std(0) + 1e-6
        self.y_mean, self.y_std = y.mean(0), y.std(0) + 1e-6
        self.net = mlp(x.shape[1], READER_HIDDEN, y.shape[1], layernorm_trunk=False)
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


def smoothed(q: np.ndarray, window: int = SMOOTHING) -> np.ndarray:
    """A moving average along each episode (E × T × J), its ends held."""
    pad = window // 2
    padded = np.concatenate([q[:, :1].repeat(pad, 1), q, q[:, -1:].repeat(pad, 1)], 1)
    return np.mean([padded[:, i : i + q.shape[1]] for i in range(window)], 0)


def reenacted_postures(readings: np.ndarray, n: int, noise: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` postures drawn from ``readings`` (N × J), the arm's joints moved by Gaussian noise of
    ``noise`` rad: a round of analysis by synthesis (the env keeps them within the joints' range)."""
    postures = readings[rng.integers(len(readings), size=n)]
    postures[:, :ARM_JOINTS] += rng.normal(0.0, noise, (n, ARM_JOINTS))
    return postures


def saved_readings(path: str | Path) -> list[np.ndarray]:
    """The per-episode readings a saved reading holds (``VideoJointReading.save``)."""
    with np.load(path, allow_pickle=False) as z:
        return np.split(z["readings"], np.cumsum(z["lengths"])[:-1])


class VideoJointReading:
    """The joints of each of a video's episodes (``video``: per episode T × d frame features), as
    the latest reader reads them; ``env`` (a ``CameraEnv``) is the robot that sees itself."""

    def __init__(
        self,
        video: list[np.ndarray],
        env,
        play: int,
        rounds: int,
        every: int,
        fit_steps: int,
        rng: np.random.Generator,
    ) -> None:
        if not 0 <= rounds <= len(SYNTHESIS_NOISE):
            raise ValueError(f"joint_reader_rounds: expected 0..{len(SYNTHESIS_NOISE)} rounds, got {rounds}")
        self.video, self.env, self.rng = video, env, rng
        self.play, self.rounds, self.every, self.fit_steps = play, rounds, every, fit_steps
        self.per_round = max(1, round(play * SYNTHESIS_SHARE))
        d, n = env.feature_dim, len(env.joint_names)
        self.seen_x = np.zeros((0, d), np.float32)  # the robot's frames of itself: play and re-enactments
        self.seen_q = np.zeros((0, n), np.float32)
        self.reader: JointReader | None = None
        self.readings: list[np.ndarray] = []  # per episode T × n: the latest reader's
        self.reread_at = 0  # env steps the replay had taken in at the last refit

    def _see(self, postures: np.ndarray) -> None:
        x, q = self.env.seen_at(postures, self.rng)
        self.seen_x, self.seen_q = np.concatenate([self.seen_x, x]), np.concatenate([self.seen_q, q])

    def _fit(self, x: np.ndarray, q: np.ndarray) -> None:
        reader = JointReader(x, q, self.fit_steps, self.rng)
        self.readings = [smoothed(reader(f)[None])[0] for f in self.video]
        self.reader = reader

    def bootstrap(self, progress: Callable[[str], None] | None = None) -> None:
        """Stages 1 and 2: reaching play, then ``rounds`` of analysis by synthesis."""
        postures = self.env.reaching_postures(self.play, self.rng)
        if postures is None:
            raise ValueError(
                f"demo_joints: read: {self.env.name} offers no postures to see itself in (Env.reaching_postures); "
                "record the joints beside the video, or set demo_fraction: 0"
            )
        self._see(postures)
        self._fit(self.seen_x, self.seen_q)
        for r, sigma in enumerate(SYNTHESIS_NOISE[: self.rounds]):
            if progress:
                progress(f"joint reader: synthesis round {r + 1} of {self.rounds}")
            self._see(reenacted_postures(np.concatenate(self.readings), self.per_round, sigma, self.rng))
            self._fit(self.seen_x, self.seen_q)
        self.env.reset()

    def due(self, replay: EpisodeReplay) -> bool:
        """Whether ``every`` more env steps have reached the replay since the last refit."""
        return self.every > 0 and replay.added * replay.T - self.reread_at >= self.every

    def refit(self, replay: EpisodeReplay) -> dict[str, float]:
        """Stage 3: a reader on the robot's frames of itself and all its replay; returns, before
        the refit, the last reader's error on the replay's new episodes (frames it had not seen),
        and how far the video's readings moved (rad, mean over the arm)."""
        d = self.env.feature_dim
        obs = replay.obs[: replay.size]
        metrics = {}
        if self.reader is not None:  # a resumed reading has its readings, not its last reader
            new = max(1, replay.added - self.reread_at // replay.T)
            fresh = replay.obs[replay.recent_episodes(new)].reshape(-1, obs.shape[-1])
            error = np.abs(self.reader(fresh[:, :d]) - fresh[:, d:])[:, :ARM_JOINTS].mean()
            metrics["joint_reader/new_replay_error"] = float(error)
        before = np.concatenate(self.readings)
        own = obs.reshape(-1, obs.shape[-1])
        self._fit(np.concatenate([self.seen_x, own[:, :d]]), np.concatenate([self.seen_q, own[:, d:]]))
        self.reread_at = replay.added * replay.T
        moved = np.abs(np.concatenate(self.readings) - before)[:, :ARM_JOINTS].mean()
        return metrics | {"joint_reader/reading_change": float(moved)}

    def save(self, path: str | Path) -> None:
        """The robot's frames of itself, the latest readings and when they were read (written
        atomically): a resumed phase 2 goes on from them instead of playing again."""
        atomic_write_bytes(
            Path(path),
            lambda f: np.savez(
                f,
                seen_x=self.seen_x,
                seen_q=self.seen_q,
                readings=np.concatenate(self.readings),
                lengths=np.array([len(r) for r in self.readings]),
                reread_at=self.reread_at,
            ),
        )

    def load(self, path: str | Path) -> None:
        """A saved reading of the same video (``save``); a ValueError naming the file where it is
        not one or read another video."""
        try:
            readings = saved_readings(path)
            with np.load(path, allow_pickle=False) as z:
                seen_x, seen_q, reread_at = z["seen_x"], z["seen_q"], int(z["reread_at"])
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"joint reading {path}: not a saved reading ({type(exc).__name__}: {exc})") from None
        if [len(r) for r in readings] != [len(f) for f in self.video] or seen_x.shape[1:] != self.seen_x.shape[1:]:
            raise ValueError(
                f"joint reading {path}: read {len(readings)} episodes of other lengths or features than this "
                f"prior's {len(self.video)}; remove it to read the prior afresh"
            )
        self.seen_x, self.seen_q, self.reread_at, self.readings = seen_x, seen_q, reread_at, readings

    def paired(self) -> list[np.ndarray]:
        """Each episode's observations as the policy's: its frame features beside the read joints."""
        return [np.concatenate([f, q], 1) for f, q in zip(self.video, self.readings)]

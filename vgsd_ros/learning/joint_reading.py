"""A video's joints, read off its frames by a reader the robot trains on what it sees of itself.

A prior that is only video has no joint readings for phase 2's demonstrations to pair its frames
with (prior_demos.py). The robot, though, sees its own camera beside its own joints. A reader, a
small CNN from a camera frame (coded as the prior's were) to the joints, learns from that in two
stages:

1. reaching play: postures all about the robot's workspace (``Env.reaching_postures``), seen with
   the scene's objects moved at random;
2. analysis by synthesis: the robot re-enacts the postures the reader reads off the video, moved by
   noise that falls round by round (``SYNTHESIS_NOISE``), sees itself there and the reader goes on
   learning from all it has seen (docs/kitchen_video_only.md);
3. render and compare: at every few frames of the video the robot takes the posture read there and
   moves it (a grid of wrist turns, then a joint at a time) while its own frame comes closer to the
   video's (``compared``).

The third stage is what the gripper's place needed: the reader puts it 0.10 m from where the video
has it, render and compare 0.05 (docs/kitchen_video_only.md).

Pixels, not the run's 64 projected features: on those an MLP read the arm 0.28 rad off after the
same play and re-enactment, the CNN 0.17 rad, its four big joints 0.05-0.07 (docs/kitchen_video_only.md).
No joint reading, label or object state of the prior is read.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.atomic import atomic_write_bytes
from vgsd_ros.learning.nets import adam

#: rad of Gaussian noise on the arm joints of each synthesis round's re-enacted postures, in turn
SYNTHESIS_NOISE = (0.3, 0.2, 0.12, 0.08, 0.05)
SYNTHESIS_SHARE = 5 / 12  # postures re-enacted a round, as a share of the play's (2500 of 6000)
SMOOTHING = 5  # steps of the moving average along each episode's readings
ARM_JOINTS = 7  # the noise moves the arm; a gripper's fingers stay within their range
JOINT_READING_FILE = "joint_reading.npz"  # a run's reading, saved with each phase-2 checkpoint
BATCH = 64  # frames an Adam step
SHIFT = 2  # px of random shift a training frame is moved by: the reader reads the arm, not the pixel grid
LEARNING_RATE, REFINE_RATE = 1e-3, 3e-4  # a first fit's, and a refinement's on more frames
COMPARE_STEPS = (0.08, 0.04, 0.02, 0.01)  # rad a joint moves by in render and compare, coarse to fine
COMPARE_SWEEPS = 3  # passes over the arm's joints at each step size, at most
WRIST, WRIST_GRID = (4, 5, 6), 0.5  # the wrist's joints (0-based), and rad between the turns first tried
HOP_KICK = 0.3  # rad of Gaussian noise a basin hop kicks the wrist's joints by
SCORE_SHARE = 1 / 20  # fresh postures of reaching play the reader is scored on, as a share of the play's (300)


class _ReaderNet(nn.Module):
    """Four 3 × 3 convolutions (stride 2, 1, 2, 2) keeping where things are, then a linear head."""

    def __init__(self, size: tuple[int, int], out: int) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 32, 3, 2), nn.ReLU(), nn.Conv2d(32, 32, 3, 1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, 2), nn.ReLU(), nn.Conv2d(64, 64, 3, 2), nn.ReLU(),
        )  # fmt: skip
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, 3, *size)).numel()
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(flat, 256), nn.LayerNorm(256), nn.ReLU(), nn.Linear(256, out))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv(frames))


def _pixels(frames: np.ndarray) -> torch.Tensor:
    """N × H × W × 3 uint8 → N × 3 × H × W in [-0.5, 0.5]."""
    return torch.as_tensor(frames).permute(0, 3, 1, 2).float().div(255.0).sub(0.5)


def _shifted(x: torch.Tensor, rng: np.random.Generator, pad: int = SHIFT) -> torch.Tensor:
    """The batch moved by up to ``pad`` px each way (edges repeated), one shift a batch."""
    h, w = x.shape[-2:]
    i, j = rng.integers(0, 2 * pad + 1, 2)
    return nn.functional.pad(x, (pad,) * 4, mode="replicate")[..., i : i + h, j : j + w]


class JointReader:
    """Camera frames (N × H × W × 3 uint8) → joint readings: a CNN on standardised targets, fitted
    on construction by ``steps`` Adam steps; ``refine`` goes on learning on more frames."""

    def __init__(self, frames: np.ndarray, joints: np.ndarray, steps: int, rng: np.random.Generator) -> None:
        y = torch.as_tensor(joints, dtype=torch.float32)
        self.y_mean, self.y_std = y.mean(0), y.std(0) + 1e-6
        self.net = _ReaderNet(frames.shape[1:3], y.shape[1])
        self.rng = rng
        self._train(frames, joints, steps, LEARNING_RATE)

    def _train(self, frames: np.ndarray, joints: np.ndarray, steps: int, lr: float) -> None:
        target = (torch.as_tensor(joints, dtype=torch.float32) - self.y_mean) / self.y_std
        opt = adam(self.net.parameters(), lr)
        self.net.train()
        for step in range(steps):
            # cosine decay: the last steps settle instead of jumping by a full step's noise
            opt.param_groups[0]["lr"] = 0.5 * lr * (1.0 + math.cos(math.pi * step / steps))
            i = self.rng.integers(len(frames), size=BATCH)
            loss = (self.net(_shifted(_pixels(frames[i]), self.rng)) - target[i]).pow(2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        self.net.eval()

    def refine(self, frames: np.ndarray, joints: np.ndarray, steps: int) -> None:
        """``steps`` more Adam steps, at a lower rate, on ``frames`` (what it learnt from and more)."""
        self._train(frames, joints, steps, REFINE_RATE)

    @torch.no_grad()
    def __call__(self, frames: np.ndarray, batch: int = 512) -> np.ndarray:
        out = [self.net(_pixels(frames[i : i + batch])) for i in range(0, len(frames), batch)]
        return (torch.cat(out) * self.y_std + self.y_mean).numpy()


def smoothed(q: np.ndarray, window: int = SMOOTHING) -> np.ndarray:
    """A moving average along each episode (E × T × J), its ends held."""
    pad = window // 2
    padded = np.concatenate([q[:, :1].repeat(pad, 1), q, q[:, -1:].repeat(pad, 1)], 1)
    return np.mean([padded[:, i : i + q.shape[1]] for i in range(window)], 0)


def explained_variance(read: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per joint (column), the share of ``truth``'s variance a reading explains: 1 − mean squared
    error / variance (1: read exactly; 0 or below: no better than the joint's mean)."""
    return 1.0 - ((read - truth) ** 2).mean(0) / np.maximum(truth.var(0), 1e-12)


def scored_joints(reader: JointReader, env, play: int, rng: np.random.Generator) -> np.ndarray:
    """``explained_variance`` of ``reader`` per joint on fresh postures of reaching play
    (``SCORE_SHARE`` of ``play``'s count) of ``env`` (a ``CameraEnv``)."""
    frames, joints = env.frames_at(env.reaching_postures(max(2, round(play * SCORE_SHARE)), rng), rng)
    return explained_variance(reader(frames), joints)


def frame_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two frames' pixels: where the arm is drawn in one and not the
    other, the doors and drawers open or shut in both alike."""
    return float(np.abs(a.astype(np.float32) - b.astype(np.float32)).mean())


def _descended(
    frame: np.ndarray,
    start: np.ndarray,
    best: float,
    render: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    wrist: list[int],
) -> tuple[float, np.ndarray]:
    """From ``start`` (rendering ``best`` from ``frame``): the best of a grid of turns of the
    ``wrist``'s joints, then coordinate descent on the arm's joints (``COMPARE_STEPS``, each tried
    both ways and followed while it helps); the distance reached and its posture."""
    best_q = start
    # first the wrist's turns a grid apart: its joints look alike a step away, and a joint at a time
    # does not undo a turn of two (on the light's and knob's episodes the gripper came 0.06 m off
    # without the grid, 0.04 with it)
    for offset in itertools.product((-WRIST_GRID, 0.0, WRIST_GRID), repeat=len(wrist)):
        if not any(offset):
            continue  # the start itself, rendered by the caller
        trial = start.copy()
        trial[wrist] += offset
        seen, trial = render(trial)
        d = frame_distance(seen, frame)
        if d < best:
            best, best_q = d, trial
    for step in COMPARE_STEPS:
        for _ in range(COMPARE_SWEEPS):
            improved = False
            for j in range(min(ARM_JOINTS, len(start))):
                for sign in (1.0, -1.0):
                    moved = False
                    while True:  # a move that helps is followed on the same way
                        trial = best_q.copy()
                        trial[j] += sign * step
                        seen, trial = render(trial)
                        d = frame_distance(seen, frame)
                        if d >= best:
                            break
                        best, best_q, moved = d, trial, True
                    if moved:
                        improved = True
                        break
            if not improved:
                break
    return best, best_q


def compared_posture(
    frame: np.ndarray,
    start: np.ndarray,
    render: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    also: Sequence[np.ndarray] = (),
    hops: int = 0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """The posture near ``start`` (or near one of ``also``, where it renders closer) whose rendering
    comes closest to ``frame``: a grid of wrist turns, then a joint at a time (``_descended``), then
    ``hops`` times the wrist kicked by ``HOP_KICK`` rad of noise (``rng``) and descended again, the
    closer kept. ``render(posture)`` gives the robot's frame there and the posture it could take
    (its range)."""
    if hops and rng is None:
        raise ValueError("compared_posture: hops need an rng to kick the wrist by")
    wrist = [j for j in WRIST if j < len(start)]
    best = math.inf
    for candidate in (start, *also):
        seen, candidate = render(candidate)
        d = frame_distance(seen, frame)
        if d < best:
            best, best_q = d, candidate
    best, best_q = _descended(frame, best_q, best, render, wrist)
    for _ in range(hops):
        # basin hopping: the descent stops where no single joint's move helps, and on the light's and
        # knob's episodes that was farther from the video's frame than the recorded posture on 119 of
        # 120 frames; a kick and a fresh descent leave that basin (docs/kitchen_video_only.md)
        kicked = best_q.copy()
        kicked[wrist] += rng.normal(0.0, HOP_KICK, len(wrist))
        seen, kicked = render(kicked)
        d, q = _descended(frame, kicked, frame_distance(seen, frame), render, wrist)
        if d < best:
            best, best_q = d, q
    return best_q


def compared(
    frames: np.ndarray,
    readings: np.ndarray,
    render: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    every: int,
    hops: int = 0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """An episode's ``readings`` (T × J) corrected by render and compare at every ``every``-th of
    its ``frames`` and its last, the corrections between them interpolated. Each such frame starts
    from its reading moved by the last frame's correction (the video's arm moves smoothly), or from
    its reading alone where that renders closer; ``hops``: ``compared_posture``'s."""
    keys = sorted({*range(0, len(frames), every), len(frames) - 1})
    corrections = np.zeros((len(keys), readings.shape[1]))
    last = np.zeros(readings.shape[1])
    for k, t in enumerate(keys):
        found = compared_posture(frames[t], readings[t] + last, render, also=[readings[t]], hops=hops, rng=rng)
        last = corrections[k] = found - readings[t]
    at = np.arange(len(frames))
    return readings + np.stack([np.interp(at, keys, c) for c in corrections.T], 1)


def compared_readings(
    video: list[np.ndarray],
    readings: list[np.ndarray],
    render: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    every: int,
    bar: bool = False,
    hops: int = 0,
    rng: np.random.Generator | None = None,
) -> list[np.ndarray]:
    """Each episode's readings after render and compare (``compared``, with its ``hops``), smoothed
    along it as the reader's are; ``bar``: a progress bar over the episodes."""
    from tqdm import tqdm

    episodes = tqdm(list(zip(video, readings)), desc="render and compare", unit="episode", disable=not bar)
    return [smoothed(compared(f, r, render, every, hops, rng)[None])[0] for f, r in episodes]


def reenacted_postures(readings: np.ndarray, n: int, noise: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` postures drawn from ``readings`` (N × J), the arm's joints moved by Gaussian noise of
    ``noise`` rad: a round of analysis by synthesis (the env keeps them within the joints' range)."""
    postures = readings[rng.integers(len(readings), size=n)]
    postures[:, :ARM_JOINTS] += rng.normal(0.0, noise, (n, ARM_JOINTS))
    return postures


def save_readings(
    path: str | Path, readings: list[np.ndarray], seen: int = 0, explained: np.ndarray | None = None
) -> None:
    """Per-episode ``readings`` written atomically as a saved reading (``saved_readings`` reads it),
    with the frames of itself the reader learnt from (``seen``) and, where known, the share of each
    joint's variance it explains on postures of its own (``explained``)."""
    arrays = dict(readings=np.concatenate(readings), lengths=np.array([len(r) for r in readings]), seen=seen)
    if explained is not None:
        arrays["explained"] = np.asarray(explained, dtype=np.float64)
    atomic_write_bytes(Path(path), lambda f: np.savez(f, **arrays))


def saved_readings(path: str | Path) -> list[np.ndarray]:
    """The per-episode readings a saved reading holds (``save_readings``)."""
    with np.load(path, allow_pickle=False) as z:
        return np.split(z["readings"], np.cumsum(z["lengths"])[:-1])


class VideoJointReading:
    """The joints of each of a video's episodes (``video``: per episode T × H × W × 3 frames), as
    the reader reads them; ``env`` (a ``CameraEnv``) is the robot that sees itself."""

    def __init__(
        self,
        video: list[np.ndarray],
        env,
        play: int,
        rounds: int,
        fit_steps: int,
        refine_steps: int,
        rng: np.random.Generator,
        compare_every: int = 0,
        compare_hops: int = 0,
    ) -> None:
        if not 0 <= rounds <= len(SYNTHESIS_NOISE):
            raise ValueError(f"joint_reader_rounds: expected 0..{len(SYNTHESIS_NOISE)} rounds, got {rounds}")
        self.video, self.env, self.rng = video, env, rng
        self.play, self.rounds, self.fit_steps, self.refine_steps = play, rounds, fit_steps, refine_steps
        self.compare_every, self.compare_hops = compare_every, compare_hops
        self.per_round = max(1, round(play * SYNTHESIS_SHARE))
        self.seen = 0  # frames of itself the reader learnt from
        self.readings: list[np.ndarray] = []  # per episode T × n joints
        # per joint, the share of its variance the reader explains on fresh postures of its own: what
        # the frames show of it (the kitchen's fingers, at 84 × 84: nothing); None: not scored
        self.explained: np.ndarray | None = None

    def _read(self, reader: JointReader) -> None:
        self.readings = [smoothed(reader(f)[None])[0] for f in self.video]

    def bootstrap(self, progress: Callable[[str], None] | None = None) -> None:
        """Reaching play, then ``rounds`` of analysis by synthesis, then render and compare at every
        ``compare_every``-th frame (0: none) with ``compare_hops`` basin hops a frame; leaves the env
        reset."""
        postures = self.env.reaching_postures(self.play, self.rng)
        if postures is None:
            raise ValueError(
                f"demo_joints: read: {self.env.name} offers no postures to see itself in (Env.reaching_postures); "
                "record the joints beside the video, or set demo_fraction: 0"
            )
        say = progress or (lambda _: None)
        say(f"joint reader: {len(postures)} postures of reaching play seen, then {self.fit_steps} steps of learning")
        frames, joints = self.env.frames_at(postures, self.rng)
        reader = JointReader(frames, joints, self.fit_steps, self.rng)
        self._read(reader)
        for r, sigma in enumerate(SYNTHESIS_NOISE[: self.rounds]):
            say(f"joint reader: synthesis round {r + 1} of {self.rounds}")
            postures = reenacted_postures(np.concatenate(self.readings), self.per_round, sigma, self.rng)
            more, at = self.env.frames_at(postures, self.rng)
            frames, joints = np.concatenate([frames, more]), np.concatenate([joints, at])
            reader.refine(frames, joints, self.refine_steps)
            self._read(reader)
        self.seen = len(frames)
        self.explained = scored_joints(reader, self.env, self.play, self.rng)
        say(
            "joint reader: share of each joint's variance read on fresh postures: "
            + ", ".join(f"{n} {e:.2f}" for n, e in zip(self.env.joint_names, self.explained))
        )
        if self.compare_every > 0:
            say(
                f"joint reader: render and compare at every {self.compare_every}th frame, "
                f"{self.compare_hops} basin hops a frame"
            )
            self.readings = compared_readings(
                self.video,
                self.readings,
                self.env.frame_at,
                self.compare_every,
                bar=progress is not None,
                hops=self.compare_hops,
                rng=self.rng,
            )
        self.env.reset()

    def save(self, path: str | Path) -> None:
        """The readings (written atomically): a resumed phase 2 goes on from them instead of
        playing again."""
        save_readings(path, self.readings, self.seen, self.explained)

    def load(self, path: str | Path) -> None:
        """A saved reading of the same video (``save``); a ValueError naming the file where it is
        not one or read another video."""
        try:
            readings = saved_readings(path)
            with np.load(path, allow_pickle=False) as z:
                seen = int(z["seen"])
                explained = z["explained"] if "explained" in z.files else None  # saved before 2026-12
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"joint reading {path}: not a saved reading ({type(exc).__name__}: {exc})") from None
        n = len(self.env.joint_names)
        if [len(r) for r in readings] != [len(f) for f in self.video] or readings[0].shape[1:] != (n,):
            raise ValueError(
                f"joint reading {path}: read {len(readings)} episodes of other lengths or joints than this "
                f"prior's {len(self.video)}; remove it to read the prior afresh"
            )
        if explained is not None and explained.shape != (n,):
            raise ValueError(f"joint reading {path}: scores {explained.shape} joints, expected ({n},)")
        self.readings, self.seen, self.explained = readings, seen, explained

    def unread(self, min_explained: float) -> list[str]:
        """The joints the reader explains less than ``min_explained`` of the variance of (none
        where it was not scored)."""
        if self.explained is None:
            return []
        return [n for n, e in zip(self.env.joint_names, self.explained) if e < min_explained]

    def paired(self, features: list[np.ndarray]) -> list[np.ndarray]:
        """Each episode's observations as the policy's: its frame ``features`` beside the read joints."""
        return [np.concatenate([f, q], 1) for f, q in zip(features, self.readings)]

"""Sampling (x_t, x_{t+Δ}) pairs from episodes, vectorised over a flat frame array."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass
class PairBatch:
    x: np.ndarray
    x_future: np.ndarray
    episode: np.ndarray  # episode index of each pair, to keep same-trajectory futures out of negatives
    offset: np.ndarray
    x_past: np.ndarray  # a state before x_t in the same episode (x_0 at t = 0)
    has_past: np.ndarray  # False where t = 0
    x_step: np.ndarray  # x_{t+step}, clipped to the episode's last frame (x_future when step is None)


class EpisodeIndex:
    """Episodes concatenated into one array, for O(batch) vectorised sampling.

    ``views``: the same episodes observed otherwise (each a list of arrays of the episodes'
    shapes: the prior through other cameras); pairs are then drawn from any of them and from
    the episodes as recorded, each with equal chance. ``frames`` stays the recording itself."""

    def __init__(self, episodes: Sequence[np.ndarray], views: Sequence[Sequence[np.ndarray]] = ()) -> None:
        if not episodes:
            raise ValueError("episodes: expected at least one episode")
        lengths = np.array([len(e) for e in episodes])
        if np.any(lengths < 2):
            raise ValueError("episodes: every episode needs at least 2 frames to form a pair")
        raw = [np.asarray(e, dtype=np.float64) for e in episodes]
        worst = max(float(np.abs(e).max()) if e.size else 0.0 for e in raw)
        if not np.isfinite(worst) or worst > FLOAT32_MAX:
            raise ValueError(
                f"prior: values that a model cannot hold (non-finite, or beyond float32's range: "
                f"|x| up to {worst:.3g}); expected the joint positions or features of a recording"
            )
        self.frames = np.concatenate(raw).astype(np.float32)
        self.lengths = lengths
        self.starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self.views: np.ndarray | None = None  # (1 + len(views)) × N × ..., the recording first
        if views:
            for i, view in enumerate(views):
                if [np.shape(e) for e in view] != [e.shape for e in raw]:
                    raise ValueError(f"views: view {i} does not hold the episodes' shapes")
            self.views = np.stack([self.frames] + [np.concatenate(v).astype(np.float32) for v in views])
            if not np.isfinite(self.views).all():
                raise ValueError("views: non-finite values in an observed view of the prior")
            self.frames = self.views[0]  # the recording, held once

    @property
    def obs_dim(self) -> int:
        return int(np.prod(self.frames.shape[1:]))


def sample_future_pairs(
    index: EpisodeIndex, batch: int, horizon: int, rng: np.random.Generator, step: int | None = None
) -> PairBatch:
    """Pairs (x_t, x_{t+Δ}) with Δ uniform in 1..horizon, clipped to the episode's last frame,
    a past state x_{t−Δ'} (Δ' uniform in 1..horizon, clipped to the first frame) and, with
    ``step``, the state exactly ``step`` frames ahead (clipped).

    Episodes are drawn uniformly, so in-batch negatives come mostly from other trajectories.
    """
    ep = rng.integers(len(index.lengths), size=batch)
    length = index.lengths[ep]
    t = (rng.random(batch) * (length - 1)).astype(np.int64)
    offset = rng.integers(1, horizon + 1, size=batch)
    tf = np.minimum(t + offset, length - 1)
    tp = np.maximum(t - rng.integers(1, horizon + 1, size=batch), 0)
    start = index.starts[ep]
    f = _frames_of(index, rng, batch)  # one view per pair: one video comes through one camera
    x_future = f(start + tf)
    x_step = x_future if step is None else f(start + np.minimum(t + step, length - 1))
    return PairBatch(f(start + t), x_future, ep, tf - t, f(start + tp), t > 0, x_step)


def _frames_of(index: EpisodeIndex, rng: np.random.Generator, batch: int):
    """rows ↦ frames of each row's view, one view drawn per row (no draw without views)."""
    if index.views is None:
        return lambda rows: index.frames[rows]
    view = rng.integers(len(index.views), size=batch)
    return lambda rows: index.views[view, rows]


def sample_episode_pairs(
    index: EpisodeIndex, batch: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (x_t, x_s) of two frames of one episode, t and s each uniform over it (s ≠ t where
    the episode allows), and the episode index of each pair."""
    ep = rng.integers(len(index.lengths), size=batch)
    length = index.lengths[ep]
    t = (rng.random(batch) * length).astype(np.int64)
    # s uniform over the other length − 1 frames
    s = (rng.random(batch) * (length - 1)).astype(np.int64)
    s = s + (s >= t)
    start = index.starts[ep]
    # each frame through its own view: a skill is what the episode does, whichever camera saw it
    a, b = _frames_of(index, rng, batch), _frames_of(index, rng, batch)
    return a(start + t), b(start + s), ep

"""How a camera other than the robot's sees the same scene: a view moved by a few pixels, another
colour balance, another exposure; applied to uint8 RGB frames.

A user's video never comes from the robot's own camera pixel for pixel (another mount, another
white balance, a bumped tripod). ``CameraLook`` makes such video on purpose, to record a prior or
test video through it (``vgsd prior kitchen --pixel-shift/--colour-gain/--exposure``), and
``random_looks`` draws many of them, which pretraining shows the skill model so that its skills
do not hang on the camera (``augment_views``, learning/config.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraLook:
    """``shift``: the image content moved right and down by (dx, dy) pixels, the edge row or
    column repeated into what the view newly shows (a small pan or tilt); ``gain``: each colour
    channel's factor (a white balance); ``exposure``: a factor on all three."""

    shift: tuple[int, int] = (0, 0)
    gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    exposure: float = 1.0

    def __post_init__(self) -> None:
        if len(self.shift) != 2 or len(self.gain) != 3:
            raise ValueError(f"camera look: expected a shift (dx, dy) and 3 gains, got {self.shift}, {self.gain}")
        factors = (*self.gain, self.exposure)
        if not all(np.isfinite(factors)) or min(factors) <= 0:
            raise ValueError(f"camera look: expected positive finite gains and exposure, got {factors}")

    @property
    def is_identity(self) -> bool:
        return tuple(self.shift) == (0, 0) and tuple(self.gain) == (1.0, 1.0, 1.0) and self.exposure == 1.0

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """``frames`` (H × W × 3 or N × H × W × 3, uint8) as this camera sees them."""
        frames = np.asarray(frames)
        if frames.dtype != np.uint8 or frames.ndim not in (3, 4) or frames.shape[-1] != 3:
            raise ValueError(f"frames: expected uint8 (N x) H x W x 3 (RGB), got {frames.dtype} {frames.shape}")
        if self.is_identity:
            return frames
        out = shift_frames(frames, *self.shift)
        scale = np.asarray(self.gain, dtype=np.float32) * np.float32(self.exposure)
        if np.any(scale != 1.0):
            out = np.clip(np.rint(out.astype(np.float32) * scale), 0, 255).astype(np.uint8)
        return out


def shift_frames(frames: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """The content of (N ×) H × W × C ``frames`` moved ``dx`` pixels right and ``dy`` down, edges repeated."""
    dx, dy = int(dx), int(dy)
    if dx == 0 and dy == 0:
        return frames
    h, w = frames.shape[-3], frames.shape[-2]
    if abs(dx) >= w or abs(dy) >= h:
        raise ValueError(f"shift: expected under the frame's {w} x {h} pixels, got ({dx}, {dy})")
    rows = np.clip(np.arange(h) - dy, 0, h - 1)
    cols = np.clip(np.arange(w) - dx, 0, w - 1)
    return frames[..., rows[:, None], cols[None, :], :]


def random_looks(rng: np.random.Generator, n: int, *, shift: int, colour: float, exposure: float) -> list[CameraLook]:
    """``n`` looks: shifts uniform over −shift..shift pixels on each axis, each channel's gain
    uniform in 1 ± ``colour``, the exposure uniform in 1 ± ``exposure``."""
    if shift < 0 or not 0 <= colour < 1 or not 0 <= exposure < 1:
        raise ValueError(
            "random camera looks: expected shift >= 0, colour and exposure in [0, 1), "
            f"got {shift}, {colour}, {exposure}"
        )
    looks = []
    for _ in range(n):
        dx, dy = (int(v) for v in rng.integers(-shift, shift + 1, size=2))
        gain = tuple(float(g) for g in rng.uniform(1 - colour, 1 + colour, size=3))
        looks.append(CameraLook((dx, dy), gain, float(rng.uniform(1 - exposure, 1 + exposure))))
    return looks

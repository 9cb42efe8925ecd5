"""What a video run's models read: a frame through the frozen encoder, then a linear projection
onto the prior's principal components (``feature_dim`` of them).

The projection is fitted once, on the prior's features, when the run is pretrained, and saved in
the run (``features.pt``); every later reader of frames (``vgsd skills``, phase 2, the nodes)
applies the same one. Why project: on the kitchen prior the skills came out the same with 64
components as with all 1280 features (docs/kitchen.md), pretraining took less than half the
time, and every model downstream (the value model, the policy's critic over its recent states)
reads inputs 20× narrower.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from vgsd_ros.data.atomic import atomic_write_bytes

if TYPE_CHECKING:
    from vgsd_ros.learning.config import VGSDConfig
    from vgsd_ros.learning.encoders import FrameEncoder

FEATURES_FILE = "features.pt"


@dataclass(frozen=True)
class FeatureProjection:
    """x ↦ (x − mean) · components: D encoder features → d observations."""

    mean: np.ndarray  # D
    components: np.ndarray  # D × d, orthonormal columns
    encoder: str  # the encoder's identity (FrameEncoder.identity) the features came from
    frame_codec: str = ""  # how the prior's frames were coded (bag_reader.frame_codec): "jpeg:Q", or "" for lossless

    @property
    def dim(self) -> int:
        return int(self.components.shape[1])

    @classmethod
    def fit(cls, features: np.ndarray, dim: int, encoder: str, frame_codec: str = "") -> "FeatureProjection":
        """The top ``dim`` principal components of ``features`` (N × D); ``dim`` 0 keeps all D, unrotated."""
        features = np.asarray(features, dtype=np.float64)
        mean = features.mean(0)
        if dim == 0:
            return cls(mean.astype(np.float32), np.eye(features.shape[1], dtype=np.float32), encoder, frame_codec)
        if dim > min(features.shape):
            raise ValueError(
                f"feature_dim: expected at most {min(features.shape)} (the prior's frames and "
                f"the encoder's {features.shape[1]} features), got {dim}"
            )
        _, _, vt = np.linalg.svd(features - mean, full_matrices=False)
        return cls(mean.astype(np.float32), vt[:dim].T.astype(np.float32), encoder, frame_codec)

    def __call__(self, features: np.ndarray) -> np.ndarray:
        return ((np.asarray(features, dtype=np.float32) - self.mean) @ self.components).astype(np.float32)

    def save(self, run_dir: str | Path) -> Path:
        path = Path(run_dir) / FEATURES_FILE
        payload = {
            "mean": torch.from_numpy(self.mean),
            "components": torch.from_numpy(self.components),
            "encoder": self.encoder,
            "frame_codec": self.frame_codec,
        }
        atomic_write_bytes(path, lambda f: torch.save(payload, f))
        return path

    @classmethod
    def load(cls, run_dir: str | Path) -> "FeatureProjection":
        path = Path(run_dir) / FEATURES_FILE
        if not path.is_file():
            raise FileNotFoundError(
                f"run {run_dir}: no {FEATURES_FILE} (a video run's projection, written by 'vgsd pretrain')"
            )
        try:
            z = torch.load(path, map_location="cpu", weights_only=True)
            # runs pretrained before the codec was recorded: frames as they come
            return cls(z["mean"].numpy(), z["components"].numpy(), str(z["encoder"]), str(z.get("frame_codec", "")))
        except Exception as exc:
            raise ValueError(f"{path}: not a vgsd_ros feature projection ({type(exc).__name__}: {exc})") from None


def coded_like_the_prior(frames: np.ndarray, codec: str) -> np.ndarray:
    """``frames`` (N × H × W × 3 uint8) after a round trip through the prior's ``codec``
    (``jpeg:Q``; "" leaves them as they are).

    A robot's camera gives raw frames, a video prior is often JPEG: at the kitchen's frame size the
    codec's blocks and halved colour moved the encoder's features by a third of the whole prior's
    spread (docs/kitchen.md), and a policy that learnt from the prior's frames then acts on inputs
    it never saw. Coded alike, the robot's frames reach the encoder as the video's did."""
    if not codec:
        return frames
    import cv2

    quality = int(codec.split(":")[1])
    out = np.empty_like(frames)
    for i, f in enumerate(frames):
        ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(f[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality])
        out[i] = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1]
    return out


class FrameObserver:
    """Camera frames → a video run's observations: coded as the prior's frames were, then its
    encoder, then its projection."""

    def __init__(self, encoder: "FrameEncoder", projection: FeatureProjection) -> None:
        if projection.encoder != encoder.identity:
            raise ValueError(
                f"the run's projection was fitted on features of {projection.encoder}, "
                f"the encoder here is {encoder.identity}; pretrain the run again"
            )
        self.encoder, self.projection = encoder, projection

    @classmethod
    def for_run(cls, run_dir: str | Path, cfg: "VGSDConfig") -> "FrameObserver":
        from vgsd_ros.learning.encoders import encoder_for

        try:
            return cls(encoder_for(cfg), FeatureProjection.load(run_dir))
        except ValueError as exc:
            raise ValueError(f"run {run_dir}: {exc}") from None

    @property
    def dim(self) -> int:
        return self.projection.dim

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """N × H × W × 3 uint8 frames (or one H × W × 3 frame) → N × dim (or dim) observations."""
        frames = np.asarray(frames)
        one = frames.ndim == 3
        frames = coded_like_the_prior(frames[None] if one else frames, self.projection.frame_codec)
        out = self.projection(self.encoder(frames))
        return out[0] if one else out

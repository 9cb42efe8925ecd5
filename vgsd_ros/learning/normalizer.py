"""Standardisation of observations with the prior's statistics, shared by every learner."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class ObsNormalizer(nn.Module):
    """Per-dimension standardisation with the prior data's statistics (saved with the model)."""

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(obs_dim))
        self.register_buffer("std", torch.ones(obs_dim))

    def fit(self, frames: np.ndarray, shared: bool = False) -> None:
        """Each dimension's mean; each one's std, or with ``shared`` one std for all (the root
        mean variance), which keeps the dimensions' relative scales. ``frames`` may hold fewer
        dimensions than the observation (a video prior has no joints): the rest keep mean 0, std 1."""
        d = frames.shape[1]
        frames = np.asarray(frames, dtype=np.float64)  # the spread of values near float32's limit overflows in float32
        self.mean[:d] = torch.as_tensor(frames.mean(0), dtype=torch.float32)
        std = np.full(d, np.sqrt(frames.var(0).mean())) if shared else frames.std(0)
        self.std[:d] = torch.as_tensor(std, dtype=torch.float32).clamp_min(1e-3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Standardised ``x``: whole observations, or their first values (prior frames)."""
        d = x.shape[-1]
        return (x - self.mean[:d]) / self.std[:d]

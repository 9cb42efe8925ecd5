"""Bad values never become a model: training stops at the first non-finite loss, and a model
with a non-finite weight is neither saved nor loaded."""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch


class NonFiniteError(ValueError):
    """A loss, an input or a weight that is NaN or infinite; the message names where."""


def check_finite_metrics(metrics: Mapping[str, float], phase: str, step: int) -> None:
    """Raise NonFiniteError naming the step and the losses, where any of ``metrics`` is not finite."""
    bad = {k: v for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v)}
    if bad:
        raise NonFiniteError(
            f"{phase} step {step}: {', '.join(f'{k} is {v}' for k, v in bad.items())}; stopped before the "
            "model took it in (nothing was saved). Check the prior's values and the learning rates "
            "and temperatures in the config"
        )


def non_finite_tensors(state: Mapping[str, torch.Tensor]) -> list[str]:
    """The names of the floating-point tensors of ``state`` that hold a NaN or an infinity."""
    return [k for k, v in state.items() if torch.is_tensor(v) and v.is_floating_point() and not torch.isfinite(v).all()]

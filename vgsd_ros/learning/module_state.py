"""A torch module's state as plain numpy arrays, and back: what crosses between processes and
over DDS (actor processes' plans, the fleet's weights message), so no code ever does."""

from __future__ import annotations

import numpy as np
import torch


def module_weights(module: torch.nn.Module) -> dict[str, np.ndarray]:
    """``module``'s state as numpy arrays (copies)."""
    return {k: v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}


def load_module_weights(module: torch.nn.Module, state: dict[str, np.ndarray]) -> None:
    """Make ``module``'s state ``state`` (names and shapes as ``module_weights`` gives them)."""
    module.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in state.items()})

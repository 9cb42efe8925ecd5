"""The baselines of Table 1 on VGSD's DDPG core: GCRL+HER, DISCERN, GAIfo, DIAYN."""

from __future__ import annotations

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.baselines.diayn import DIAYN
from vgsd_ros.learning.baselines.gaifo import GAIfo
from vgsd_ros.learning.baselines.gcrl import DISCERN, GCRL
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.learner import DDPGLearner, ScratchDDPG

BASELINES: dict[str, type[DDPGLearner]] = {"gcrl": GCRL, "discern": DISCERN, "gaifo": GAIfo, "diayn": DIAYN}


def make_baseline(method: str, cfg: VGSDConfig, prior: EpisodeIndex, action_dim: int) -> DDPGLearner:
    if method not in BASELINES:
        raise ValueError(f"method: expected one of {', '.join(BASELINES)}, got {method!r}")
    return BASELINES[method](cfg, prior, action_dim)


__all__ = ["BASELINES", "DDPGLearner", "DIAYN", "DISCERN", "GAIfo", "GCRL", "ScratchDDPG", "make_baseline"]

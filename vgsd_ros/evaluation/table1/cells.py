"""What Table 1 is made of: the methods and ablations, the budget every method gets, and a cell
(one method on one prior distribution with one seed)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

METHODS = ("vgsd", "gcrl", "discern", "gaifo", "diayn")
#: VGSD with one part switched off, or K unlike the number of modes: the settings it changes (an
#: ablation that is a learner of its own, learning/ablations.py, changes none)
ABLATIONS: dict[str, dict[str, Any]] = {
    "vgsd-adaptation": {},  # the value model learns on in phase 2 (the default has it off: docs/method.md)
    "vgsd-no-demos": {"demo_fraction": 0.0},  # DDPG's own actor step on the intrinsic reward alone
    # actor and critic without how much of their window is the episode's own (the default has it)
    "vgsd-no-window-fill": {},
    "vgsd-no-matching": {"match_weight": 0.0},
    "vgsd-K4": {"num_skills": 4},
    "vgsd-K16": {"num_skills": 16},
}
#: phase 3: a target at the end of a cardinal mode, learnt from VGSD skills, DIAYN skills, or nothing
FINETUNE_DIST = "cardinal"
FINETUNE_TASK = "reach:0,0.8"
FINETUNE_METHODS = ("vgsd", "diayn", "scratch")


@dataclass(frozen=True)
class Budget:
    """What every method gets; the defaults are VGSD's own (config.py)."""

    steps: int | None = None  # phase 2 environment steps (None: train_steps)
    pretrain_steps: int | None = None  # VGSD's phase 1 (None: its default)
    seed_frames: int | None = None
    episodes_per_skill: int = 3
    finetune_steps: int = 8000
    finetune_eval_every: int = 500
    finetune_eval_episodes: int = 10

    def overrides(self) -> dict[str, Any]:
        out = {"train_steps": self.steps, "pretrain_steps": self.pretrain_steps, "seed_frames": self.seed_frames}
        return {k: v for k, v in out.items() if v is not None}


FULL = Budget()
#: checks that every cell runs end to end (CI); its figures mean nothing
QUICK = Budget(
    steps=300,
    pretrain_steps=10,
    seed_frames=150,
    episodes_per_skill=1,
    finetune_steps=200,
    finetune_eval_every=100,
    finetune_eval_episodes=2,
)


@dataclass(frozen=True)
class Cell:
    method: str  # a METHODS or ABLATIONS name, or "scratch" (finetuning only)
    dist: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}_{self.dist}_s{self.seed}"


def cells_for(methods: Sequence[str], dists: Sequence[str], seeds: Sequence[int], finetune: bool) -> list[Cell]:
    cells = [Cell(m, d, s) for d in dists for m in methods for s in seeds]
    if finetune and FINETUNE_DIST in dists:
        cells += [Cell("scratch", FINETUNE_DIST, s) for s in seeds]
    return cells

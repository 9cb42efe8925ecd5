"""Trajectories per skill drawn over the prior data."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def plot_trajectories(
    out: str | Path,
    prior_episodes: Sequence[np.ndarray],
    rollouts: dict[int, list[np.ndarray]],
    skill_modes: dict[int, str | None] | None = None,
    title: str = "",
    ax=None,
) -> None:
    """Prior paths in grey, each skill's rollouts in its own colour; saves a PNG if ``ax`` is None."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(5.2, 5))
    for i, e in enumerate(prior_episodes):
        ax.plot(e[:, 0], e[:, 1], color="0.75", lw=0.8, zorder=1, label="prior episodes" if i == 0 else None)
    cmap = plt.get_cmap("tab10" if len(rollouts) <= 10 else "tab20")
    for i, (z, paths) in enumerate(sorted(rollouts.items())):
        colour = cmap(i % cmap.N)
        label = f"skill {z}" + (f" → {skill_modes[z]}" if skill_modes and skill_modes.get(z) else "")
        for j, p in enumerate(paths):
            ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.6, zorder=2, label=label if j == 0 else None)
            ax.plot(p[-1, 0], p[-1, 1], "o", color=colour, ms=4, zorder=3)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(title, fontsize=9)
    if own:
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        fig.tight_layout()
        fig.savefig(out, dpi=120)
        plt.close(fig)


def contact_sheet(out: str | Path, videos: Sequence[np.ndarray], labels: Sequence[str], frames: int = 6) -> None:
    """A row per video (T × H × W × 3 uint8): ``frames`` evenly spaced frames, the label on the left."""
    rows = [(label, video) for label, video in zip(labels, videos)]
    if not rows:
        raise ValueError("contact sheet: expected at least one video")
    sheet = []
    for _, video in rows:
        idx = np.linspace(0, len(video) - 1, frames).round().astype(int)
        sheet.append(np.concatenate([video[i] for i in idx], axis=1))
    image = np.concatenate(sheet, axis=0)
    import cv2

    h = rows[0][1].shape[1]
    margin = np.full((image.shape[0], 110, 3), 255, np.uint8)
    for r, (label, _) in enumerate(rows):
        cv2.putText(margin, label, (4, r * h + h // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(out), np.concatenate([margin, image], axis=1)[:, :, ::-1])


def plot_finetune(path: Path, finetune: dict) -> None:
    """Finetuning curves, success rate by step, one line per seed and a colour per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for i, (m, runs) in enumerate(finetune["runs"].items()):
        colour = plt.get_cmap("tab10")(i)
        for j, r in enumerate(runs):
            steps, rate = zip(*r["curve"])
            ax.plot(steps, rate, color=colour, alpha=0.8, lw=1.4, label=m if j == 0 else None)
    ax.axhline(0.8, color="0.5", ls=":", lw=1)
    ax.set_xlabel("finetuning environment steps")
    ax.set_ylabel("success rate")
    ax.set_title(f"{finetune['task']} (prior {finetune['dist']}), one line per seed", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

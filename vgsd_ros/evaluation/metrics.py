"""How well skills reproduce the prior's modes. Labels are read here, and only here.

Path distance between two paths A and B (T×2 positions, metres) is the larger of the two mean
nearest-point distances, max(mean_a min_b |a−b|, mean_b min_a |a−b|): a rollout that stops half
way, or wanders off, is far from the mode even if it passes through part of it. A rollout
*follows* a mode when its path distance to the mode's mean path is under ``PATH_THRESHOLD`` and it
ends within ``END_THRESHOLD`` of the mode's mean end point; for a mode that returns to where it
began (``returns_to_start``), whose points as a set cannot tell going out and back from other
orders, also when its step-by-step distance (``timed_distance``) is under ``TIMED_THRESHOLD``.

The thresholds tell a reach some 7° or more off its mode from the mode: a 0.85 m reach 8° off
ends 0.12 m from the mode's end and lies 0.06 m from its path on average; rollouts that do
reproduce their modes lie within 0.01–0.03 m of them (results/behaviour, results/table1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

PATH_THRESHOLD = 0.05  # m
END_THRESHOLD = 0.1  # m
TIMED_THRESHOLD = 0.1  # m, mean distance at the same step, for modes that return to their start
RETURN_RADIUS = 0.15  # m: a path that ends this near its start, after going out twice as far, returns


def path_distance(a: np.ndarray, b: np.ndarray) -> float:
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    return float(max(d.min(1).mean(), d.min(0).mean()))


def timed_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance between two paths step by step, over their common length."""
    n = min(len(a), len(b))
    return float(np.linalg.norm(a[:n] - b[:n], axis=-1).mean())


def returns_to_start(path: np.ndarray) -> bool:
    """Whether ``path`` ends near its start (``RETURN_RADIUS``) after going out further than
    twice that: a mode whose order in time matters."""
    away = np.linalg.norm(path - path[0], axis=-1)
    return bool(away[-1] < RETURN_RADIUS and away.max() > 2 * RETURN_RADIUS)


def mode_mean_paths(episodes: Sequence[np.ndarray], labels: Sequence[str | None]) -> dict[str, np.ndarray]:
    """The mean path of each labelled mode (episodes of one mode are cut to their common length)."""
    groups: dict[str, list[np.ndarray]] = {}
    for e, lab in zip(episodes, labels):
        if lab is not None:
            groups.setdefault(lab, []).append(np.asarray(e, dtype=np.float64))
    if not groups:
        raise ValueError("prior: no labelled episodes; mode metrics need the bag's episode markers")
    out = {}
    for lab, eps in groups.items():
        n = min(len(e) for e in eps)
        out[lab] = np.mean([e[:n] for e in eps], axis=0)
    return dict(sorted(out.items()))


@dataclass
class SkillResult:
    skill: int
    mode: str | None  # the mode most of its rollouts follow, or None
    consistency: float  # fraction of its rollouts that follow that mode
    path_distance: float  # mean over rollouts, to the nearest mode's path
    end: list[float]  # mean final position
    mean_intrinsic_reward: float | None = None


def evaluate_skills(
    rollouts: dict[int, list[np.ndarray]],
    modes: dict[str, np.ndarray],
    rewards: dict[int, list[float]] | None = None,
) -> dict:
    """Per-skill and per-mode results, coverage and consistency, as a JSON-ready dict."""
    names = list(modes)
    timed = np.array([returns_to_start(modes[m]) for m in names])
    skills: list[SkillResult] = []
    mode_best: dict[str, tuple[float, int | None]] = {m: (float("inf"), None) for m in names}
    for z, paths in sorted(rollouts.items()):
        follows, dists = [], []
        for p in paths:
            d = np.array([path_distance(p, modes[m]) for m in names])
            e = np.array([np.linalg.norm(p[-1] - modes[m][-1]) for m in names])
            in_time = np.array([not t or timed_distance(p, modes[m]) < TIMED_THRESHOLD for m, t in zip(names, timed)])
            ok = (d < PATH_THRESHOLD) & (e < END_THRESHOLD) & in_time
            follows.append(names[int(np.argmin(np.where(ok, d, np.inf)))] if ok.any() else None)
            dists.append(d)
        dists_arr = np.mean(dists, axis=0)
        for m, dm in zip(names, dists_arr):
            if dm < mode_best[m][0]:
                mode_best[m] = (float(dm), z)
        labels = [f for f in follows if f is not None]
        mode = max(set(labels), key=labels.count) if labels else None
        skills.append(
            SkillResult(
                skill=z,
                mode=mode,
                consistency=(labels.count(mode) / len(paths)) if mode else 0.0,
                path_distance=float(dists_arr.min()),
                end=np.mean([p[-1] for p in paths], axis=0).round(4).tolist(),
                mean_intrinsic_reward=float(np.mean(rewards[z])) if rewards and z in rewards else None,
            )
        )
    covered = {m: [s.skill for s in skills if s.mode == m] for m in names}
    return {
        "coverage": sum(bool(v) for v in covered.values()) / len(names),
        "consistency": float(np.mean([s.consistency for s in skills])),
        "modes": {
            m: {"skills": covered[m], "best_path_distance": mode_best[m][0], "best_skill": mode_best[m][1]}
            for m in names
        },
        "skills": [asdict(s) for s in skills],
        "path_threshold_m": PATH_THRESHOLD,
        "end_threshold_m": END_THRESHOLD,
        "timed_threshold_m": TIMED_THRESHOLD,
        "timed_modes": [m for m, t in zip(names, timed) if t],
    }


def skill_task_report(episodes: Sequence[dict]) -> dict:
    """How the skills of labelled episodes (``{"label", "skill"}`` each) line up with the labels.

    Per label: the skill most of its episodes fall on and the share that do (its purity). In all:
    ``purity``, the share of labelled episodes on their label's skill, and ``own_skill``, the
    labels whose skill is no other label's (one skill per task).
    """
    by_label: dict[str, list[int]] = {}
    for e in episodes:
        if e["label"] is not None:
            by_label.setdefault(e["label"], []).append(int(e["skill"]))
    tasks = {}
    for label, skills in by_label.items():
        counts = np.bincount(skills)
        tasks[label] = {
            "skill": int(counts.argmax()),
            "purity": float(counts.max() / len(skills)),
            "episodes": len(skills),
            "skills": sorted(set(skills)),
        }
    owners: dict[int, list[str]] = {}
    for label, t in tasks.items():
        owners.setdefault(t["skill"], []).append(label)
    own = sorted(label for label, t in tasks.items() if len(owners[t["skill"]]) == 1)
    total = sum(t["episodes"] for t in tasks.values())
    purity = sum(t["purity"] * t["episodes"] for t in tasks.values()) / total if total else float("nan")
    return {"tasks": tasks, "purity": purity, "own_skill": own}

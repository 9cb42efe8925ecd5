"""Whether two groups of prior episodes are two behaviours or one: the gap between them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def episode_distances(episodes: Sequence[np.ndarray]) -> np.ndarray:
    """E × E mean distance of time-aligned frames (over the shorter episode's length)."""
    flat = [np.asarray(e).reshape(len(e), -1) for e in episodes]
    E = len(flat)
    dist = np.zeros((E, E))
    if E and len({len(f) for f in flat}) == 1:  # one length: each row against all later ones at once
        stacked = np.stack(flat)
        for i in range(E - 1):
            dist[i, i + 1 :] = dist[i + 1 :, i] = np.linalg.norm(stacked[i + 1 :] - stacked[i], axis=2).mean(1)
        return dist
    for i in range(E):
        for j in range(i + 1, E):
            n = min(len(flat[i]), len(flat[j]))
            dist[i, j] = dist[j, i] = float(np.linalg.norm(flat[i][:n] - flat[j][:n], axis=1).mean())
    return dist


def nearest_episodes(episodes: Sequence[np.ndarray], refs: Sequence[np.ndarray]) -> np.ndarray:
    """For each of ``episodes``, the index of the nearest of ``refs`` (``episode_distances``'s measure)."""
    dist = episode_distances(list(episodes) + list(refs))
    return dist[: len(episodes), len(episodes) :].argmin(1)


def neighbour_spacing(dist: np.ndarray, group: np.ndarray) -> float | None:
    """Mean distance from each episode of ``group`` to its nearest other one (None for one)."""
    if len(group) < 2:
        return None
    d = dist[np.ix_(group, group)] + np.diag(np.full(len(group), np.inf))
    return float(d.min(1).mean())


def gap_ratio(dist: np.ndarray, a: np.ndarray, b: np.ndarray) -> float | None:
    """The gap between episode groups ``a`` and ``b`` (their nearest pair's distance) over the
    groups' own neighbour spacing; None where neither group has two episodes to measure it.

    One behaviour cut along its spread gives about 1–4 (neighbours across the cut are as close
    as neighbours on either side); two behaviours, such as a fork's branches, many times that.
    """
    spacings = [s for s in (neighbour_spacing(dist, a), neighbour_spacing(dist, b)) if s is not None]
    own = float(np.mean(spacings)) if spacings else 0.0
    if own <= 0:
        return None
    return float(dist[np.ix_(a, b)].min()) / own


def widest_gap_split(dist: np.ndarray, group: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``group``'s episodes in the two parts its widest gap leaves: single linkage, the minimum
    spanning tree of their distances cut at its longest edge (so the parts' nearest pair is that
    edge, the gap ``gap_ratio`` measures). A group of fewer than two episodes is not parted."""
    group = np.asarray(group)
    if len(group) < 2:
        return group, group[:0]
    d = dist[np.ix_(group, group)]
    n = len(group)
    # Prim's algorithm, O(n²): parent[i] is i's neighbour on the tree, reach[i] that edge's length
    in_tree = np.zeros(n, bool)
    in_tree[0] = True
    reach, parent = d[0].copy(), np.zeros(n, int)
    edges = []
    for _ in range(n - 1):
        i = int(np.argmin(np.where(in_tree, np.inf, reach)))
        edges.append((reach[i], parent[i], i))
        in_tree[i] = True
        closer = d[i] < reach
        reach[closer], parent[closer] = d[i][closer], i
    _, a, b = max(edges)
    # the part on b's side of the cut edge: the nodes whose tree path to b does not cross it
    neighbours: dict[int, list[int]] = {}
    for _, p, c in edges:
        if (p, c) != (a, b):
            neighbours.setdefault(p, []).append(c)
            neighbours.setdefault(c, []).append(p)
    side, todo = {b}, [b]
    while todo:
        for j in neighbours.get(todo.pop(), []):
            if j not in side:
                side.add(j)
                todo.append(j)
    far = np.zeros(n, bool)
    far[list(side)] = True
    return group[~far], group[far]

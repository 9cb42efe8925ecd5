"""Scripted PointMass experts: the PointMass prior distributions as waypoint paths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgsd_ros.envs.pointmass import MAX_SPEED, PointMass

RADIUS = 0.8  # end radius of cardinal and diagonal lines
SHORT_RADIUS = 0.4  # where the short reaches of ``stops`` stop
OUT_RADIUS = 0.5  # how far ``outback``'s modes go out
TRUNK_RADIUS = 0.5  # where bifurcate's diagonals split
BRANCH_LENGTH = 0.35  # length of each bifurcate branch
BRANCH_ANGLE = 30.0  # degrees either side of the diagonal


@dataclass(frozen=True)
class Mode:
    """One behaviour of a prior distribution: a label and its waypoints (metres)."""

    label: str
    waypoints: np.ndarray


def _unit(deg: float) -> np.ndarray:
    r = np.radians(deg)
    return np.array([np.cos(r), np.sin(r)])


def modes(dist: str) -> list[Mode]:
    """The modes of a shipped prior distribution (one of ``DISTRIBUTIONS``)."""
    if dist == "cardinal":
        return [Mode(f"cardinal_{a}", RADIUS * _unit(a)[None]) for a in (0, 90, 180, 270)]
    if dist == "diagonal":
        return [Mode(f"diagonal_{a}", RADIUS * _unit(a)[None]) for a in (45, 135, 225, 315)]
    if dist == "bifurcate":
        out = []
        for a in (45, 135, 225, 315):
            trunk = TRUNK_RADIUS * _unit(a)
            for side, da in (("left", BRANCH_ANGLE), ("right", -BRANCH_ANGLE)):
                end = trunk + BRANCH_LENGTH * _unit(a + da)
                out.append(Mode(f"bifurcate_{a}_{side}", np.stack([trunk, end])))
        return out
    if dist == "detour":
        # Behaviour, not state occupancy: three modes end at the same point by different paths
        # (straight, or round either side), a fourth goes the other way.
        end = np.array([RADIUS, 0.0])
        return [
            Mode("detour_direct", end[None]),
            Mode("detour_north", np.stack([np.array([RADIUS / 2, RADIUS / 2]), end])),
            Mode("detour_south", np.stack([np.array([RADIUS / 2, -RADIUS / 2]), end])),
            Mode("detour_west", -end[None]),
        ]
    if dist == "stops":
        # Modes that share their path and differ only in where they stop: a short and a long
        # reach along each direction (one skill must stop, the other go on).
        return [Mode(f"stops_{a}_{name}", r * _unit(a)[None])
                for a in (0, 180) for name, r in (("short", SHORT_RADIUS), ("long", RADIUS))]
    if dist == "outback":
        # Modes that go out and come back, ending where they began, beside modes that go out
        # and stay: only the order in time tells a return from staying at the start.
        return [
            Mode("outback_0", np.stack([OUT_RADIUS * _unit(0), np.zeros(2)])),
            Mode("outback_90", np.stack([OUT_RADIUS * _unit(90), np.zeros(2)])),
            Mode("out_180", OUT_RADIUS * _unit(180)[None]),
            Mode("out_270", OUT_RADIUS * _unit(270)[None]),
        ]
    raise ValueError(f"dist: expected one of {', '.join(PRIORS)}, got {dist!r}")


#: Table 1's priors: cardinal, diagonal and bifurcate, then the project's own test of behaviour over end points
DISTRIBUTIONS = ("cardinal", "diagonal", "bifurcate", "detour")
#: every prior ``vgsd prior pointmass`` writes: Table 1's and two more behaviour tests
PRIORS = DISTRIBUTIONS + ("stops", "outback")


def waypoint_action(position: np.ndarray, target: np.ndarray, control_period: float) -> np.ndarray:
    """The velocity command that moves straight at ``target``, full speed until it is close."""
    step = MAX_SPEED * control_period
    delta = target - position
    return np.clip(delta / step, -1.0, 1.0)


def rollout_expert(
    env: PointMass, mode: Mode, rng: np.random.Generator, angle_jitter_deg: float = 3.0
) -> np.ndarray:
    """One expert episode along ``mode``: positions, shape (episode_length + 1, 2).

    Each episode turns the mode's waypoints by a small random angle so the prior is a
    distribution, not one path repeated.
    """
    theta = np.radians(rng.uniform(-angle_jitter_deg, angle_jitter_deg))
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    waypoints = mode.waypoints @ rot.T
    x = env.reset(seed=int(rng.integers(2**31)))
    path = [x]
    w = 0
    for _ in range(env.episode_length):
        if w < len(waypoints) - 1 and np.linalg.norm(waypoints[w] - x) < 0.02:
            w += 1
        x = env.step(waypoint_action(x, waypoints[w], env.control_period))
        path.append(x)
    return np.stack(path)

"""Scripted PointMass experts: the PointMass prior distributions as waypoint paths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgsd_ros.envs.pointmass import MAX_SPEED, START_NOISE, PointMass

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


def modes(dist: str, seed: int = 0) -> list[Mode]:
    """The modes of a prior distribution (one of ``PRIORS``; a random layout's drawn from ``seed``)."""
    if dist in RANDOM_LAYOUTS:
        return random_modes(dist, seed)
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
        return [
            Mode(f"stops_{a}_{name}", r * _unit(a)[None])
            for a in (0, 180)
            for name, r in (("short", SHORT_RADIUS), ("long", RADIUS))
        ]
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


def random_modes(layout: str, seed: int) -> list[Mode]:
    """Modes at random angles and lengths (one of ``RANDOM_LAYOUTS``, drawn from ``seed``), for
    priors whose modes lie anywhere, not on the axes and diagonals the defaults were tuned on:

    - ``rays``: three straight reaches of 0.5–0.9 m, at least 60° apart;
    - ``arcs``: three quarter-circle-like bends (a chord of 0.6–0.85 m bowed 25–40° to one side);
    - ``returns``: two reaches out 0.3–0.45 m and back (within an episode at the free mover's
      speed), beside one that goes out and stays.
    """
    rng = np.random.default_rng(seed)
    while True:  # angles at least 60° apart, so that the modes are distinct behaviours
        angles = np.sort(rng.uniform(0.0, 360.0, 3))
        if np.diff(np.r_[angles, angles[0] + 360.0]).min() >= 60.0:
            break
    if layout == "rays":
        return [Mode(f"ray_{a:.0f}", rng.uniform(0.5, 0.9) * _unit(a)[None]) for a in angles]
    if layout == "arcs":
        out = []
        for a in angles:
            chord, bow = rng.uniform(0.6, 0.85), rng.choice([-1.0, 1.0]) * rng.uniform(25.0, 40.0)
            # six waypoints on the circular arc from the start to the chord's end that leaves at
            # a + bow: the chord to the arc's point a fraction s along is 2r·sin(|bow|·s) long,
            # at a + bow·(1 − s)
            r = chord / (2 * np.sin(np.radians(abs(bow))))
            points = [
                2 * r * np.sin(np.radians(abs(bow)) * s) * _unit(a + bow * (1 - s)) for s in np.linspace(0, 1, 7)[1:]
            ]
            out.append(Mode(f"arc_{a:.0f}_{'left' if bow > 0 else 'right'}", np.stack(points)))
        return out
    if layout == "returns":
        lengths = rng.uniform(0.3, 0.45, 3)
        out = [Mode(f"return_{a:.0f}", np.stack([r * _unit(a), np.zeros(2)])) for a, r in zip(angles[:2], lengths[:2])]
        return out + [Mode(f"stay_{angles[2]:.0f}", lengths[2] * _unit(angles[2])[None])]
    raise ValueError(f"layout: expected one of {', '.join(RANDOM_LAYOUTS)}, got {layout!r}")


#: Table 1's priors: cardinal, diagonal and bifurcate, then the project's own test of behaviour over end points
DISTRIBUTIONS = ("cardinal", "diagonal", "bifurcate", "detour")
#: layouts of modes at random angles and lengths (``random_modes``; ``vgsd prior --seed`` draws them)
RANDOM_LAYOUTS = ("rays", "arcs", "returns")
#: every prior ``vgsd prior pointmass`` writes: Table 1's, two more behaviour tests and the random layouts
PRIORS = DISTRIBUTIONS + ("stops", "outback") + RANDOM_LAYOUTS
#: who moves in the prior: the robot itself (its snapped commands), or a free mover gliding
#: straight between waypoints at any speed and angle, as a video of another body shows
MOVERS = ("robot", "free")
GLIDE_SPEED = 0.8  # the free mover's speed, a fraction of the robot's top speed along an axis


def waypoint_action(position: np.ndarray, target: np.ndarray, control_period: float) -> np.ndarray:
    """The velocity command that moves straight at ``target``, full speed until it is close."""
    step = MAX_SPEED * control_period
    delta = target - position
    return np.clip(delta / step, -1.0, 1.0)


def jittered_waypoints(mode: Mode, rng: np.random.Generator, angle_jitter_deg: float) -> np.ndarray:
    """``mode``'s waypoints turned about the start by a random angle within ±``angle_jitter_deg``,
    so a prior is a distribution, not one path repeated."""
    theta = np.radians(rng.uniform(-angle_jitter_deg, angle_jitter_deg))
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return mode.waypoints @ rot.T


def glide_path(
    mode: Mode,
    rng: np.random.Generator,
    episode_length: int,
    control_period: float,
    angle_jitter_deg: float = 3.0,
    speed: float = GLIDE_SPEED,
) -> np.ndarray:
    """One episode of a free mover along ``mode`` (``MOVERS``): straight lines between the
    waypoints at ``speed`` × the robot's top axis speed, in any direction, whatever commands the
    robot can give; positions (episode_length + 1) × 2, turned by a small random angle."""
    waypoints = jittered_waypoints(mode, rng, angle_jitter_deg)
    x = rng.uniform(-START_NOISE, START_NOISE, size=2)  # where the robot's own episodes start
    path, w, step = [x], 0, speed * MAX_SPEED * control_period
    for _ in range(episode_length):
        left = step
        while left > 0 and w < len(waypoints):  # glide on through waypoints passed within a step
            delta = waypoints[w] - x
            d = np.linalg.norm(delta)
            if d <= left:
                x, left, w = waypoints[w].copy(), left - d, w + 1
            else:
                x, left = x + delta / d * left, 0.0
        path.append(x.copy())
    return np.stack(path)


def rollout_expert(env: PointMass, mode: Mode, rng: np.random.Generator, angle_jitter_deg: float = 3.0) -> np.ndarray:
    """One expert episode along ``mode``, its waypoints turned by a small random angle
    (``jittered_waypoints``): positions, shape (episode_length + 1, 2)."""
    waypoints = jittered_waypoints(mode, rng, angle_jitter_deg)
    x = env.reset(seed=int(rng.integers(2**31)))
    path = [x]
    w = 0
    for _ in range(env.episode_length):
        if w < len(waypoints) - 1 and np.linalg.norm(waypoints[w] - x) < 0.02:
            w += 1
        x = env.step(waypoint_action(x, waypoints[w], env.control_period))
        path.append(x)
    return np.stack(path)

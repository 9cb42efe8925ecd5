"""Phase 2 in process: skill acquisition without a task reward, for VGSD and the baselines alike
(every one a ``learner.DDPGLearner``: URLB's "meta" interface, ``init_meta`` and ``act``, and
``learn``, every update due after one more episode)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.base import Env
from vgsd_ros.learning.actor_process import ActorPool, EpisodePlan
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.finite import check_finite_metrics
from vgsd_ros.learning.learner import DDPGLearner
from vgsd_ros.learning.module_state import module_weights
from vgsd_ros.learning.prior_demos import rehearsal_paths

Logger = Callable[[str, dict[str, float], int], None]


#: each seed-phase random command is held 1..this many steps (``held_uniform_actions``): single-step
#: draws average out (PointMass: about 0.2 m in 50 steps), held ones travel far (docs/decisions.md)
SEED_HOLD_MAX = 50
#: the replay keeps at most this many env steps (URLB's 1M)
REPLAY_SIZE = 1_000_000


def held_uniform_actions(steps: int, dim: int, hold_max: int, rng: np.random.Generator) -> np.ndarray:
    """``steps`` × ``dim`` uniform random actions, each held for a duration drawn uniformly in
    1..``hold_max`` steps.

    A fresh action every step is a random walk that stays within a few step lengths of the start
    (PointMass: about 0.2 m in 50 steps); held actions also travel far in straight lines, so the
    critic sees from the start what lies along the prior's paths, not only around the origin.
    """
    return held_draws(steps, hold_max, rng, lambda: rng.uniform(-1.0, 1.0, size=dim), (dim,))


def held_draws(
    steps: int, hold_max: int, rng: np.random.Generator, draw: Callable[[], Any], shape: tuple[int, ...] = ()
) -> np.ndarray:
    """``steps`` values of ``draw()``, each held for a duration drawn uniformly in 1..``hold_max``."""
    out = np.empty((steps, *shape))
    t = 0
    while t < steps:
        hold = int(rng.integers(1, max(hold_max, 1) + 1))
        out[t : t + hold] = draw()
        t += hold
    return out


def exploration_stddev(cfg: VGSDConfig, step: int) -> float:
    """The exploration noise at phase-2 step ``step``: ``stddev`` until the seed phase ends, then
    linear to ``stddev_final`` at ``train_steps`` (DrQ-v2's schedule).

    The critic learns from what the noisy policy did. With PointMass's snapped commands, noise of
    0.4 changes an axis's command on about half the steps, so late in training the data hardly
    holds the noise-free policy's own paths (ten steps of standing still, both axes at full speed
    along a diagonal), and the critic read them far below the returns they earn.
    """
    span = max(cfg.train_steps - cfg.seed_frames, 1)
    frac = min(max((step - cfg.seed_frames) / span, 0.0), 1.0)
    return cfg.stddev + frac * (cfg.stddev_final - cfg.stddev)


def episode_distances(obs: np.ndarray, skill: int) -> dict[str, float]:
    """How far an episode went from its start (observation units: metres on PointMass), at its end
    and at most, tagged by its skill: each skill's behaviour over phase 2 as a TensorBoard curve.
    A skill that first runs past its mode and then settles short shows as max above end."""
    d = np.linalg.norm(obs - obs[0], axis=1)
    return {f"skill_{skill}/end_distance": float(d[-1]), f"skill_{skill}/max_distance": float(d.max())}


def collect_episode(
    env: Env,
    agent: DDPGLearner,
    skill: int,
    explore: bool,
    rng: np.random.Generator,
    uniform: bool = False,
    observe: Callable[[Env], None] | None = None,
    skill_path: np.ndarray | None = None,
    track: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One episode under ``skill``: observations (T+1) × D and actions T × A (``uniform``: the
    seed phase's held random actions instead of the policy's; ``skill_path``: a skill for each
    step instead, T of them, where with ``uniform`` a negative one takes the held random action;
    ``track``: joint positions T+1 × J to follow closed loop with the controller's one-step
    commands instead, ``Env.command_towards``; ``observe(env)`` is called after the reset and
    after every step, to record more than the observations)."""
    obs = [env.reset(seed=int(rng.integers(2**31)))]
    if observe:
        observe(env)
    actions = []
    history = agent.act_history  # a policy that reads recent states gets them
    seed_actions = (
        held_uniform_actions(env.episode_length, env.action_spec.dim, SEED_HOLD_MAX, rng) if uniform else None
    )
    for t in range(env.episode_length):
        if track is not None:
            a = env.command_towards(env.joint_positions(), track[min(t + 1, len(track) - 1)])
        elif seed_actions is not None and (skill_path is None or skill_path[t] < 0):
            a = seed_actions[t]
        else:
            z = skill if skill_path is None else int(skill_path[t])
            a = agent.act(np.stack(obs[-history:]) if history > 1 else obs[-1], z, explore)
        actions.append(a)
        obs.append(env.step(a))
        if observe:
            observe(env)
    return np.stack(obs), np.stack(actions)


def train_skills(
    agent: DDPGLearner,
    env: Env,
    prior: EpisodeIndex,
    steps: int,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
    start_step: int = 0,
    replay: EpisodeReplay | None = None,
    checkpoint: Callable[[EpisodeReplay, int], None] | None = None,
    checkpoint_every: int = 0,
    actor: ActorPool | None = None,
) -> EpisodeReplay:
    """Collect episodes under skills from ``init_meta`` (held random actions for the first
    ``seed_frames`` steps, the first of them rehearsing the prior's demonstrations where the
    learner has them: ``prior_demos.rehearsal_paths``), and after each one run the learner's updates.

    ``replay`` continues an earlier call's (a run resumed from its run directory); ``checkpoint
    (replay, step)`` is called every ``checkpoint_every`` env steps, so a long run that stops
    loses at most that much. With ``actor`` (an ``ActorPool``), episodes are collected there, the
    next ones while the learner learns from the last (``env`` is then read for its shape only)."""
    cfg = agent.cfg
    torch.manual_seed(cfg.seed + 1 + start_step)
    # a resumed run draws afresh, not its first episodes' draws again
    rng = np.random.default_rng(cfg.seed + 1 + start_step)
    if replay is None:
        replay = EpisodeReplay(
            min(REPLAY_SIZE, steps + env.episode_length), env.episode_length, agent.obs_dim, agent.action_dim
        )
    planned: list[int] = []  # the skills of the episodes asked of ``actor``, oldest first
    T = env.episode_length
    # the seed phase's first episodes rehearse the prior's demonstrations (prior_demos.rehearsal_paths)
    rehearse = rehearsal_paths(agent, env) if start_step < cfg.seed_frames else None
    rehearsed: list[tuple[np.ndarray, np.ndarray]] = []

    def track(episode: int) -> np.ndarray | None:
        return rehearse[episode] if rehearse is not None and episode < len(rehearse) else None

    def submit(at: int) -> None:  # the episode from env step ``at``, with the actor's newest weights
        skill = agent.init_meta(rng)
        planned.append(skill)
        actor.submit(
            EpisodePlan(
                skill,
                at < cfg.seed_frames,
                exploration_stddev(cfg, at),
                int(rng.integers(2**31)),
                module_weights(agent.actor),
                track((at - start_step) // T),
            )
        )

    step = 0
    if actor is not None:
        actor.load_learner(module_weights(agent))
        for ahead in range(0, min(actor.depth * T, steps), T):
            submit(start_step + ahead)
    while step < steps:
        tracked = track(step // T)  # this episode's demonstration to rehearse, or None
        if actor is None:
            skill = agent.init_meta(rng)
            agent.set_exploration(exploration_stddev(cfg, start_step + step))
            seeding = start_step + step < cfg.seed_frames
            obs, act = collect_episode(env, agent, skill, explore=True, rng=rng, uniform=seeding, track=tracked)
        else:
            obs, act = actor.receive()
            skill = planned.pop(0)
            if step + actor.depth * T < steps:  # keep ``depth`` episodes asked for ahead
                submit(start_step + step + actor.depth * T)
        replay.add_episode(obs, act, skill)
        if tracked is not None:
            rehearsed.append((obs, act))
            if len(rehearsed) == len(rehearse):  # what the robot did replaces the prior's demonstrations
                agent.use_prior_demos(
                    np.stack([o for o, _ in rehearsed]), np.stack([a for _, a in rehearsed]).astype(np.float32)
                )
        step += env.episode_length
        if progress:
            progress(env.episode_length)
        if log:
            log("episode", episode_distances(obs, skill), start_step + step)
        if start_step + step < cfg.seed_frames:
            continue
        m = agent.learn(replay, prior, rng)
        check_finite_metrics(m, "train", start_step + step)
        if log:
            log("train", m, start_step + step)
        if (
            checkpoint
            and checkpoint_every
            and step < steps
            and step // checkpoint_every != (step - env.episode_length) // checkpoint_every
        ):
            checkpoint(replay, start_step + step)
    return replay

"""Phase 3: finetune learned skills to an extrinsic task.

Following URLB's finetuning: the pretrained actor and critic are kept, the skill is fixed for
the whole phase (here the one whose noise-free rollout earns the most task reward), and DDPG
continues on the task reward alone. A learner from scratch gets the seed phase of held random
actions first, as in phase 2; a pretrained one acts with its policy from the first step, and its
critic learns the task alone for ``finetune_critic_warmup`` steps before the actor follows it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.base import Env
from vgsd_ros.learning.train import SkillLearner, collect_episode, held_draws

Logger = Callable[[str, dict[str, float], int], None]

REACH_RADIUS = 0.1  # m, the default radius of a reach task's target region
SUCCESS_RATE = 0.8  # the success rate "steps to success" is counted to


@dataclass(frozen=True)
class Region:
    """A disc of ``radius`` around ``centre`` in the first observation dimensions."""

    centre: tuple[float, ...]
    radius: float

    def inside(self, raw: torch.Tensor) -> torch.Tensor:
        centre = torch.as_tensor(self.centre, dtype=raw.dtype)
        return (raw[..., : len(self.centre)] - centre).norm(dim=-1) < self.radius


@dataclass(frozen=True)
class ReachTask:
    """Reach a disc of ``radius`` around ``target`` (the first observation dimensions) and stay:
    reward 1 for each step that ends inside it, success when the episode ends inside it. With
    ``avoid`` the task asks for a path too: each step that ends inside one of those discs costs
    1, and an episode that enters one does not succeed."""

    target: tuple[float, ...]
    radius: float = REACH_RADIUS
    avoid: tuple[Region, ...] = ()

    @property
    def name(self) -> str:
        out = "reach:" + ",".join(f"{v:g}" for v in self.target) + (f",r={self.radius:g}" if self.radius != REACH_RADIUS else "")
        return out + "".join(";avoid:" + ",".join(f"{v:g}" for v in a.centre) + f",r={a.radius:g}" for a in self.avoid)

    def inside(self, raw: torch.Tensor) -> torch.Tensor:
        return Region(self.target, self.radius).inside(raw)

    def entered(self, raw: torch.Tensor) -> torch.Tensor:
        """Whether each state lies in a disc to avoid."""
        out = torch.zeros(raw.shape[:-1], dtype=torch.bool)
        for region in self.avoid:
            out |= region.inside(raw)
        return out

    def reward(self, raw_next: torch.Tensor) -> torch.Tensor:
        """B × n × D raw next states → B × n rewards."""
        return self.inside(raw_next).to(raw_next.dtype) - self.entered(raw_next).to(raw_next.dtype)

    def success(self, path: np.ndarray) -> bool:
        path = torch.as_tensor(path)
        return bool(self.inside(path[-1])[()]) and not bool(self.entered(path).any())


_NUMBERS = r"[-+0-9.eE]+(?:\s*,\s*[-+0-9.eE]+)*?"
_REACH = re.compile(rf"^reach:\s*(?P<xy>{_NUMBERS})(?:\s*,\s*r\s*=\s*(?P<r>[0-9.eE+-]+))?\s*$")
_AVOID = re.compile(rf"^avoid:\s*(?P<xy>{_NUMBERS})\s*,\s*r\s*=\s*(?P<r>[0-9.eE+-]+)\s*$")
TASK_SYNTAX = "'reach:X,Y' or 'reach:X,Y,r=R' (metres), then any number of ';avoid:X,Y,r=R'"


def parse_task(text: str) -> ReachTask:
    """``reach:X,Y`` (optionally ``,r=R``), then optionally ``;avoid:X,Y,r=R`` (one or more):
    the task names ``vgsd finetune --task`` takes."""
    head, *avoids = [part.strip() for part in text.split(";")]
    m = _REACH.match(head)
    if not m:
        raise ValueError(f"task: expected {TASK_SYNTAX}, got {text!r}")
    target = tuple(float(v) for v in m["xy"].split(","))
    radius = float(m["r"]) if m["r"] else REACH_RADIUS
    regions = []
    for part in avoids:
        a = _AVOID.match(part)
        if not a:
            raise ValueError(f"task {text!r}: expected {TASK_SYNTAX}; {part!r} is not 'avoid:X,Y,r=R'")
        regions.append(Region(tuple(float(v) for v in a["xy"].split(",")), float(a["r"])))
    if radius <= 0 or any(r.radius <= 0 for r in regions):
        raise ValueError(f"task {text!r}: every radius must be positive")
    if any(len(r.centre) != len(target) for r in regions):
        raise ValueError(f"task {text!r}: a region to avoid needs as many coordinates as the target ({len(target)})")
    return ReachTask(target, radius, tuple(regions))


def success_rate(learner: SkillLearner, env: Env, task: ReachTask, skill: int, episodes: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    return float(np.mean([task.success(collect_episode(env, learner, skill, explore=False, rng=rng)[0]) for _ in range(episodes)]))


def best_skill(learner: SkillLearner, env: Env, task: ReachTask, seed: int = 0, trials: int = 3) -> int:
    """The skill whose ``trials`` rollouts, with the exploration noise finetuning acts with, earn
    the most task reward; where none earns any (a sparse task off every skill's path, or one whose
    only reward on them is a penalty), the one whose rollouts end nearest the target. No labels:
    only the task's own reward and target."""
    rng = np.random.default_rng(seed)
    scores = []
    for z in learner.eval_skills():
        paths = [torch.as_tensor(collect_episode(env, learner, z, explore=True, rng=rng)[0]) for _ in range(trials)]
        ret = float(np.mean([task.reward(p[1:]).sum().item() for p in paths]))
        end = float(np.mean([(p[-1, :len(task.target)] - torch.as_tensor(task.target, dtype=p.dtype)).norm().item() for p in paths]))
        scores.append((max(ret, 0.0), -end))  # penalties alone earn nothing: then the nearest end decides
    return learner.eval_skills()[max(range(len(scores)), key=scores.__getitem__)]


def exploration_episode(learner: SkillLearner, env: Env, scheme: str, skills: list[int],
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One seed-phase episode: ``random`` held random commands; ``skills`` one of ``skills``
    acting with the exploration noise; ``skill_paths`` a path of them, each held
    1..seed_hold_max steps as the random commands are; ``springboard`` the first of ``skills``
    for a random number of steps (0..T), then held random commands."""
    T = env.episode_length
    if scheme == "random":
        return collect_episode(env, learner, skills[0], explore=True, rng=rng, uniform=True)
    if scheme == "skills":
        return collect_episode(env, learner, int(rng.choice(skills)), explore=True, rng=rng)
    if scheme == "skill_paths":
        path = held_draws(T, learner.cfg.seed_hold_max, rng, lambda: rng.choice(skills)).astype(int)
        return collect_episode(env, learner, skills[0], explore=True, rng=rng, skill_path=path)
    if scheme == "springboard":
        switch = int(rng.integers(0, T + 1))
        path = np.array([skills[0]] * switch + [-1] * (T - switch))  # -1: the held random command
        return collect_episode(env, learner, skills[0], explore=True, rng=rng, uniform=True, skill_path=path)
    raise ValueError(f"exploration_episode: unknown scheme {scheme!r}; expected random, skills, skill_paths or springboard")


def finetune(
    learner: SkillLearner,
    env: Env,
    task: ReachTask,
    steps: int,
    pretrained: bool = True,
    eval_every: int = 1000,
    eval_episodes: int = 10,
    seed: int = 0,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
    skill: int | None = None,
) -> dict:
    """Finetune ``learner`` in place; returns the skill used and the learning curve
    (success rate of noise-free episodes every ``eval_every`` steps, from step 0), and the step
    at which the first episode earning task reward began (None if none did: the task was never
    found). ``skill``: the one to finetune (a goal-conditioned learner's goal); None:
    ``best_skill``'s choice."""
    cfg = learner.cfg
    # From scratch phase 3 explores as phase 2 starts (``stddev``); from learned skills it keeps
    # the noise phase 2 ended on (``stddev_final``): with 0.4 the critic learns the returns of a
    # policy far from the skill's noise-free one, and the actor, ascending it, loses the skill.
    # ``finetune_stddev`` widens that where the task lies off the skills' paths.
    # ``finetune_keep: actor`` keeps only the learned actor: a fresh critic, and scratch's schedule.
    fresh_critic = pretrained and cfg.finetune_keep == "actor"
    as_scratch = not pretrained or fresh_critic
    learner.ddpg.stddev = cfg.stddev if as_scratch else (cfg.finetune_stddev or cfg.stddev_final)
    # The pretrained critic values the intrinsic reward: the actor ascending it before it has
    # learnt the task's values drops the skill it started from (success 1.0 → 0.0 within 500 steps).
    warmup = 0 if as_scratch else cfg.finetune_critic_warmup
    torch.manual_seed(seed + 11)
    rng = np.random.default_rng(seed + 11)
    if skill is None:
        skill = best_skill(learner, env, task, seed) if pretrained else learner.eval_skills()[0]
    if fresh_critic:
        learner.ddpg.reset_critic()
    for group in learner.ddpg.actor_opt.param_groups:
        group["lr"] = cfg.finetune_actor_lr or cfg.actor_lr
    replay = EpisodeReplay(steps + env.episode_length, env.episode_length, learner.obs_dim, learner.action_dim)
    seed_frames = (cfg.finetune_seed_frames or cfg.seed_frames) if as_scratch else 0
    curve = [(0, success_rate(learner, env, task, skill, eval_episodes, seed + 1000))]
    explorers = learner.eval_skills()  # the skills the seed phase may act by
    step, first_reward = 0, None
    while step < steps:
        # The seed phase, with a fresh critic and ``finetune_seed`` other than random: every other
        # episode explores by the learned skills (``exploration_episode``), the rest by held
        # random commands. Each is stored under the finetuned skill: the task reward reads states
        # only, so it is that skill's data too. Skills alone (``skills``, ``skill_paths``) hold to
        # the prior's paths through the noise and find little off them; ``springboard`` carries
        # the episode along the finetuned skill's path, and random commands go on from there,
        # which finds targets past a mode's end (probes/finetune_exploration.py).
        if step < seed_frames:
            by_skill = fresh_critic and cfg.finetune_seed != "random" and step // env.episode_length % 2 == 1
            scheme = cfg.finetune_seed if by_skill else "random"
            obs, act = exploration_episode(learner, env, scheme, [skill] if scheme == "springboard" else explorers, rng)
        else:
            obs, act = collect_episode(env, learner, skill, explore=True, rng=rng)
        replay.add_episode(obs, act, skill)
        if first_reward is None and bool((task.reward(torch.as_tensor(obs[1:])) > 0).any()):
            first_reward = step  # the episode that began here earned task reward: exploration found the task
        step += env.episode_length
        if progress:
            progress(env.episode_length)
        if step >= seed_frames:
            learner.ddpg.learn_actor = step > warmup
            for _ in range(env.episode_length // cfg.update_every):
                metrics = learner.update(replay, rng, task_reward=task.reward)
            if log:
                log("finetune", metrics, step)
        if step % eval_every < env.episode_length or step >= steps:
            curve.append((step, success_rate(learner, env, task, skill, eval_episodes, seed + 1000)))
            if log:
                log("finetune", {"success_rate": curve[-1][1]}, step)
    learner.ddpg.learn_actor = True
    return {"task": task.name, "skill": int(skill), "curve": curve, "steps_to_success": steps_to(curve, SUCCESS_RATE),
            "first_reward_step": first_reward}


def steps_to(curve: list[tuple[int, float]], rate: float) -> int | None:
    """The first step at which the curve reaches ``rate`` (None if it never does)."""
    return next((s for s, r in curve if r >= rate), None)

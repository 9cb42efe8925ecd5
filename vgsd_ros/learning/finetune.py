"""Phase 3: finetune learned skills to an extrinsic task.

Following URLB's finetuning: the pretrained actor and critic are kept, the skill is fixed for
the whole phase (here the one ``rank_skills`` puts first by its trial rollouts; with
``finetune_seed: search``, the code mixing two skills that ``CodeSearch`` finds), and DDPG
continues on the task reward alone. A learner from scratch gets the seed phase of held random
actions first, as in phase 2; a pretrained one acts with its policy from the first step, and its
critic learns the task alone for ``finetune_critic_warmup`` steps before the actor follows it
(with ``finetune_keep: actor``, a fresh critic, those steps follow the seed phase).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import torch

from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.base import Env
from vgsd_ros.envs.kitchen import OBJECT_JOINTS, TASKS, task_progress, tasks_achieved
from vgsd_ros.learning.ddpg import Actor
from vgsd_ros.learning.learner import DDPGLearner
from vgsd_ros.learning.train import SEED_HOLD_MAX, collect_episode, held_draws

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
    state_dim: ClassVar[int] = 0  # it reads the observations alone

    def state(self, env: Env) -> np.ndarray:
        return np.zeros(0)

    @property
    def name(self) -> str:
        out = (
            "reach:"
            + ",".join(f"{v:g}" for v in self.target)
            + (f",r={self.radius:g}" if self.radius != REACH_RADIUS else "")
        )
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

    def nearness(self, path: torch.Tensor) -> float:
        """Minus the distance of the path's end to the target."""
        return -(path[-1, : len(self.target)] - torch.as_tensor(self.target).to(path.dtype)).norm().item()


@dataclass(frozen=True)
class ObjectTask:
    """One of the kitchen's tasks (``envs.kitchen.TASKS``): reward 1 for each step that ends with
    its object joint at the goal (R3M's test), success as ``vgsd eval`` scores an episode
    (``tasks_achieved``). It reads the env's object joints, recorded beside each observation
    (``state``; the policy never sees them): the task's success from ``object_states``."""

    name: str
    state_dim: ClassVar[int] = len(OBJECT_JOINTS)

    def state(self, env: Env) -> np.ndarray:
        return env.object_positions()

    def _joint(self, path: torch.Tensor) -> torch.Tensor:
        return path[..., path.shape[-1] - self.state_dim + OBJECT_JOINTS.index(TASKS[self.name].joint)]

    def reward(self, raw_next: torch.Tensor) -> torch.Tensor:
        """B × n × (D + E) next states, their object joints last → B × n rewards."""
        task = TASKS[self.name]
        return ((self._joint(raw_next) - task.goal).abs() < task.tolerance).to(raw_next.dtype)

    def success(self, path: np.ndarray) -> bool:
        return self.name in tasks_achieved(np.asarray(path)[:, -self.state_dim :])

    def nearness(self, path: torch.Tensor) -> float:
        """How far the object joint got towards its goal, at best (``task_progress``)."""
        return task_progress(path[:, -self.state_dim :].numpy())[self.name]


Task = ReachTask | ObjectTask


_NUMBERS = r"[-+0-9.eE]+(?:\s*,\s*[-+0-9.eE]+)*?"
_REACH = re.compile(rf"^reach:\s*(?P<xy>{_NUMBERS})(?:\s*,\s*r\s*=\s*(?P<r>[0-9.eE+-]+))?\s*$")
_AVOID = re.compile(rf"^avoid:\s*(?P<xy>{_NUMBERS})\s*,\s*r\s*=\s*(?P<r>[0-9.eE+-]+)\s*$")
TASK_SYNTAX = (
    "'reach:X,Y' or 'reach:X,Y,r=R' (metres), then any number of ';avoid:X,Y,r=R'; or a kitchen task, "
    + ", ".join(TASKS)
)


def parse_task(text: str) -> Task:
    """``reach:X,Y`` (optionally ``,r=R``), then optionally ``;avoid:X,Y,r=R`` (one or more), or a
    kitchen task's name: the task names ``vgsd finetune --task`` takes."""
    if text.strip() in TASKS:
        return ObjectTask(text.strip())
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


def task_episode(
    env: Env, learner: DDPGLearner, skill: int, task: Task | None = None, **collect
) -> tuple[np.ndarray, np.ndarray]:
    """``collect_episode``'s observations, each with ``task``'s state after it beside it (T+1 ×
    D + E: what the task's reward and success read), and its actions."""
    if task is None or not task.state_dim:
        return collect_episode(env, learner, skill, **collect)
    states: list[np.ndarray] = []
    obs, act = collect_episode(env, learner, skill, observe=lambda e: states.append(task.state(e)), **collect)
    return np.concatenate([obs, np.stack(states)], 1), act


def success_rate(learner: DDPGLearner, env: Env, task: Task, skill: int, episodes: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    return float(
        np.mean(
            [task.success(task_episode(env, learner, skill, task, explore=False, rng=rng)[0]) for _ in range(episodes)]
        )
    )


Score = tuple[float, float, float]  # episode_score's: success rate, task reward, nearness of the ends


SELECTION_TRIALS = 3  # rollouts of each skill that choose the one to finetune (rank_skills)


def rank_skills(
    learner: DDPGLearner, env: Env, task: Task, seed: int = 0, trials: int | None = None
) -> list[tuple[int, Score]]:
    """The learner's skills, best first, each with its ``episode_score`` over ``trials`` rollouts
    (default SELECTION_TRIALS) with the exploration noise finetuning acts with. No labels: only
    the task's own success, reward and target."""
    rng = np.random.default_rng(seed)
    trials = trials or SELECTION_TRIALS
    scored = [
        (z, episode_score(task, [task_episode(env, learner, z, task, explore=True, rng=rng)[0] for _ in range(trials)]))
        for z in learner.eval_skills()
    ]
    return sorted(scored, key=lambda zs: zs[1], reverse=True)


def episode_score(task: Task, paths: list[np.ndarray]) -> Score:
    """(the fraction of ``paths`` that succeed, their mean task reward, their mean nearness: minus
    the distance of a reach's end to its target, how far a kitchen task's object got), compared
    in that order: success first, since a path that passes through the target earns more reward
    than one that arrives late and stays, and fails; penalties alone earn nothing, so where
    nothing is earned the nearest end decides (a sparse task off every path, or one whose only
    reward on them is a penalty)."""
    paths = [torch.as_tensor(p) for p in paths]
    success = float(np.mean([task.success(p.numpy()) for p in paths]))
    ret = float(np.mean([task.reward(p[1:]).sum().item() for p in paths]))
    return success, max(ret, 0.0), float(np.mean([task.nearness(p) for p in paths]))


def best_skill(learner: DDPGLearner, env: Env, task: Task, seed: int = 0, trials: int | None = None) -> int:
    """The skill ``rank_skills`` puts first."""
    return rank_skills(learner, env, task, seed, trials)[0][0]


CODE_WEIGHTS = (0.0, 0.5, 0.75, 1.0, 1.25)  # the weights ``skill_code_grid`` gives each of two skills


def pair_code(num_skills: int, pair: tuple[int, int], weights: tuple[float, float]) -> torch.Tensor:
    """The skill code (K weights in place of a one-hot input) with ``weights`` on the two skills of ``pair``."""
    code = torch.zeros(num_skills)
    code[pair[0]], code[pair[1]] = weights
    return code


def skill_code_grid(first: int, second: int, num_skills: int) -> list[torch.Tensor]:
    """Skill codes mixing two skills: every pair of ``CODE_WEIGHTS`` on ``first`` and ``second``
    but nothing and the plain ``second``, nearest ``first``'s own code first (so the first is
    ``first`` itself). Between two skills' codes the actor goes between their paths, and past 1
    further along them (docs/results.md)."""
    pair = (first, second)
    codes = [
        pair_code(num_skills, pair, (a, b))
        for a in CODE_WEIGHTS
        for b in CODE_WEIGHTS
        if (a, b) not in {(0.0, 0.0), (0.0, 1.0)}
    ]
    own = pair_code(num_skills, pair, (1.0, 0.0))
    return sorted(codes, key=lambda c: (c - own).norm().item())


def exploration_episode(
    learner: DDPGLearner, env: Env, scheme: str, skills: list[int], rng: np.random.Generator, task: Task | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One seed-phase episode (``task_episode``'s, with ``task``'s state): ``random`` held random
    commands; ``skills`` one of ``skills`` acting with the exploration noise; ``skill_paths`` a
    path of them, each held 1..SEED_HOLD_MAX steps as the random commands are; ``springboard``
    the first of ``skills`` for a random number of steps (0..T), then held random commands."""
    T = env.episode_length
    if scheme == "random":
        return task_episode(env, learner, skills[0], task, explore=True, rng=rng, uniform=True)
    if scheme == "skills":
        return task_episode(env, learner, int(rng.choice(skills)), task, explore=True, rng=rng)
    if scheme == "skill_paths":
        path = held_draws(T, SEED_HOLD_MAX, rng, lambda: rng.choice(skills)).astype(int)
        return task_episode(env, learner, skills[0], task, explore=True, rng=rng, skill_path=path)
    if scheme == "springboard":
        switch = int(rng.integers(0, T + 1))
        path = np.array([skills[0]] * switch + [-1] * (T - switch))  # -1: the held random command
        return task_episode(env, learner, skills[0], task, explore=True, rng=rng, uniform=True, skill_path=path)
    raise ValueError(
        f"exploration_episode: unknown scheme {scheme!r}; expected random, skills, skill_paths or springboard"
    )


def skill_text(skill: int, code: dict | None) -> str:
    """``3`` for a plain skill, ``3×0.75 + 1×0.75`` for one acting as a code (``CodeSearch.found``;
    its keys ints, or strings as JSON gives them back)."""
    if not code or {str(z): w for z, w in code.items()} == {str(skill): 1.0}:
        return str(skill)
    return " + ".join(f"{z}×{w:g}" for z, w in code.items())


REFINE_STEP = 0.125  # the compass search's first step on a weight: half the grid's spacing
REFINE_EPISODES = 12  # at most this many episodes refine the grid's best (the rest of the seed phase springboards)


@dataclass
class CodeSearch:
    """``finetune_seed: search``: the seed phase's skill episodes try the codes of
    ``skill_code_grid`` in turn, then refine the best one by a compass search on its two
    weights (steps of ``REFINE_STEP``, halved when no neighbour scores higher; at most
    ``REFINE_EPISODES``), one noise-free episode a code (as evaluation acts); ``skill`` acts as
    the best-scoring code so far (``episode_score``; a later code must score higher), and the
    search ends once that code's episode succeeds. It needs no steps beyond the seed phase's,
    and no gradient step, for a task between or past two skills' paths. Scored with the noise,
    one lucky episode displaced a code that succeeds (success 1.0 → 0.0 before any update)."""

    actor: Actor
    pair: tuple[int, int]  # the skills mixed; the first is the one finetuned, which acts as the code
    codes: list[torch.Tensor]  # still to try
    columns: torch.Tensor  # the actor's skill weights before any code was set
    best: torch.Tensor
    best_score: Score = (-np.inf, -np.inf, -np.inf)
    solved: bool = False
    refine_left: int = REFINE_EPISODES
    step: float = REFINE_STEP
    round_start: torch.Tensor | None = None
    tried: set[tuple[float, ...]] = field(default_factory=set)

    @classmethod
    def over(cls, actor: Actor, ranked: list[tuple[int, Score]]) -> CodeSearch:
        """The search over the two best-ranked skills' mixtures."""
        (first, _), (second, _) = ranked[:2]
        codes = skill_code_grid(first, second, actor.num_skills)
        return cls(actor, (first, second), codes, actor.skill_columns(), codes[0])

    @property
    def skill(self) -> int:
        return self.pair[0]

    @property
    def live(self) -> bool:
        """Whether a code is left to try: none has succeeded, and the grid or the refinement goes on."""
        return not self.solved and (bool(self.codes) or self.refine())

    def refine(self) -> bool:
        """Queue the best code's untried neighbours, a step up and down on either weight, once
        the queued codes are spent; False when none is left. A search of another design
        overrides it with its own proposals."""
        while self.refine_left > 0 and self.step >= REFINE_STEP / 4:
            if self.round_start is not None and torch.equal(self.round_start, self.best):
                self.step /= 2  # the last round found nothing better: a finer step
            self.round_start = self.best.clone()
            for z in self.pair:
                for sign in (1.0, -1.0):
                    code = self.best.clone()
                    code[z] = max(0.0, float(code[z]) + sign * self.step)
                    if tuple(code.tolist()) not in self.tried and code.any():
                        self.codes.append(code)
            if self.codes:
                return True
        return False

    def episode(
        self, learner: DDPGLearner, env: Env, task: Task, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """One episode by the next untried code; then the skill acts as the best code so far."""
        code = self.codes.pop(0)
        if self.round_start is not None:
            self.refine_left -= 1
        self.tried.add(tuple(code.tolist()))
        self.actor.set_skill_code(self.skill, code, self.columns)
        obs, act = task_episode(env, learner, self.skill, task, explore=False, rng=rng)
        score = episode_score(task, [obs])
        if score > self.best_score:
            self.best, self.best_score, self.solved = code, score, score[0] == 1.0
        self.actor.set_skill_code(self.skill, self.best, self.columns)
        return obs, act

    def found(self) -> dict[int, float]:
        """The best code's weights, by skill (the plain skill: {skill: 1.0})."""
        return {int(z): round(float(w), 4) for z, w in enumerate(self.best) if w != 0}


def finetune(
    learner: DDPGLearner,
    env: Env,
    task: Task,
    steps: int,
    pretrained: bool = True,
    eval_every: int = 1000,
    eval_episodes: int = 10,
    seed: int = 0,
    log: Logger | None = None,
    progress: Callable[[int], None] | None = None,
    skill: int | None = None,
) -> dict:
    """Finetune ``learner`` in place; returns the skill used (and the code it acted as, with
    ``finetune_seed: search``), the learning curve (success rate of noise-free episodes every
    ``eval_every`` steps, from step 0), the step at which the first episode earning task reward
    began (None if none did: the task was never found) and ``selection_steps``, the env steps
    on the task that choosing the skill took before step 0 (``rank_skills``' rollouts; 0 where
    ``skill`` is given or there is nothing to choose). ``skill``: the one to finetune (a
    goal-conditioned learner's goal); None: ``rank_skills``' first."""
    cfg = learner.cfg
    # From scratch phase 3 explores as phase 2 starts (``stddev``); from learned skills it keeps
    # the noise phase 2 ended on (``stddev_final``): with 0.4 the critic learns the returns of a
    # policy far from the skill's noise-free one, and the actor, ascending it, loses the skill.
    # ``finetune_stddev`` widens that where the task lies off the skills' paths.
    # ``finetune_keep: actor`` keeps only the learned actor: a fresh critic, and scratch's schedule.
    fresh_critic = pretrained and cfg.finetune_keep == "actor"
    as_scratch = not pretrained or fresh_critic
    learner.set_exploration(cfg.stddev if as_scratch else (cfg.finetune_stddev or cfg.stddev_final))
    torch.manual_seed(seed + 11)
    rng = np.random.default_rng(seed + 11)
    search, selection_steps = None, 0
    if skill is None and pretrained:
        ranked = rank_skills(learner, env, task, seed)
        skill = ranked[0][0]
        selection_steps = len(ranked) * SELECTION_TRIALS * env.episode_length  # env steps on the task, before step 0
        if fresh_critic and cfg.finetune_seed == "search" and len(ranked) > 1:
            search = CodeSearch.over(learner.actor, ranked)
    elif skill is None:
        skill = learner.eval_skills()[0]
    if fresh_critic:
        learner.reset_critic()
    learner.set_actor_lr(cfg.finetune_actor_lr or cfg.lr)
    replay = EpisodeReplay(
        steps + env.episode_length, env.episode_length, learner.obs_dim, learner.action_dim, task.state_dim
    )
    seed_frames = cfg.seed_frames if as_scratch else 0
    # The pretrained critic values the intrinsic reward, a fresh one nothing yet: the actor
    # ascending either before it has learnt the task's values drops the skill it started from
    # (success 1.0 → 0.0 within 500 steps), so it waits ``finetune_critic_warmup`` steps from the
    # first update on.
    warmup = seed_frames + cfg.finetune_critic_warmup if pretrained else 0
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
        # which finds targets past a mode's end (probes/finetune_exploration.py); ``search`` tries
        # codes mixing two skills first (``CodeSearch``), which go between and past their paths.
        if step < seed_frames:
            by_skill = fresh_critic and cfg.finetune_seed != "random" and step // env.episode_length % 2 == 1
            scheme = cfg.finetune_seed if by_skill else "random"
            if scheme == "search" and search is not None and search.live:
                obs, act = search.episode(learner, env, task, rng)
            else:
                # every code tried (or none to mix): from the best
                scheme = "springboard" if scheme == "search" else scheme
                obs, act = exploration_episode(
                    learner, env, scheme, [skill] if scheme == "springboard" else explorers, rng, task
                )
        else:
            obs, act = task_episode(env, learner, skill, task, explore=True, rng=rng)
        D = learner.obs_dim  # the rest of each row is the task's state (task_episode)
        replay.add_episode(obs[:, :D], act, skill, obs[:, D:] if task.state_dim else None)
        if first_reward is None and bool((task.reward(torch.as_tensor(obs[1:])) > 0).any()):
            first_reward = step  # the episode that began here earned task reward: exploration found the task
        step += env.episode_length
        if progress:
            progress(env.episode_length)
        if step >= seed_frames:
            learner.set_actor_learning(step > warmup)
            for _ in range(env.episode_length // cfg.update_every):
                metrics = learner.update(replay, rng, task_reward=task.reward)
            if log:
                log("finetune", metrics, step)
        if step % eval_every < env.episode_length or step >= steps:
            curve.append((step, success_rate(learner, env, task, skill, eval_episodes, seed + 1000)))
            if log:
                log("finetune", {"success_rate": curve[-1][1]}, step)
    learner.set_actor_learning(True)
    return {
        "task": task.name,
        "skill": int(skill),
        "code": search.found() if search else None,
        "curve": curve,
        "steps_to_success": steps_to(curve, SUCCESS_RATE),
        "first_reward_step": first_reward,
        "selection_steps": selection_steps,
    }


def steps_to(curve: list[tuple[int, float]], rate: float) -> int | None:
    """The first step at which the curve reaches ``rate`` (None if it never does)."""
    return next((s for s, r in curve if r >= rate), None)

"""Phase 2 on every core: actor processes step the robot, render and encode its camera and act,
while the learner's process updates.

In one process a kitchen step is physics, a frame, its encoding and an update in a row; here
the actors collect the next episodes while the learner learns from the last. The learner plans
each episode (its skill, whether it is a seed-phase episode, the exploration noise and a seed for
the episode's randomness) and sends it with the actor's newest weights; with n actor processes
an episode is acted with the weights from n episodes of updates before (the lag of any
actor-learner split). Plans go to the processes in turn and episodes come back in the order they
were planned, and everything an actor draws comes from its episode's seed, so a run is the same
run after run (test/learning/test_actor_process.py).

Two actor processes on a 2-core machine: the learner waits for episodes a third of the time with
one, and a second fills it (kitchen phase 2: 68 → 82 env steps/s, docs/performance.md).

Messages are plain data (numpy arrays, numbers): no code crosses between the processes.
"""

from __future__ import annotations

import multiprocessing
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from vgsd_ros.envs.base import Env
from vgsd_ros.learning.module_state import load_module_weights

ACTOR_PROCESSES = 2


@dataclass(frozen=True)
class EpisodePlan:
    """What an actor process is asked to collect: one episode under ``skill``."""

    skill: int
    uniform: bool  # the seed phase's held random actions instead of the policy's
    stddev: float  # the exploration noise (train.exploration_stddev)
    seed: int  # the episode's reset, held actions and exploration noise
    actor_weights: dict[str, np.ndarray] | None = None  # the learner's newest actor
    track: np.ndarray | None = None  # joint positions to follow closed loop instead (train.collect_episode)


class EpisodeActor:
    """What acts beside the learner, in an actor process or a Ray worker: an env and a learner
    of the learning one's shape, collecting each episode it is planned (its randomness from the
    plan's seed, so any actor collects the same episode)."""

    def __init__(self, make_env: Callable[[], Env], make_learner: Callable[[], object], threads: int = 1) -> None:
        torch.set_num_threads(threads)
        self.env = make_env()
        try:
            self.learner = make_learner()
            self.env.reset(seed=0)  # the renderer and the encoder's first pass are made before the first episode
        except BaseException:
            self.env.close()
            raise

    def ready(self) -> bool:
        return True

    def load_learner(self, state: dict[str, np.ndarray]) -> None:
        """The whole learner's state (``module_weights``), so this actor starts equal to it."""
        load_module_weights(self.learner, state)

    def collect(self, plan: EpisodePlan) -> tuple[np.ndarray, np.ndarray, float]:
        """The planned episode: observations (T+1) × D, actions T × A, and the seconds it took."""
        from vgsd_ros.learning.train import collect_episode

        if plan.actor_weights is not None:
            load_module_weights(self.learner.actor, plan.actor_weights)
        self.learner.set_exploration(plan.stddev)
        torch.manual_seed(plan.seed)
        t = time.perf_counter()
        obs, act = collect_episode(
            self.env,
            self.learner,
            plan.skill,
            explore=True,
            rng=np.random.default_rng(plan.seed),
            uniform=plan.uniform,
            track=plan.track,
        )
        return obs, act, time.perf_counter() - t

    def close(self) -> None:
        self.env.close()


def _actor_main(conn, make_env: Callable[[], Env], make_learner: Callable[[], object], threads: int) -> None:
    """An actor process: an ``EpisodeActor`` answering ``("learner", state)`` by taking the whole
    learner's state and each ``EpisodePlan`` by an episode, until it is sent None (or the
    learner's end of the pipe closes)."""
    actor = None
    try:
        actor = EpisodeActor(make_env, make_learner, threads)
        conn.send(("ready",))
        while (msg := conn.recv()) is not None:
            if isinstance(msg, tuple):  # ("learner", state): the whole learner, so both start equal
                actor.load_learner(msg[1])
                continue
            conn.send(("episode", *actor.collect(msg)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass  # the learner is gone: nothing to report to
    except BaseException:
        try:
            conn.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        if actor is not None:
            actor.close()


class _Worker:
    """One actor process and the learner's end of its pipe."""

    def __init__(self, ctx, make_env, make_learner, *, threads: int, index: int) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_actor_main, args=(child, make_env, make_learner, threads), name=f"vgsd-actor-{index}", daemon=True
        )
        self.proc.start()
        child.close()

    def send(self, msg) -> None:
        try:
            self.conn.send(msg)
        except (BrokenPipeError, OSError):
            raise RuntimeError(
                f"actor process: exited with code {self.proc.exitcode}; no more episodes from it"
            ) from None

    def receive(self, kind: str, timeout: float | None = None) -> tuple:
        waited = 0.0
        while not self.conn.poll(1.0):
            waited += 1.0
            if not self.proc.is_alive():
                raise RuntimeError(f"actor process: exited with code {self.proc.exitcode} before sending its {kind}")
            if timeout is not None and waited >= timeout:
                raise RuntimeError(f"actor process: no {kind} after {timeout:.0f} s")
        try:
            msg = self.conn.recv()
        except EOFError:
            raise RuntimeError(f"actor process: closed its pipe before sending its {kind}") from None
        if msg[0] == "error":
            raise RuntimeError(f"actor process failed:\n{msg[1]}")
        if msg[0] != kind:
            raise RuntimeError(f"actor process: expected its {kind}, got {msg[0]}")
        return msg[1:]

    def close(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=5)
        self.conn.close()


class ActorPool:
    """``processes`` actors, each in a process of its own (``spawn``: no renderer or torch state is
    inherited), taking plans in turn; ``depth`` episodes can be asked for ahead.

    ``make_env`` and ``make_learner`` are picklable callables that build, in each new process,
    the env to act in and a learner of the same shape as the one that learns; ``load_learner``
    then makes every actor's learner equal to it. Use as a context manager."""

    def __init__(
        self,
        make_env: Callable[[], Env],
        make_learner: Callable[[], object],
        *,
        processes: int = ACTOR_PROCESSES,
        threads: int = 1,
        start_timeout: float = 300.0,
    ) -> None:
        if processes < 1:
            raise ValueError(f"actor processes: expected at least 1, got {processes}")
        ctx = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []
        try:
            for i in range(processes):
                self._workers.append(_Worker(ctx, make_env, make_learner, threads=threads, index=i))
            for w in self._workers:
                w.receive("ready", start_timeout)
        except RuntimeError as exc:
            self.close()
            if "failed" in str(exc):
                raise
            # spawn re-imports the main script in the new process: a script that starts phase 2 at
            # its top level starts it again there, and Python stops that child
            raise RuntimeError(
                f"{exc}. A script that starts phase 2 must do so under `if __name__ == "
                "'__main__':` (the actor process imports it again), or act inline "
                "(vgsd train --actor inline)"
            ) from None
        self._submitted = self._received = 0
        self.busy_seconds = 0.0  # the actors' time collecting the episodes received so far

    @property
    def depth(self) -> int:
        """How many episodes are asked for ahead: one per process."""
        return len(self._workers)

    def load_learner(self, state: dict[str, np.ndarray]) -> None:
        """Make every actor's learner ``state`` (``module_weights`` of the whole learner)."""
        for w in self._workers:
            w.send(("learner", state))

    def submit(self, plan: EpisodePlan) -> None:
        """Ask for one more episode (returned after those already asked for)."""
        self._workers[self._submitted % self.depth].send(plan)
        self._submitted += 1

    def receive(self) -> tuple[np.ndarray, np.ndarray]:
        """The oldest episode asked for: observations (T+1) × D and actions T × A."""
        obs, act, seconds = self._workers[self._received % self.depth].receive("episode")
        self._received += 1
        self.busy_seconds += seconds
        return obs, act

    def kill(self, index: int = 0) -> None:
        """End actor process ``index`` at once (what a crash looks like to the learner)."""
        self._workers[index].proc.kill()
        self._workers[index].proc.join(timeout=10)

    def close(self) -> None:
        for w in self._workers:
            w.close()

    def __enter__(self) -> "ActorPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

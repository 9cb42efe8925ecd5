"""Phase 2 on both cores: an actor process steps the robot, renders and encodes its camera and
acts, while the learner's process updates.

In one process a kitchen step is physics, a frame, its encoding and an update in a row; here
the actor collects episode e + 1 while the learner learns from episode e. The learner plans each
episode (its skill, whether it is a seed-phase episode, the exploration noise and a seed for the
episode's randomness) and sends it with the actor's newest weights; the actor acts with the
weights from before the last episode's updates (a lag of one episode, as in any actor-learner
split). Everything the actor draws comes from the episode's seed, so a run is the same run after
run (test/learning/test_actor_process.py).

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


@dataclass(frozen=True)
class EpisodePlan:
    """What the actor process is asked to collect: one episode under ``skill``."""

    skill: int
    uniform: bool  # the seed phase's held random actions instead of the policy's
    stddev: float  # the exploration noise (train.exploration_stddev)
    seed: int  # the episode's reset, held actions and exploration noise
    actor_weights: dict[str, np.ndarray] | None = None  # the learner's newest actor, where it changed
    learner_state: dict[str, np.ndarray] | None = None  # the whole learner (the first plan): both start equal


def module_weights(module: torch.nn.Module) -> dict[str, np.ndarray]:
    """``module``'s state as numpy arrays (copies): what an ``EpisodePlan`` carries."""
    return {k: v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}


def _actor_main(conn, make_env: Callable[[], Env], make_learner: Callable[[], object], threads: int) -> None:
    """The actor process: builds its env and learner, then collects one episode per plan until
    it is sent None (or the learner's end of the pipe closes)."""
    from vgsd_ros.learning.train import collect_episode

    torch.set_num_threads(threads)
    try:
        env, learner = make_env(), make_learner()
        env.reset(seed=0)  # the renderer and the encoder's first pass are made before the first episode
        conn.send(("ready", env.episode_length))
        while True:
            plan = conn.recv()
            if plan is None:
                break
            for target, state in ((learner, plan.learner_state), (learner.ddpg.actor, plan.actor_weights)):
                if state is not None:
                    target.load_state_dict({k: torch.from_numpy(v) for k, v in state.items()})
            learner.ddpg.stddev = plan.stddev
            torch.manual_seed(plan.seed)
            rng = np.random.default_rng(plan.seed)
            t = time.perf_counter()
            obs, act = collect_episode(env, learner, plan.skill, explore=True, rng=rng, uniform=plan.uniform)
            conn.send(("episode", obs, act, time.perf_counter() - t))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass  # the learner is gone: nothing to report to
    except BaseException:
        try:
            conn.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        close = getattr(locals().get("env"), "close", None)
        if close:
            close()


class ActorProcess:
    """An actor in a process of its own (``spawn``: no renderer or torch state is inherited).

    ``make_env`` and ``make_learner`` are picklable callables that build, in the new process,
    the env to act in and a learner of the same shape as the one that learns; the first plan
    sends the learner's whole state, so the two start equal. Use as a context manager."""

    def __init__(self, make_env: Callable[[], Env], make_learner: Callable[[], object], threads: int = 1,
                 start_timeout: float = 300.0) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_actor_main, args=(child, make_env, make_learner, threads),
                                 name="vgsd-actor", daemon=True)
        self._proc.start()
        child.close()
        try:
            self.episode_length = int(self._receive("ready", start_timeout)[0])
        except RuntimeError as exc:
            self.close()
            if "failed" in str(exc):
                raise
            # spawn re-imports the main script in the new process: a script that starts phase 2 at
            # its top level starts it again there, and Python stops that child
            raise RuntimeError(f"{exc}. A script that starts phase 2 must do so under `if __name__ == "
                               "'__main__':` (the actor process imports it again), or act inline "
                               "(vgsd train --actor inline)") from None
        self.in_flight = 0
        self.busy_seconds = 0.0  # spent collecting the episodes received so far

    def _receive(self, kind: str, timeout: float | None = None) -> tuple:
        waited = 0.0
        while not self._conn.poll(1.0):
            waited += 1.0
            if not self._proc.is_alive():
                raise RuntimeError(f"actor process: exited with code {self._proc.exitcode} before sending its {kind}")
            if timeout is not None and waited >= timeout:
                raise RuntimeError(f"actor process: no {kind} after {timeout:.0f} s")
        try:
            msg = self._conn.recv()
        except EOFError:
            raise RuntimeError(f"actor process: closed its pipe before sending its {kind}") from None
        if msg[0] == "error":
            raise RuntimeError(f"actor process failed:\n{msg[1]}")
        if msg[0] != kind:
            raise RuntimeError(f"actor process: expected its {kind}, got {msg[0]}")
        return msg[1:]

    def submit(self, plan: EpisodePlan) -> None:
        """Ask for one more episode (collected after those already asked for)."""
        try:
            self._conn.send(plan)
        except (BrokenPipeError, OSError):
            raise RuntimeError(f"actor process: exited with code {self._proc.exitcode}; no more episodes from it") from None
        self.in_flight += 1

    def receive(self) -> tuple[np.ndarray, np.ndarray]:
        """The oldest episode asked for: observations (T+1) × D and actions T × A."""
        obs, act, seconds = self._receive("episode")
        self.in_flight -= 1
        self.busy_seconds += seconds
        return obs, act

    def kill(self) -> None:
        """End the actor process at once (what a crash looks like to the learner)."""
        self._proc.kill()
        self._proc.join(timeout=10)

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=5)
        self._conn.close()

    def __enter__(self) -> "ActorProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

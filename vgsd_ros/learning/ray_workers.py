"""Phase 2 with remote simulator workers: each worker a Ray actor that steps the robot, renders
and encodes its camera and acts (an ``EpisodeActor``), beside the one learner in this process.

The pool has the interface ``train.train_skills`` uses of an ``ActorPool`` (``depth``,
``load_learner``, ``submit``, ``receive``, ``busy_seconds``): plans go to the workers in turn,
each with the learner's newest actor weights (broadcast through Ray's object store as data), and
episodes come back in the order they were planned, so a run is the one the actor processes give
with as many of them. On a cluster (``ray://HOST:PORT``) the workers run where Ray places them;
their nodes need vgsd_ros installed and the run's directory at the same path (docs/cluster.md).
"""

from __future__ import annotations

import contextlib
from collections import deque
from collections.abc import Callable

import numpy as np

from vgsd_ros.envs.base import Env
from vgsd_ros.learning.actor_process import EpisodeActor, EpisodePlan
from vgsd_ros.ray_cluster import ray_session


class RayActorPool:
    """``workers`` Ray actors acting for the learner; use as a context manager."""

    def __init__(
        self,
        make_env: Callable[[], Env],
        make_learner: Callable[[], object],
        *,
        workers: int,
        cluster: str = "ray",
        threads: int = 1,
        start_timeout: float = 300.0,
    ) -> None:
        if workers < 1:
            raise ValueError(f"--workers: expected at least 1 simulator worker, got {workers}")
        self._stack = contextlib.ExitStack()
        self._ray = ray = self._stack.enter_context(ray_session(cluster))
        try:
            remote = ray.remote(num_cpus=1, max_restarts=0)(EpisodeActor)
            self._workers = [remote.remote(make_env, make_learner, threads) for _ in range(workers)]
            ray.get([w.ready.remote() for w in self._workers], timeout=start_timeout)
        except BaseException as exc:
            self.close()
            if isinstance(exc, ray.exceptions.GetTimeoutError):
                raise RuntimeError(
                    f"simulator workers: not all of {workers} started in {start_timeout:.0f} s (too few CPUs on the "
                    "cluster? each holds one)"
                ) from None
            raise
        self._pending: deque = deque()
        self._submitted = 0
        self.busy_seconds = 0.0  # the workers' time collecting the episodes received so far

    @property
    def depth(self) -> int:
        """How many episodes are asked for ahead: one per worker."""
        return len(self._workers)

    def load_learner(self, state: dict[str, np.ndarray]) -> None:
        """Make every worker's learner ``state`` (``module_weights`` of the whole learner)."""
        ref = self._ray.put(state)  # one copy in the object store for all of them
        self._ray.get([w.load_learner.remote(ref) for w in self._workers])

    def submit(self, plan: EpisodePlan) -> None:
        """Ask for one more episode (returned after those already asked for)."""
        self._pending.append(self._workers[self._submitted % self.depth].collect.remote(plan))
        self._submitted += 1

    def receive(self) -> tuple[np.ndarray, np.ndarray]:
        """The oldest episode asked for: observations (T+1) × D and actions T × A."""
        try:
            obs, act, seconds = self._ray.get(self._pending.popleft())
        except self._ray.exceptions.RayError as exc:
            raise RuntimeError(f"simulator worker failed: {exc}") from None
        self.busy_seconds += seconds
        return obs, act

    def close(self) -> None:
        for w in getattr(self, "_workers", []):
            with contextlib.suppress(Exception):
                self._ray.get(w.close.remote(), timeout=30)
            with contextlib.suppress(Exception):
                self._ray.kill(w)
        self._workers = []
        self._stack.close()

    def __enter__(self) -> "RayActorPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

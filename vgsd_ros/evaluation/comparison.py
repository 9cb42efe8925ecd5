"""What the comparisons (``vgsd table1``, ``vgsd finetune-bench``) share: a method trained on a
PointMass prior with its defaults and a common budget, a pool of processes that runs cells, the
shipped prior bags and the code stamp each cell carries."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from vgsd_ros.ray_cluster import check_cluster, ray_session


def threads_per_job(jobs: int, cluster: str | None = None) -> int:
    """One torch thread per core in all: more threads than cores make every process crawl (their
    OpenMP workers wait on each other); OMP_NUM_THREADS, where set, wins. On a Ray cluster, one:
    each cell is a task holding one CPU."""
    if cluster:
        return 1
    return int(os.environ.get("OMP_NUM_THREADS") or max(1, (os.cpu_count() or 1) // jobs))


def run_pool(
    fn: Callable[..., Any],
    calls: Sequence[tuple],
    jobs: int,
    desc: str,
    quiet: bool,
    name: Callable[[tuple], str] = str,
    cluster: str | None = None,
) -> None:
    """``fn(*args)`` for each of ``calls``, ``jobs`` at a time in spawned processes (in this one
    for a single job), or with ``cluster`` each as a Ray task (``run_on_ray``), with a progress
    bar; the first failure stops the lot with its error."""
    from tqdm import tqdm

    check_cluster(cluster)
    with tqdm(total=len(calls), desc=desc, unit="cell", disable=quiet, dynamic_ncols=True) as bar:
        if cluster and calls:
            run_on_ray(fn, calls, cluster, bar, name)
            return
        if jobs <= 1:
            for args in calls:
                fn(*args)
                bar.update(1)
            return
        import multiprocessing

        with ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context("spawn"), initializer=exit_with_parent, initargs=(os.getpid(),)
        ) as pool:
            futures = {pool.submit(fn, *args): args for args in calls}
            for f in as_completed(futures):
                f.result()
                bar.set_postfix_str(name(futures[f]))
                bar.update(1)


def run_on_ray(fn: Callable[..., Any], calls: Sequence[tuple], cluster: str, bar, name: Callable[[tuple], str]) -> None:
    """Each of ``calls`` as a Ray task of one CPU: on a local Ray started here (``ray``, bound to
    this machine's loopback, as many CPUs as it has) or on the cluster at ``ray://HOST:PORT``,
    whose nodes need vgsd_ros installed and the cells' directory at the same path (a shared
    filesystem: the cells write their files there, docs/cluster.md). The first failure cancels
    the cells not yet done and raises its error."""
    with ray_session(cluster) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        pending = {task.remote(*args): args for args in calls}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            args = pending.pop(done[0])
            try:
                ray.get(done[0])
            except BaseException:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise
            bar.set_postfix_str(name(args))
            bar.update(1)


def exit_with_parent(parent: int, poll_s: float = 0.5) -> None:
    """A pool worker's initializer: end this process once ``parent`` is gone. A parent killed
    outright (SIGTERM, SIGKILL) cannot shut its pool down, and its workers would otherwise go on
    with their cells for minutes, writing cell files beside a rerun's (seen: a restarted bench's
    cells mixed with the killed one's)."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def trained_learner(method: str, seed: int, overrides: dict[str, Any], bag: str | os.PathLike, threads: int):
    """``method`` ("vgsd" and its variants, learners of their own or through ``overrides``, a baseline's name, or
    "scratch": an untrained single DDPG policy) trained on the prior ``bag`` with the defaults of
    config/pointmass.yaml; returns (learner, env, prior data)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(threads)
    torch.manual_seed(seed)  # every network's initial weights are the cell's, run after run
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.envs import make_env
    from vgsd_ros.learning.ablations import VGSD_LEARNERS
    from vgsd_ros.learning.agent import VGSDAgent
    from vgsd_ros.learning.baselines import ScratchDDPG, make_baseline
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.learning.pretrain import pretrain
    from vgsd_ros.learning.prior_demos import give_prior_demos
    from vgsd_ros.learning.train import train_skills
    from vgsd_ros.paths import default_config_path

    cfg = load_config(default_config_path(), {"seed": seed, **overrides})
    prior = read_prior(bag, topic=cfg.observation_topic)
    index = EpisodeIndex(prior.episodes)
    env = make_env(cfg.env)
    if method == "scratch":
        return ScratchDDPG(cfg, index.obs_dim, env.action_spec.dim), env, prior
    if method.startswith("vgsd"):
        learner = pretrain(cfg, prior.episodes, env.action_spec.dim, learner=VGSD_LEARNERS.get(method, VGSDAgent))
        give_prior_demos(learner, prior, [Path(bag)], env)  # as vgsd train does
    else:
        learner = make_baseline(method, cfg, index, env.action_spec.dim)
    train_skills(learner, env, index, cfg.train_steps)
    return learner, env, prior


def prior_bag(dist: str) -> Path:
    from vgsd_ros.paths import shipped_path

    return shipped_path(f"bags/pointmass_{dist}")


def code_version() -> str:
    """``git describe --always --dirty`` of the checkout, so a cell says which code made it."""
    import subprocess

    from vgsd_ros.paths import PACKAGE_ROOT

    try:
        return subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            cwd=PACKAGE_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"

"""Ray, where this package uses it (the ``cluster`` extra): ``--cluster`` names, and a session on
a local Ray or a cluster's for comparisons' cells and phase 2's simulator workers."""

from __future__ import annotations

import contextlib
import importlib.util
import os
from collections.abc import Iterator
from typing import Any

#: what the caller's environment gives Ray's workers (the renderer, the code, the feature cache)
PASSED_ENV = ("MUJOCO_GL", "PYTHONPATH", "VGSD_CACHE_DIR", "OMP_NUM_THREADS")


def check_cluster(cluster: str | None) -> None:
    """``--cluster``: ``ray`` (a local Ray) or ``ray://HOST:PORT``; a ValueError otherwise, and
    where Ray is not installed (the ``cluster`` extra)."""
    if cluster is None:
        return
    if cluster != "ray" and not (cluster.startswith("ray://") and len(cluster) > 6):
        raise ValueError(f"--cluster: expected ray (a local Ray) or ray://HOST:PORT, got {cluster!r}")
    if importlib.util.find_spec("ray") is None:
        raise ValueError("--cluster: Ray is not installed here; pip install -e '.[cluster]'")


@contextlib.contextmanager
def ray_session(cluster: str) -> Iterator[Any]:
    """The ``ray`` module connected to a local Ray started here (``ray``: bound to this machine's
    loopback, as many CPUs as it has) or to the cluster at ``ray://HOST:PORT``; a Ray started
    here is stopped on leaving. A session already open (a caller's) is used as it is."""
    check_cluster(cluster)
    import ray

    started = not ray.is_initialized()
    if started:
        env = {k: os.environ[k] for k in PASSED_ENV if k in os.environ}
        options: dict[str, Any] = {"runtime_env": {"env_vars": env}, "log_to_driver": False}
        if cluster == "ray":
            # Ray runs its workers at niceness 15: beside any other work on the machine, a
            # simulator worker (or a cell) then starved (a worker took over 5 minutes to import
            # torch beside four training jobs). A local Ray's workers run as this process does.
            os.environ.setdefault("RAY_worker_niceness", "0")
            options |= {"num_cpus": os.cpu_count() or 1, "include_dashboard": False, "_node_ip_address": "127.0.0.1"}
        else:
            options["address"] = cluster
        ray.init(**options)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()

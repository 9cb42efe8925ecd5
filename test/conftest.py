"""Test environment: set before anything imports rclpy.

Every ROS process in the tests (this one and the nodes it starts) discovers on localhost only,
in a domain of its own, so that parallel runs and other graphs on the machine never meet.
"""

import contextlib
import itertools
import os
import random

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# 1–100: ROS's safe range. A domain above 101 puts DDS's ports (7400 + 250 × domain + …) inside
# Linux's ephemeral range (32768–60999), where any socket on the machine may already hold one, and
# discovery in that domain fails at random: CI's domains 190–215 lost a sim_node for 90 s.
ALL_DOMAINS = range(1, 101)
# Under pytest-xdist each worker process takes a slice of them of its own, so two tests running at
# once (a graph in each, or a demo beside a fleet) never share a domain.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
_SLICE = len(ALL_DOMAINS) // _WORKERS
DOMAINS = ALL_DOMAINS[_WORKER * _SLICE : (_WORKER + 1) * _SLICE]
_base = int(os.environ.get("ROS_DOMAIN_ID") or random.Random(os.getpid()).choice(ALL_DOMAINS))
if _WORKERS > 1 and _base in ALL_DOMAINS:  # CI's fixed domain: the same place in each worker's slice
    _base = DOMAINS[ALL_DOMAINS.index(_base) % _SLICE]
os.environ["ROS_DOMAIN_ID"] = str(_base)
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def shipped_checkpoint() -> Path:
    return REPO / "checkpoints" / "pointmass_cardinal"


_graph_tests = itertools.count(1)


@pytest.fixture
def graph(monkeypatch):
    """An in-test rclpy node in a domain of its own (the nodes a test starts inherit it): the last
    test's nodes, exited but perhaps not yet forgotten by discovery, must not count as subscribers
    here, or a publisher that waits for its subscribers starts before the real one listens."""
    from graph_utils import GraphHarness

    base = int(os.environ["ROS_DOMAIN_ID"])
    domain = DOMAINS[(DOMAINS.index(base) + next(_graph_tests)) % len(DOMAINS)] if base in DOMAINS else base
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    g = GraphHarness()
    yield g
    g.close()


@contextlib.contextmanager
def feature_cache(path: Path):
    """Encoded priors kept in ``path`` inside (``$VGSD_CACHE_DIR``), as before outside."""
    before = os.environ.get("VGSD_CACHE_DIR")
    os.environ["VGSD_CACHE_DIR"] = str(path)
    try:
        yield path
    finally:
        if before is None:
            del os.environ["VGSD_CACHE_DIR"]
        else:
            os.environ["VGSD_CACHE_DIR"] = before


@pytest.fixture(scope="session")
def video_run(tmp_path_factory) -> Path:
    """A kitchen run pretrained, briefly, on a small video-only bag (``test_video_skills``'s
    two behaviours, raw Image): a video run for the tests that need one, not trained skills.
    Copy it before changing it."""
    from test_video_skills import write_video_bag

    from vgsd_ros.cli import main

    base = tmp_path_factory.mktemp("video_run")
    prior = write_video_bag(base / "prior", range(3), compressed=False)
    run = base / "run"
    with feature_cache(base / "cache"):
        done = main(
            [
                "pretrain",
                "--config",
                str(REPO / "config/kitchen.yaml"),
                "--prior",
                str(prior),
                "--out",
                str(run),
                "--quiet",
                "--set",
                "pretrain_steps=20",
                "--set",
                "num_skills=2",
                "--set",
                "feature_dim=8",
                "--set",
                "augment_views=0",  # not what these tests are about: the views' encoding is skipped
            ]
        )
    assert done == 0
    return run


@pytest.fixture(scope="session")
def video_skills_run(tmp_path_factory) -> tuple[Path, Path]:
    """A kitchen run pretrained enough (300 steps, K = 2) on ``test_video_skills``' two
    behaviours (JPEG, video topics only) that each has its skill; (run, prior bag). Copy the
    run before changing it."""
    from test_video_skills import write_video_bag

    from vgsd_ros.cli import main

    base = tmp_path_factory.mktemp("video_skills_run")
    prior = write_video_bag(base / "prior", range(6), compressed=True)
    run = base / "run"
    with feature_cache(base / "cache"):
        done = main(
            [
                "pretrain",
                "--config",
                str(REPO / "config/kitchen.yaml"),
                "--prior",
                str(prior),
                "--out",
                str(run),
                "--quiet",
                "--set",
                "pretrain_steps=300",
                "--set",
                "num_skills=2",
            ]
        )
    assert done == 0
    return run, prior

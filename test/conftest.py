"""Test environment: set before anything imports rclpy.

Every ROS process in the tests (this one and the nodes it starts) discovers on localhost only,
in a domain of its own, so that parallel runs and other graphs on the machine never meet.
"""

import os
import random

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(100, 200)))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402

from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def shipped_checkpoint() -> Path:
    return REPO / "checkpoints" / "pointmass_cardinal"

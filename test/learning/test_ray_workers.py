"""Phase 2 with simulator workers on Ray (a local Ray of 2 CPUs): the same run as with as many
actor processes, and a worker that cannot start is a clear error."""

import copy
from functools import partial

import numpy as np
import pytest
import torch
from learning_helpers import pretrained_on_cardinal

from vgsd_ros.envs import make_env
from vgsd_ros.envs.pointmass import PointMass
from vgsd_ros.learning.actor_process import ActorPool
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.train import train_skills
from vgsd_ros.pipeline import agent_like

# one local Ray at a time: under pytest-xdist the Ray tests share a worker
pytestmark = pytest.mark.xdist_group("ray")

pytest.importorskip("ray", reason="the cluster extra (pip install -e '.[cluster]') is not installed")

from vgsd_ros.learning.ray_workers import RayActorPool  # noqa: E402


@pytest.fixture(scope="module")
def pointmass_agent():
    return pretrained_on_cardinal()


def _makers(agent):
    learner = partial(agent_like, agent.cfg, agent.obs_dim, agent.action_dim, agent.reward_dim)
    return partial(make_env, "pointmass"), learner


@pytest.mark.slow
def test_phase2_on_two_ray_workers_is_the_run_two_actor_processes_give(pointmass_agent, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    agent, index = pointmass_agent
    replays, models = [], []
    for pool in (partial(ActorPool, processes=2), partial(RayActorPool, workers=2)):
        learner = copy.deepcopy(agent)  # the same start: weights and optimisers
        with pool(*_makers(learner)) as actor:
            replays.append(train_skills(learner, PointMass(), index, 300, actor=actor))
            assert actor.busy_seconds > 0
        models.append(learner.ddpg.actor.state_dict())
    processes, ray = replays
    assert processes.size == ray.size == 6
    np.testing.assert_array_equal(processes.skill, ray.skill)
    np.testing.assert_allclose(processes.action, ray.action, atol=1e-6)
    np.testing.assert_allclose(processes.obs, ray.obs, atol=1e-6)
    for name, value in models[0].items():
        torch.testing.assert_close(value, models[1][name])


def test_a_worker_that_cannot_build_its_robot_is_a_clear_error():
    with pytest.raises(Exception, match="env: expected one of pointmass, kitchen"):
        RayActorPool(partial(make_env, "no_such_robot"), partial(agent_like, VGSDConfig(), 2, 2, 2), workers=1)


def test_no_workers_is_refused_before_ray_starts():
    with pytest.raises(ValueError, match="--workers: expected at least 1"):
        RayActorPool(partial(make_env, "pointmass"), partial(agent_like, VGSDConfig(), 2, 2, 2), workers=0)

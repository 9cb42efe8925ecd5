"""Phase 2 with the robot acting in a process of its own: what it collects is what the learner's
own actor would, with the weights it was sent; a run is the same run after run; a failing or dead
actor process is a clear error, not a hang."""

import copy
from functools import partial

import numpy as np
import pytest
import torch
from learning_helpers import pretrained_on_cardinal

from vgsd_ros.envs import make_env
from vgsd_ros.envs.pointmass import PointMass
from vgsd_ros.learning.actor_process import ActorPool, EpisodePlan
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.module_state import module_weights
from vgsd_ros.learning.train import collect_episode, train_skills
from vgsd_ros.pipeline import agent_like


@pytest.fixture(scope="module")
def pointmass_agent():
    return pretrained_on_cardinal()


def _actor_for(agent, processes: int = 1) -> ActorPool:
    return ActorPool(
        partial(make_env, "pointmass"),
        partial(agent_like, agent.cfg, agent.obs_dim, agent.action_dim, agent.reward_dim),
        processes=processes,
    )


def _in_process(agent, plan: EpisodePlan) -> tuple[np.ndarray, np.ndarray]:
    agent.ddpg.stddev = plan.stddev
    torch.manual_seed(plan.seed)
    return collect_episode(
        PointMass(), agent, plan.skill, explore=True, rng=np.random.default_rng(plan.seed), uniform=plan.uniform
    )


def test_actor_process_acts_as_the_learner_with_the_weights_it_was_sent(pointmass_agent):
    agent, _ = pointmass_agent
    skill = agent.live_skills[0]
    with _actor_for(agent) as actor:
        actor.load_learner(module_weights(agent))
        plan = EpisodePlan(skill, False, 0.2, 7)
        actor.submit(plan)
        obs, act = actor.receive()
        expected_obs, expected_act = _in_process(agent, plan)
        np.testing.assert_allclose(act, expected_act, atol=1e-6)
        np.testing.assert_allclose(obs, expected_obs, atol=1e-6)
        with torch.no_grad():  # the learner's actor changes; the next plan carries it
            for p in agent.ddpg.actor.parameters():
                p.add_(0.05 * torch.randn_like(p))
        plan = EpisodePlan(skill, False, 0.0, 8, actor_weights=module_weights(agent.ddpg.actor))
        actor.submit(plan)
        _, act = actor.receive()
        np.testing.assert_allclose(act, _in_process(agent, plan)[1], atol=1e-6)
        assert actor.busy_seconds > 0


@pytest.mark.slow
def test_phase2_with_actor_processes_is_the_same_run_after_run(pointmass_agent):
    """Two actor processes taking plans in turn: the same episodes, in the order they were planned."""
    agent, index = pointmass_agent
    replays = []
    for _ in range(2):
        learner = copy.deepcopy(agent)  # the same start: weights and optimisers
        with _actor_for(learner, processes=2) as actor:
            replays.append(train_skills(learner, PointMass(), index, 300, actor=actor))
    a, b = replays
    assert a.size == b.size == 6  # the seed phase's 2 episodes, then 4 each followed by updates
    np.testing.assert_array_equal(a.skill, b.skill)
    np.testing.assert_allclose(a.action, b.action, atol=1e-6)
    assert not np.allclose(a.action[2], a.action[5])  # the policy's episodes, with weights that learnt between them


def test_a_failing_actor_process_is_a_clear_error():
    with pytest.raises(RuntimeError, match="actor process failed:(.|\n)*env: expected one of pointmass, kitchen"):
        ActorPool(partial(make_env, "no_such_robot"), partial(agent_like, VGSDConfig(), 2, 2, 2), processes=1)


def test_a_killed_actor_process_is_a_clear_error(pointmass_agent):
    agent, _ = pointmass_agent
    actor = _actor_for(agent)
    try:
        actor.kill()
        with pytest.raises(RuntimeError, match="actor process: exited with code -9"):
            actor.submit(EpisodePlan(agent.live_skills[0], True, 0.2, 1))
            actor.receive()
    finally:
        actor.close()

"""The planner as the actor's teacher: labels from its own episodes (DART) and the actor's (DAgger)."""

import numpy as np
import pytest
import torch

from learning_helpers import agent_on_a_line_prior, small_cfg as base_cfg
from vgsd_ros.data.replay import CommandLabels
from vgsd_ros.envs.pointmass import PointMass
from vgsd_ros.learning.train import train_skills


def small_cfg(**kw):
    return base_cfg(**{"reward_horizon": 4, "lookahead": "reward", **kw})


def test_command_labels_ring_keeps_the_newest_rows():
    labels = CommandLabels(3)
    labels.add(np.arange(8, dtype=np.float32).reshape(4, 2), np.array([0, 1, 2, 3]), np.ones((4, 2)))
    assert len(labels) == 3
    assert sorted(labels.skill.tolist()) == [1, 2, 3]  # the first row was overwritten
    x, z, a = labels.sample(10, np.random.default_rng(0))
    assert x.shape == (10, 2) and z.shape == (10,) and a.shape == (10, 2)
    np.testing.assert_array_equal(x[:, 0] // 2, z)  # each row stays with its own skill


def test_teach_labels_the_state_with_the_plan_and_explores_around_it():
    agent, _ = agent_on_a_line_prior(small_cfg())
    obs = np.cumsum(np.random.default_rng(0).normal(scale=0.1, size=(6, 2)), 0)
    agent.ddpg.stddev = 0.0
    command = agent.teach(obs, 2)
    window = agent.recent_window(obs, 4)
    np.testing.assert_allclose(command, agent.planner.plan(window, torch.tensor(2)).numpy())
    assert len(agent.plan_labels) == 1 and agent.plan_labels.skill[0] == 2
    np.testing.assert_allclose(agent.plan_labels.inputs[0], window.flatten().numpy())  # the actor's input: the last k states
    np.testing.assert_allclose(agent.plan_labels.command[0], command)
    agent.ddpg.stddev = 0.5
    noisy = np.stack([agent.teach(obs, 2) for _ in range(20)])
    assert len(np.unique(noisy.round(6), axis=0)) > 1 and np.abs(noisy).max() <= 1.0


def test_phase2_has_teacher_episodes_and_labels_the_actors_own():
    # seed phase 2 episodes, then 4 learning episodes: the 1st and 3rd acted by the teacher
    cfg = small_cfg(seed_frames=100, train_steps=300, teacher_every=2, plan_labels=3, dynamics_warmup=5)
    agent, index = agent_on_a_line_prior(cfg)
    assert [agent.teaches(e) for e in range(4)] == [True, False, True, False]
    train_skills(agent, PointMass(), index, 300)
    # 2 teacher episodes × 50 states, and 3 labels for each of the 6 episodes (2 seed) as they arrive
    assert len(agent.plan_labels) == 2 * 50 + 3 * 6
    # with neither, the actor learns from the one-step lookahead on replay rows, as before
    plain, _ = agent_on_a_line_prior(small_cfg(teacher_every=0, plan_labels=0))
    assert not plain.labels_with_plan and not plain.teaches(0)
    with pytest.raises(ValueError, match="teacher_every must be >= 0"):
        small_cfg(teacher_every=-1)

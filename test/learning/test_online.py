"""Phase 2 over live graphs, without ROS: what trainer_node's callbacks feed a robot's episode,
and the one learner every robot's episodes go to."""

import numpy as np
import pytest
import torch
from learning_helpers import agent_on_a_line_prior, small_cfg

from vgsd_ros.learning.online import OnlineLearner, RobotEpisode


def collect(robot: RobotEpisode, skill: int, stale_commands: int = 0, commands: int | None = None, x0: float = 0.0):
    """One episode as a robot's topics bring it, out of order as DDS may: states stamped 100 + t
    (published at source time base + 10 t), each answered at base + 10 t + 5; the reset's answer
    comes late, the last step's command after the last state."""
    T = robot.T
    base = max((t for t, _ in robot.commands), default=-1000) + 1000  # source time goes on between episodes
    robot.start(skill, now=0.0)
    robot.add_state(np.full(2, 7.0), stamp=99, source_timestamp=base - 10, now=0.1)  # the last episode's, republished
    for i in range(stale_commands):  # answers to it, sent before the episode's first state
        robot.add_command(np.full(2, 9.0), source_timestamp=base - 5 + i, now=0.1)
    robot.add_state(np.array([x0, 0.0]), stamp=100, source_timestamp=base, now=0.2)  # before the reset's answer
    robot.begin(first_stamp=100, now=0.2)
    for t in range(T + 1):
        if t > 0:
            robot.add_state(np.array([x0 + 0.01 * t, 0.0]), stamp=100 + t, source_timestamp=base + 10 * t, now=0.3)
            robot.add_state(np.full(2, 5.0), stamp=100 + t, source_timestamp=base + 10 * t + 1, now=0.3)  # a heartbeat
        if t < (T if commands is None else commands) and t != T - 1:
            robot.add_command(np.array([1.0, t]), source_timestamp=base + 10 * t + 5, now=0.3)
    assert robot.complete and (commands is not None and commands < T or not robot.ready)
    if commands is None or commands == T:  # the last step's command comes after the state it made
        robot.add_command(np.array([1.0, T - 1]), source_timestamp=base + 10 * (T - 1) + 5, now=0.4)
    robot.add_command(np.full(2, 3.0), source_timestamp=base + 10 * T + 5, now=0.4)  # the answer to the last state
    robot.add_state(np.ones(2), stamp=100 + T + 1, source_timestamp=base + 10 * T + 10, now=0.4)  # not this episode's
    return robot.take()


def test_episodes_go_to_the_replay_learning_starts_after_the_seed_steps_and_saves_are_due():
    cfg = small_cfg(seed_frames=20, train_steps=40)
    agent, prior = agent_on_a_line_prior(cfg)
    T = 10
    learner = OnlineLearner(agent, prior, episode_length=T, action_dim=2, env_steps=100, save_every_episodes=3)
    robot = RobotEpisode(0, "/robot_1", T)
    skill = learner.next_skill()
    first = learner.add_episode(collect(robot, skill, stale_commands=2))
    assert first.kept and skill in agent.live_skills and not robot.busy
    assert "critic_loss" not in first.metrics
    expected = np.stack([np.ones(T), np.arange(T)], axis=1)  # in step order, stale and late answers apart
    np.testing.assert_array_equal(learner.replay.action[0], expected)
    assert np.isclose(learner.replay.obs[0, -1, 0], 0.1) and learner.replay.skill[0] == skill
    np.testing.assert_allclose(learner.replay.obs[0, :, 0], 0.01 * np.arange(T + 1))  # one state per stamp
    second = learner.add_episode(collect(robot, learner.next_skill()))
    assert "critic_loss" in second.metrics  # 20 steps in: the seed phase's worth
    third = learner.add_episode(collect(robot, learner.next_skill()))
    assert (first.save, second.save, third.save) == (False, False, True)
    assert learner.wants_episode(under_way=0) and not learner.wants_episode(under_way=1)  # 130 of 140 steps
    assert not third.finished and learner.add_episode(collect(robot, learner.next_skill())).finished
    assert learner.env_steps == 140 and learner.finished
    late = learner.add_episode(collect(robot, 0))
    assert not late.kept and "done" in late.reason and learner.env_steps == 140


def test_every_robots_episodes_go_to_one_replay_tagged_by_robot():
    cfg = small_cfg(seed_frames=1000, train_steps=100)
    agent, prior = agent_on_a_line_prior(cfg)
    learner = OnlineLearner(agent, prior, episode_length=10, action_dim=2)
    robots = [RobotEpisode(i, f"/robot_{i + 1}", 10) for i in range(2)]
    # interleaved: robot 2's episode comes in while robot 1's is under way
    robots[0].start(learner.next_skill(), now=0.0)
    first = collect(robots[1], learner.next_skill(), x0=1.0)
    assert robots[0].busy
    for episode in (first, collect(robots[0], robots[0].skill), collect(robots[1], 1, x0=1.0)):
        assert learner.add_episode(episode).kept
    np.testing.assert_array_equal(learner.replay.source[:3], [1, 0, 1])
    assert learner.replay.obs[0, 0, 0] == 1.0 and learner.replay.obs[1, 0, 0] == 0.0
    assert learner.steps_by_robot == {0: 10, 1: 20} and learner.env_steps == 30


def test_an_episode_short_of_commands_is_dropped_and_says_why():
    robot = RobotEpisode(0, "", 10)
    with pytest.raises(ValueError, match="episode dropped: 8 commands for 10 steps"):
        collect(robot, 0, commands=8)  # the last two steps' lost
    assert not robot.busy


def test_a_robot_gone_silent_is_told_from_a_slow_one_and_its_episode_dropped():
    robot = RobotEpisode(0, "/robot_1", 10)
    robot.start(0, now=5.0)
    robot.begin(first_stamp=100, now=6.0)
    robot.add_state(np.zeros(2), stamp=100, source_timestamp=0, now=7.5)
    assert robot.heard == 7.5 and robot.busy  # heard from 7.5 on: a caller times it out later
    robot.drop()
    assert not robot.busy
    robot.add_state(np.zeros(2), stamp=101, source_timestamp=10, now=8.0)  # idle: nothing kept
    robot.start(1, now=9.0)
    robot.begin(first_stamp=200, now=9.1)
    assert robot.states == [] and robot.skill == 1


def test_an_answer_to_the_last_episodes_final_state_that_reached_the_sim_after_its_reset_is_its_first_step():
    robot = RobotEpisode(0, "/robot_1", 3)
    robot.add_command(np.array([7.0, 7.0]), source_timestamp=95, now=0.0)  # answers the last state, before start
    robot.start(0, now=0.1)
    robot.begin(first_stamp=100, now=0.1)
    for t in range(4):  # the sim stepped with the late answer first: only 2 commands after its first state
        robot.add_state(np.array([t, 0.0]), stamp=100 + t, source_timestamp=100 + 10 * t, now=0.2)
        if t < 2:
            robot.add_command(np.array([1.0, t]), source_timestamp=100 + 10 * t + 15, now=0.2)
    assert robot.ready
    np.testing.assert_array_equal(robot.take().commands, [[7.0, 7.0], [1.0, 0.0], [1.0, 1.0]])


def test_the_robots_get_the_actor_and_the_exploration_noise_of_phase_2s_schedule_as_data():
    from msg_adapters import rosbags_types, weights_from_msg, weights_to_msg
    from vgsd_ros.learning.online import actor_arrays, actor_arrays_spec, load_actor_arrays

    cfg = small_cfg(seed_frames=100, train_steps=1100, stddev=0.4, stddev_final=0.1)
    learner, _ = agent_on_a_line_prior(cfg)
    policy, _ = agent_on_a_line_prior(cfg)
    with torch.no_grad():
        for p in learner.actor.parameters():
            p.add_(1.0)
    msg = weights_to_msg(actor_arrays(learner, env_step=600), rosbags_types())
    load_actor_arrays(policy, weights_from_msg(msg, actor_arrays_spec(policy)))
    for name, value in learner.actor.state_dict().items():
        torch.testing.assert_close(policy.actor.state_dict()[name], value)
    assert policy.ddpg.stddev == pytest.approx(0.25)  # half way from the seed phase's end to train_steps


def test_robot_namespaces_are_checked():
    from vgsd_ros.nodes.trainer_node import check_robot_names

    assert check_robot_names([""]) == [""] and check_robot_names([]) == [""]
    assert check_robot_names(["/robot_1", "robot_2/"]) == ["/robot_1", "robot_2"]
    for bad, message in ((["/robot 1"], "not a namespace"), (["/a", "/a"], "distinct"), (["", "/a"], "only alone")):
        with pytest.raises(ValueError, match=message):
            check_robot_names(bad)

"""Phase 2 over a live graph, without ROS: what trainer_node's callbacks feed OnlineEpisodes."""

import numpy as np
from learning_helpers import agent_on_a_line_prior, small_cfg

from vgsd_ros.learning.online import OnlineEpisodes


def run_episode(online: OnlineEpisodes, T: int, stale_commands: int = 0, commands: int | None = None):
    skill = online.start_episode()
    for _ in range(stale_commands):  # answers to the last episode's final state, after the reset call
        online.add_command(np.full(2, 9.0))
    online.add_state(np.zeros(2))  # before the marker: not this episode's
    online.begin()
    for t in range(T + 1):
        online.add_state(np.array([0.01 * t, 0.0]))
        online.add_reward(0.5)
        if t < (T if commands is None else commands):
            online.add_command(np.array([1.0, 0.0]))
    assert online.complete
    online.add_state(np.ones(2))  # a state after the episode is complete is not kept
    return skill, online.finish()


def test_episodes_go_to_the_replay_learning_starts_after_the_seed_steps_and_saves_are_due():
    cfg = small_cfg(seed_frames=20, train_steps=40)
    agent, prior = agent_on_a_line_prior(cfg)
    T = 10
    online = OnlineEpisodes(agent, prior, episode_length=T, action_dim=2, env_steps=100, save_every_episodes=3)
    skill, first = run_episode(online, T, stale_commands=2)
    assert first.kept and skill in agent.live_skills
    assert first.metrics["live_intrinsic_reward"] == 0.5 and "critic_loss" not in first.metrics
    np.testing.assert_array_equal(online.replay.action[0], np.tile([1.0, 0.0], (T, 1)))  # the stale ones dropped
    assert np.isclose(online.replay.obs[0, -1, 0], 0.1) and online.replay.skill[0] == skill
    second = run_episode(online, T)[1]
    assert "critic_loss" in second.metrics  # 20 steps in: the seed phase's worth
    third = run_episode(online, T)[1]
    assert (first.save, second.save, third.save) == (False, False, True)
    assert not third.finished and run_episode(online, T)[1].finished  # 100 + 40 steps
    assert online.env_steps == 140


def test_an_episode_short_of_commands_is_dropped_and_says_why():
    agent, prior = agent_on_a_line_prior(small_cfg())
    online = OnlineEpisodes(agent, prior, episode_length=10, action_dim=2)
    result = run_episode(online, 10, commands=7)[1]
    assert not result.kept and result.reason == "episode dropped: 7 commands for 10 steps"
    assert online.replay.size == 0 and online.env_steps == 0

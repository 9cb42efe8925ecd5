"""Phase 2's episode loop: seed phase, exploration noise, logs (learning/train.py)."""

import numpy as np
import pytest
from learning_helpers import agent_on_a_line_prior, small_cfg


def test_seed_actions_are_held_uniform_actions():
    from vgsd_ros.learning.train import held_uniform_actions

    rng = np.random.default_rng(0)
    a = held_uniform_actions(50, 2, 50, rng)
    assert a.shape == (50, 2) and np.all(np.abs(a) <= 1.0)
    changes = [(np.abs(np.diff(held_uniform_actions(50, 2, 50, rng), axis=0)).sum(1) > 0).sum() for _ in range(200)]
    assert 0 < np.mean(changes) < 5  # a few long segments an episode
    assert (np.abs(np.diff(held_uniform_actions(50, 2, 1, rng), axis=0)).sum(1) > 0).all()  # 1: fresh every step


def test_exploration_noise_falls_from_stddev_to_stddev_final_after_the_seed_phase_and_stays_there_in_finetuning():
    from vgsd_ros.envs.pointmass import PointMass
    from vgsd_ros.learning.finetune import finetune, parse_task
    from vgsd_ros.learning.train import exploration_stddev, train_skills

    cfg = small_cfg(stddev=0.4, stddev_final=0.1, seed_frames=100, train_steps=300)
    assert exploration_stddev(cfg, 0) == exploration_stddev(cfg, 100) == pytest.approx(0.4)
    assert exploration_stddev(cfg, 200) == pytest.approx(0.25)
    assert exploration_stddev(cfg, 300) == exploration_stddev(cfg, 900) == pytest.approx(0.1)
    # train_skills sets it on the learner before each episode: acting and target smoothing use it
    agent, index = agent_on_a_line_prior(cfg)
    train_skills(agent, PointMass(), index, 300)
    assert agent.ddpg.stddev == pytest.approx(exploration_stddev(cfg, 250))  # the last episode's start
    # phase 3 explores with a constant noise, whatever was set before: from learned skills the
    # one phase 2 ends on, from scratch the one it starts with
    agent.set_exploration(0.33)
    finetune(agent, PointMass(), parse_task("reach:0.5,0"), 50, eval_every=50, eval_episodes=1)
    assert agent.ddpg.stddev == pytest.approx(0.1)
    finetune(agent, PointMass(), parse_task("reach:0.5,0"), 50, pretrained=False, eval_every=50, eval_episodes=1)
    assert agent.ddpg.stddev == pytest.approx(0.4)


def test_every_phase2_episode_logs_how_far_its_skill_went():
    from vgsd_ros.envs.pointmass import PointMass
    from vgsd_ros.learning.train import train_skills

    cfg = small_cfg(seed_frames=100, train_steps=200)
    agent, index = agent_on_a_line_prior(cfg)
    logged = []
    train_skills(agent, PointMass(), index, 200, log=lambda phase, m, step: logged.append((phase, m, step)))
    # seed phase included: at the end and at most, tagged by the episode's skill
    episodes = [(m, step) for phase, m, step in logged if phase == "episode"]
    assert [step for _, step in episodes] == [50, 100, 150, 200]
    for m, _ in episodes:
        (end_key, end), (max_key, far) = sorted(m.items())
        skill = end_key.split("/")[0]
        assert skill.startswith("skill_") and end_key == f"{skill}/end_distance" and max_key == f"{skill}/max_distance"
        assert 0.0 <= end <= far <= 50 * 0.025 * np.sqrt(2) + 1e-6  # PointMass's top speed on both axes
    assert any(far > 0.05 for m, _ in episodes for far in m.values())

"""The VGSD agent: a DDPGLearner whose reward is the intrinsic reward (learning/agent.py), and
its ablations (learning/ablations.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import agent_on_a_line_prior, small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.ablations import AdaptationSettings, AdaptingVGSD, VGSDWithoutFill
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.learner import DDPGLearner


def test_agent_updates_and_rewards():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    assert isinstance(agent, DDPGLearner)
    rng = np.random.default_rng(0)
    index = EpisodeIndex([np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(6)])
    agent.fit_normalizer(index)
    losses = [agent.discovery.skill_step(index, rng)["skill_loss"] for _ in range(60)]
    assert np.mean(losses[-10:]) < np.mean(losses[:10])
    values = [agent.value_training.value_step(index, rng)["value_loss"] for _ in range(60)]
    assert np.mean(values[-10:]) < np.mean(values[:10])
    r = EpisodeReplay(1000, 10, 2, 2)
    for z in range(4):
        r.add_episode(rng.normal(size=(11, 2)).astype(np.float32), rng.uniform(-1, 1, (10, 2)), z)
    m = agent.update(r, rng)
    assert np.isfinite(m["critic_loss"]) and np.isfinite(m["intr_reward"])
    a = agent.act(np.zeros(2), 1)  # noise-free: the actor's output on the normalised state
    with torch.no_grad():
        np.testing.assert_allclose(
            a, agent.actor(agent.window_input(np.zeros(2)), torch.tensor([1]))[0].numpy(), atol=1e-6
        )
    # the matching term's sign: with the value term off, the skill q_enc reads scores highest
    agent.cfg = agent.cfg.updated({"value_weight": 0.0})
    x = np.array([1.0, 1.0])
    rewards = [agent.reward_for(x, k, x, x) for k in range(4)]
    assert int(np.argmax(rewards)) == agent.skill_estimate(x)
    assert max(rewards) <= 0.0


def test_the_adaptation_ablation_keeps_the_value_model_learning_on_the_agents_futures():
    torch.manual_seed(0)
    agent = AdaptingVGSD(small_cfg(), 2, 2, settings=AdaptationSettings(negatives="both"))
    rng = np.random.default_rng(0)
    index = EpisodeIndex([np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(6)])
    agent.fit_normalizer(index)
    r = EpisodeReplay(1000, 10, 2, 2)
    for z in range(4):
        r.add_episode(rng.normal(size=(11, 2)).astype(np.float32), rng.uniform(-1, 1, (10, 2)), z)
    assert "adaptation_loss" in agent.adaptation_step(index, rng, r)
    assert agent.intrinsic.frozen_reward_cache(r) is None  # the reward's terms change with the value model
    # agent futures as extra negatives can only raise the prior InfoNCE loss on the same batch
    torch.manual_seed(1)
    with torch.no_grad():
        plain = agent.value_training.value_loss(index, np.random.default_rng(5)).item()
        futures = agent.normalizer(torch.as_tensor(r.sample_pairs(32, 4, rng)["x_future"]))
        with_agent = agent.value_training.value_loss(index, np.random.default_rng(5), futures).item()
    assert with_agent > plain
    metrics = agent.learn(r, index, rng)
    assert "value_loss" in metrics and "intr_reward" in metrics
    with pytest.raises(ValueError, match="adaptation negatives"):
        AdaptingVGSD(small_cfg(), 2, 2, settings=AdaptationSettings(negatives="some"))


def test_window_fill_tells_an_episode_start_from_a_return_to_it():
    """The actor and critic read, beside the window of recent states, how much of it is the
    episode's own: at the start (one state, the rest padding) it differs from a window of ten
    states standing at the start, which without it are one input."""
    agent, _ = agent_on_a_line_prior(small_cfg(reward_horizon=10))
    start, back = np.zeros((1, 2)), np.zeros((10, 2))
    assert agent.window_input(start).shape == (1, 10 * 2 + 1)
    assert (
        agent.window_input(start)[0, -1].item() == pytest.approx(0.1) and agent.window_input(back)[0, -1].item() == 1.0
    )
    # the states alone agree
    torch.testing.assert_close(agent.window_input(start)[:, :-1], agent.window_input(back)[:, :-1])
    replay = EpisodeReplay(500, 50, 2, 2)
    for _ in range(4):
        replay.add_episode(np.cumsum(np.full((51, 2), 0.01), 0).astype(np.float32), np.zeros((50, 2)), 0)
    assert np.isfinite(agent.update(replay, np.random.default_rng(0))["critic_loss"])
    assert agent.act(start, 0).shape == (2,)
    # training's inputs are acting's: step t of an episode reads what act reads after t steps
    path = replay.obs[0]
    torch.testing.assert_close(agent.episode_inputs(path)[3], agent.window_input(path[:4])[0])
    torch.manual_seed(0)
    plain = VGSDWithoutFill(small_cfg(reward_horizon=10), 2, 2)
    assert plain.window_input(start).shape == (1, 20) and plain.method == "vgsd-no-window-fill"
    assert np.isfinite(plain.update(replay, np.random.default_rng(0))["critic_loss"])
    # a single state has no padding to tell apart: no fill
    markov, _ = agent_on_a_line_prior(small_cfg(history=False))
    assert markov.act_history == 1 and markov.window_input(start).shape == (1, 2)

"""The intrinsic reward and its cache (learning/intrinsic_reward.py, learning/reward_cache.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent


@pytest.mark.parametrize("timing", ["causal", "forward"])
def test_cached_reward_terms_give_the_computed_rewards(timing):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_timing=timing), 2, 2)
    rng = np.random.default_rng(0)
    index = EpisodeIndex([np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(6)])
    agent.fit_normalizer(index)
    for _ in range(20):
        agent.discovery.skill_step(index, rng), agent.value_training.value_step(index, rng)
    r = EpisodeReplay(50, 10, 2, 2)  # 5 slots: the later episodes overwrite the first
    episodes = [(rng.normal(size=(11, 2)).astype(np.float32), z % 4) for z in range(8)]
    for added, (obs, z) in enumerate(episodes):
        r.add_episode(obs, rng.uniform(-1, 1, (10, 2)), z)
        if added in (2, 3):  # synced part way, then the ring wraps past those slots
            agent.intrinsic.frozen_reward_cache(r)
        cache = agent.intrinsic.frozen_reward_cache(r)
    assert cache.synced == r.added == 8
    b = r.sample(64, 3, agent.cfg.reward_horizon, rng)
    skill = torch.as_tensor(rng.integers(4, size=64))
    cached = agent.intrinsic.batch_rewards(b, skill, r)
    agent.intrinsic.cached = False  # every term computed afresh from the models
    torch.testing.assert_close(cached, agent.intrinsic.batch_rewards(b, skill, r), atol=1e-5, rtol=1e-5)
    assert agent.intrinsic.frozen_reward_cache(r) is None
    agent.intrinsic.cached = True
    past = agent.normalizer(torch.as_tensor(b["past_seq"][:, 0]))
    torch.testing.assert_close(
        cache.phi_at(b["episode"], b["past_t"][:, 0], skill), agent.value.phi(past, skill), atol=1e-6, rtol=1e-5
    )
    # any step of the phase-1 models drops the cache
    agent.value_training.value_step(index, rng)
    assert agent.intrinsic.frozen_reward_cache(r) is not cache


@pytest.mark.parametrize("timing", ["causal", "forward"])
def test_episode_rewards_read_each_step_as_training_does(timing):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_timing=timing, reward_horizon=3), 2, 2)
    obs = np.cumsum(np.random.default_rng(0).normal(size=(9, 2)), 0)
    k, T = 3, 8
    if timing == "causal":  # the reward node's call: from x_{t+1-k} to x_{t+1}
        expected = [agent.reward_for(obs[max(t + 1 - k, 0)], 2, obs[t + 1], obs[t + 1]) for t in range(T)]
    else:
        expected = [agent.reward_for(obs[t], 2, obs[min(t + k, T)], obs[t + 1]) for t in range(T)]
    np.testing.assert_allclose(agent.episode_rewards(obs, 2), expected, rtol=1e-5, atol=1e-5)

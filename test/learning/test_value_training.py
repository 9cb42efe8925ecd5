"""Value training and its negatives (learning/value_training.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent


@pytest.mark.parametrize("labels", ["episode", "future"])
def test_value_pairs_are_labelled_with_their_episodes_skill(labels):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(value_labels=labels), 2, 2)
    # two behaviours that end at the same place and stay there: from the left, from the right
    eps = [
        np.stack([np.r_[np.linspace(s * 0.8, 0, 16), np.zeros(4)], np.zeros(20)], 1).astype(np.float32)
        for s in (-1, 1)
        for _ in range(4)
    ]
    index = EpisodeIndex(eps)
    agent.fit_normalizer(index)
    rng = np.random.default_rng(0)
    for _ in range(300):
        agent.skill_step(index, rng)
    seen = []
    phi = agent.value.phi
    agent.value.phi = lambda x, skill: seen.append(skill) or phi(x, skill)
    batch = agent._prior_batch(index, np.random.default_rng(5))
    agent.value_loss(index, np.random.default_rng(5))
    episode, future = batch[2], batch[1]
    by_episode, by_future = torch.as_tensor(agent.episode_skills(index))[episode], agent.skills.skill_of(future)
    assert (by_episode != by_future).any()  # at the shared end a future state may read either skill
    assert torch.equal(seen[0], by_episode if labels == "episode" else by_future)
    assert agent.cached_episode_skills(index) is agent.cached_episode_skills(index)  # once per prior


def test_noise_box_widens_to_the_states_the_agent_reached():
    agent = VGSDAgent(small_cfg(noise_covers_replay=True), 2, 2)
    index = EpisodeIndex([np.stack([np.linspace(0, 0.5, 20), np.zeros(20)], 1).astype(np.float32) for _ in range(3)])
    agent.fit_normalizer(index)
    prior_low, prior_high = agent.noise_low.clone(), agent.noise_high.clone()
    replay = EpisodeReplay(100, 10, 2, 2)
    replay.add_episode(np.tile(np.array([[0.0, 0.0], [1.0, -1.0]], np.float32), (6, 1))[:11], np.zeros((10, 2)), 0)
    agent.learn(replay, index, np.random.default_rng(0))
    reached = agent.normalizer(torch.tensor([[1.0, -1.0]]))[0]
    assert torch.all(agent.noise_high >= torch.maximum(prior_high, reached)) and torch.all(
        agent.noise_low <= torch.minimum(prior_low, reached)
    )
    # where the agent went past the prior's box
    assert agent.noise_high[0] == reached[0] and agent.noise_low[1] == reached[1]
    noise = agent.noise_states(2000)
    assert noise[:, 0].max() > 0.9 * reached[0]
    agent.widen_noise_box(np.zeros((3, 2), np.float32))  # states inside the box never shrink it
    assert agent.noise_high[0] == reached[0]
    off = VGSDAgent(small_cfg(noise_covers_replay=False), 2, 2)
    off.fit_normalizer(index)
    off.learn(replay, index, np.random.default_rng(0))
    assert torch.equal(off.noise_high, prior_high)


def four_paths_prior() -> EpisodeIndex:
    """Four straight paths out of the origin that stop 0.5 m out, three episodes each."""
    ramp = np.minimum(np.arange(20) * 0.05, 0.5)
    return EpisodeIndex(
        [
            np.stack([ramp * dx, ramp * dy], 1).astype(np.float32)
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
            for _ in range(3)
        ]
    )


def test_noise_self_negatives_keep_states_off_the_prior_unrewarding():
    # Off the prior (diagonally out, toward the box's corners), staying put must not look like a
    # likely future.
    index = four_paths_prior()
    far = torch.tensor([[0.6, 0.6], [-0.6, 0.6], [0.6, -0.6], [-0.7, -0.7]])
    staying_off_prior = {}
    for on in (False, True):
        torch.manual_seed(0)
        agent = VGSDAgent(small_cfg(noise_self_negatives=on, noise_margin=1.0, reward_horizon=3), 2, 2)
        agent.fit_normalizer(index)
        rng = np.random.default_rng(0)
        for _ in range(300):
            agent.value_step(index, rng)
        with torch.no_grad():
            x = agent.normalizer(far).repeat(4, 1)
            z = torch.arange(4).repeat_interleave(len(far))
            staying_off_prior[on] = agent.value.value(x, z, x).max().item()
    assert staying_off_prior[True] < staying_off_prior[False] - 0.1


@pytest.mark.slow
def test_noise_agent_negatives_keep_where_the_agent_went_off_the_prior_unrewarding():
    # The agent runs past the prior to (0.8, 0.8) and stays there. With the agent's futures as
    # negatives of the uniform anchors too, staying there is worth less after the adaptation, and
    # staying at a mode's end is not.
    index = four_paths_prior()
    corner = np.array([0.8, 0.8], np.float32)
    replay = EpisodeReplay(1000, 19, 2, 2)
    for z in range(4):
        replay.add_episode(
            np.concatenate([np.linspace([0, 0], corner, 8), np.repeat(corner[None], 12, 0)]).astype(np.float32),
            np.zeros((19, 2)),
            z,
        )
    staying = {}
    for on in (False, True):
        corner_values, end_values = [], []
        for seed in range(3):
            torch.manual_seed(seed)
            agent = VGSDAgent(small_cfg(noise_agent_negatives=on, noise_covers_replay=True, reward_horizon=3), 2, 2)
            agent.fit_normalizer(index)
            rng = np.random.default_rng(seed)
            for _ in range(200):
                agent.value_step(index, rng)
            agent.widen_noise_box(replay.obs[: replay.size])
            for _ in range(300):
                agent.value_step(index, rng, replay)
            with torch.no_grad():
                x = agent.normalizer(torch.as_tensor(corner[None])).repeat(4, 1)
                corner_values.append(agent.value.value(x, torch.arange(4), x).max().item())
                ends = agent.normalizer(torch.tensor([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.5], [0.0, -0.5]]))
                end_values.append(
                    torch.stack([agent.value.value(ends, torch.full((4,), k), ends) for k in range(4)])
                    .max(0)
                    .values.min()
                    .item()
                )
        staying[on] = (np.mean(corner_values), np.mean(end_values))
    assert staying[True][0] < staying[False][0] - 0.05
    assert staying[True][1] > staying[False][1] - 0.05

"""Value training and its negatives (learning/value_training.py)."""

import numpy as np
import torch
from learning_helpers import small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent


def test_value_pairs_are_labelled_with_their_episodes_skill():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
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
        agent.discovery.skill_step(index, rng)
    training = agent.value_training
    seen = []
    phi = agent.value.phi
    agent.value.phi = lambda x, skill: seen.append(skill) or phi(x, skill)
    x, episode, _, _, x_k = training.prior_batch(index, np.random.default_rng(5))
    training.value_loss(index, np.random.default_rng(5))
    by_episode = torch.as_tensor(agent.discovery.episode_skills(index))[episode]
    assert (by_episode != agent.skills.skill_of(x_k)).any()  # at the shared end a state may read either skill
    assert torch.equal(seen[0], by_episode)
    assert agent.discovery.cached_episode_skills(index) is agent.discovery.cached_episode_skills(index)  # once


def test_noise_box_widens_to_the_states_the_agent_reached():
    agent = VGSDAgent(small_cfg(), 2, 2)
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
    noise = agent.value_training.noise_states(2000)
    assert noise[:, 0].max() > 0.9 * reached[0]
    agent.value_training.widen_noise_box(np.zeros((3, 2), np.float32))  # states inside the box never shrink it
    assert agent.noise_high[0] == reached[0]


def test_with_other_cameras_the_skills_see_them_and_the_value_model_the_recording_alone(monkeypatch):
    """``augment_views``: which skill a video shows must not depend on its camera, but the value
    model scores the robot's own camera in phase 2, so it learns on the recording alone."""
    from vgsd_ros.learning.pretrain import pretrain
    from vgsd_ros.learning.skill_discovery import SkillDiscovery
    from vgsd_ros.learning.value_training import ValueTraining

    episodes = [np.linspace(0, 0.5, 11)[:, None] * np.array([[1.0, s]]) for s in (0.0, 1.0, -1.0)]
    views = [[e + 0.05 for e in episodes]]  # another camera: every frame moved
    seen = {"skill": set(), "value": set()}
    skill_step, value_step = SkillDiscovery.skill_step, ValueTraining.value_step
    monkeypatch.setattr(
        SkillDiscovery,
        "skill_step",
        lambda self, index, rng: seen["skill"].add(index.views is not None) or skill_step(self, index, rng),
    )
    monkeypatch.setattr(
        ValueTraining,
        "value_step",
        lambda self, index, rng: seen["value"].add(index.views is not None) or value_step(self, index, rng),
    )
    pretrain(small_cfg(pretrain_steps=3), episodes, 2, views=views)
    assert seen == {"skill": {True}, "value": {False}}

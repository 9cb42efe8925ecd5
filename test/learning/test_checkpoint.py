"""Any learner saved and loaded back: VGSD and every baseline, without its prior (learning/checkpoint.py)."""

import numpy as np
import pytest
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.baselines import BASELINES, ScratchDDPG, make_baseline
from vgsd_ros.learning.checkpoint import load_checkpoint, load_learner, save_checkpoint
from vgsd_ros.learning.config import VGSDConfig


def _prior() -> EpisodeIndex:
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    return EpisodeIndex([np.outer(np.linspace(0, 0.8, 21), [np.cos(a), np.sin(a)]).astype(np.float32) for a in angles])


def _learner(method: str, cfg: VGSDConfig):
    torch.manual_seed(1)
    if method == "vgsd":
        agent = VGSDAgent(cfg, 2, 2)
        agent.fit_normalizer(_prior())
        return agent
    if method == "scratch":
        return ScratchDDPG(cfg, 2, 2)
    return make_baseline(method, cfg, _prior(), 2)


@pytest.mark.parametrize("method", ["vgsd", "scratch", *BASELINES])
def test_every_learner_acts_the_same_after_a_save_and_load(tmp_path, method):
    cfg = VGSDConfig(num_skills=4, hidden=32, repr_dim=8, batch_size=32, seed=3)
    learner = _learner(method, cfg)
    # weights unlike a fresh learner's, so that a load that kept the fresh ones would fail
    with torch.no_grad():
        for p in learner.ddpg.actor.parameters():
            p.add_(torch.randn_like(p))
    save_checkpoint(tmp_path, learner, {"env": "pointmass"})
    loaded, meta = load_learner(tmp_path)
    assert type(loaded) is type(learner) and meta == {"env": "pointmass"}
    assert loaded.eval_skills() == learner.eval_skills()
    obs = np.array([0.3, -0.2])
    for skill in learner.eval_skills():
        np.testing.assert_array_equal(loaded.act(obs, skill), learner.act(obs, skill))
    if method in ("gcrl", "discern"):  # the goal bank, the prior's states, came with the weights
        torch.testing.assert_close(loaded.goals, learner.goals)


def test_load_checkpoint_names_a_baseline_it_cannot_read_as_vgsd(tmp_path):
    save_checkpoint(tmp_path, _learner("diayn", VGSDConfig(num_skills=4, hidden=32)), {})
    with pytest.raises(ValueError, match="holds a diayn learner, not a VGSD agent; load it with load_learner"):
        load_checkpoint(tmp_path)

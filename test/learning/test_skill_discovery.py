"""Skill discovery: live skills, splits and merges (learning/skill_discovery.py)."""

import re

import numpy as np
import pytest
import torch
from learning_helpers import small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.agent import VGSDAgent


def test_live_skills_are_the_codes_prior_episodes_express():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    # two behaviours, 20 frames each: left and right of the origin
    eps = [
        np.stack([np.linspace(0, s * 0.8, 20), np.zeros(20)], 1).astype(np.float32) for s in (-1, 1) for _ in range(4)
    ]
    index = EpisodeIndex(eps)
    agent.fit_normalizer(index)
    rng = np.random.default_rng(0)
    for _ in range(300):
        agent.discovery.skill_step(index, rng)
    live = agent.discovery.find_live_skills(index)
    assert len(live) == 2 and agent.eval_skills() == live
    assert {agent.init_meta(rng) for _ in range(50)} == set(live)
    dead = next(z for z in range(4) if z not in live)
    assert agent.check_skill(live[0]) == live[0]
    with pytest.raises(
        ValueError, match=re.escape(f"{dead} is not one the model found in its prior; expected one of {live}")
    ):
        agent.check_skill(dead)
    with pytest.raises(ValueError, match=r"expected an integer in \[0, 3\], got 7"):
        agent.check_skill(7)
    from vgsd_ros.learning.ddpg import relabel_skills

    relabelled = relabel_skills(torch.full((500,), dead), agent.live, 1.0)
    assert set(relabelled.tolist()) == set(live)


def test_split_skills_copies_a_code_and_shares_its_probability():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    x = torch.randn(64, 2)
    before_enc, before_dec = agent.skills.encode(x), agent.skills.decode(x)
    agent.skills.split_skills([1], [3])
    after_enc, after_dec = agent.skills.encode(x), agent.skills.decode(x)
    for before, after in ((before_enc, after_enc), (before_dec, after_dec)):
        # the copy is perturbed by 1 % of the head's weights: the two halves agree closely
        assert torch.allclose(after[:, 1], after[:, 3], rtol=0.1)
        # the other skills keep their share relative to the source's mass
        rest = before[:, [0, 2]] / (before[:, [0, 2]].sum(1, keepdim=True) + before[:, 1:2])
        assert torch.allclose(
            after[:, [0, 2]] / (after[:, [0, 2]].sum(1, keepdim=True) + after[:, [1, 3]].sum(1, keepdim=True)),
            rest,
            atol=0.02,
        )


def forked_prior() -> list[np.ndarray]:
    """Two forks, right and left of the origin: each a trunk to x = ±0.4, then branches up and
    down to (±0.8, ±0.3); the two branches of a fork share their first 10 frames."""
    episodes = []
    for side in (-1, 1):
        for branch in (-1, 1):
            trunk = np.stack([np.linspace(0, side * 0.4, 10), np.zeros(10)], 1)
            fork = np.stack([np.linspace(side * 0.44, side * 0.8, 10), np.linspace(0.03, 0.3, 10) * branch], 1)
            path = np.concatenate([trunk, fork]).astype(np.float32)
            rng = np.random.default_rng(len(episodes))
            episodes += [path + rng.normal(0, 0.01, path.shape).astype(np.float32) for _ in range(4)]
    return episodes


def branch_skills(skill_splits: int, seed: int, skill_gap: float = 7.0) -> list[int]:
    """The skill each episode of ``forked_prior`` expresses after skill pretraining."""
    from vgsd_ros.learning.pretrain import train_skills_on_prior

    index = EpisodeIndex(forked_prior())
    cfg = small_cfg(seed=seed, pretrain_steps=900, skill_splits=skill_splits, skill_gap=skill_gap).updated(
        {"hidden": 128, "pretrain_batch": 128}
    )
    torch.manual_seed(seed)
    agent = VGSDAgent(cfg, 2, 2)
    agent.fit_normalizer(index)
    train_skills_on_prior(agent, index, np.random.default_rng(seed))
    codes = agent.skills.skill_of(agent.normalizer(torch.as_tensor(index.frames))).numpy()
    return [int(np.bincount(codes[s : s + n], minlength=4).argmax()) for s, n in zip(index.starts, index.lengths)]


@pytest.mark.slow
def test_split_skills_let_the_branches_of_a_fork_have_their_own_skills():
    def separated(per_episode: list[int]) -> bool:
        branches = [set(per_episode[4 * b : 4 * b + 4]) for b in range(4)]
        return all(len(b) == 1 for b in branches) and len(set().union(*branches)) == 4

    seeds = range(3)
    assert all(separated(branch_skills(2, seed)) for seed in seeds)
    # without any split (nor merges) InfoNCE often leaves codes dead, and a fork's branches share one
    assert sum(separated(branch_skills(0, seed, skill_gap=0.0)) for seed in seeds) < len(seeds)
    # the split along the widest gap after the merges parts them too
    assert all(separated(branch_skills(0, seed)) for seed in seeds)


def test_merge_skills_adds_the_probabilities_of_merged_codes():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    x = torch.randn(16, 2)
    before = agent.skills.encode(x)
    agent.skills.merge_skills([3], 1)
    after = agent.skills.encode(x)
    torch.testing.assert_close(after[:, 1], before[:, 1] + before[:, 3])
    assert torch.all(after[:, 3] == 0) and torch.allclose(after.sum(1), torch.ones(16))
    agent.skills.merge_skills([1], 0)  # what was merged into 1 follows it
    torch.testing.assert_close(agent.skills.encode(x)[:, 0], before[:, [0, 1, 3]].sum(1))


def test_skills_that_part_one_behaviour_along_its_spread_are_merged():
    from vgsd_ros.learning.pretrain import train_skills_on_prior

    # two behaviours, each a fan of straight lines over ±3° (the shipped priors' jitter)
    rng = np.random.default_rng(0)
    episodes, labels = [], []
    for label, heading in enumerate((0.0, 180.0)):
        for angle in np.radians(heading + rng.uniform(-3, 3, 12)):
            r = np.linspace(0, 0.8, 25)[:, None]
            episodes.append((r * [np.cos(angle), np.sin(angle)]).astype(np.float32))
            labels.append(label)
    index = EpisodeIndex(episodes)
    cfg = small_cfg(pretrain_steps=900).updated({"hidden": 128, "pretrain_batch": 128})

    def owners(**kw) -> np.ndarray:
        torch.manual_seed(0)
        agent = VGSDAgent(cfg.updated(kw), 2, 2)
        agent.fit_normalizer(index)
        live = train_skills_on_prior(agent, index, np.random.default_rng(0))
        owner = agent.discovery.episode_skills(index)
        assert set(owner) == set(live)
        return owner

    # unmerged, the fans are cut in two along their spread (by InfoNCE itself here)
    assert len(set(owners(skill_splits=0, skill_gap=0.0))) == 4
    for splits in (0, 2):
        owner = owners(skill_splits=splits)
        assert len(set(owner)) == 2 and [len(set(owner[np.array(labels) == lab])) for lab in (0, 1)] == [1, 1]


def test_reaches_that_differ_only_in_where_they_stop_get_skills_of_their_own():
    """A short and a long reach along each of two headings (the ``stops`` class): InfoNCE parts
    each heading along its jitter, the merges join the halves, and the split along the widest gap
    gives the short and the long reach each a skill."""
    from vgsd_ros.learning.pretrain import train_skills_on_prior

    rng = np.random.default_rng(0)
    episodes, labels = [], []
    for heading in (0.0, 180.0):
        for reach in (0.4, 0.8):
            for angle in np.radians(heading + rng.uniform(-3, 3, 8)):
                r = np.minimum(np.arange(50) * 0.025, reach)[:, None]  # out at PointMass speed, then stay
                episodes.append((r * [np.cos(angle), np.sin(angle)]).astype(np.float32))
                labels.append((heading, reach))
    index = EpisodeIndex(episodes)
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(pretrain_steps=900).updated({"hidden": 128, "pretrain_batch": 128}), 2, 2)
    agent.fit_normalizer(index)
    splits = []
    live = train_skills_on_prior(
        agent, index, np.random.default_rng(0), log=lambda _, m, __: splits.append(m) if "split_skill" in m else None
    )
    owner = agent.discovery.episode_skills(index)
    by_mode = {lab: set(owner[[i for i, x in enumerate(labels) if x == lab]]) for lab in set(labels)}
    assert all(len(s) == 1 for s in by_mode.values()) and len(set().union(*by_mode.values())) == 4 == len(live)
    assert splits and all(m["gap_ratio"] >= agent.cfg.skill_gap for m in splits)

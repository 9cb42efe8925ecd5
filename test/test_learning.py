"""Models, losses, the agent, DDPG, pretraining and phase 2 on small configurations."""

import re

import numpy as np
import pytest
import torch

from vgsd_ros.data.pairs import EpisodeIndex, sample_episode_pairs, sample_future_pairs
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.checkpoint import load_checkpoint, save_checkpoint
from vgsd_ros.learning.config import VGSDConfig, load_config
from vgsd_ros.learning.losses import negatives_only_loss, skill_infonce_loss, value_infonce_loss
from learning_helpers import agent_on_a_line_prior, small_cfg


def test_skill_infonce_prefers_consistent_balanced_codes():
    eye = torch.eye(4).repeat(8, 1)  # 32 samples, 4 balanced skills
    no_mask = torch.zeros(32, 32, dtype=torch.bool)
    good = skill_infonce_loss(eye * 0.97 + 0.0075, eye * 0.97 + 0.0075, no_mask)
    collapsed = torch.zeros(32, 4)
    collapsed[:, 0] = 1.0
    bad = skill_infonce_loss(collapsed, collapsed, no_mask)
    assert good < bad
    assert bad == pytest.approx(np.log(32), rel=1e-3)


def test_value_infonce_masks_same_episode_negatives():
    phi = torch.nn.functional.normalize(torch.randn(6, 8), dim=-1)
    same = torch.zeros(6, 6, dtype=torch.bool)
    all_same = torch.ones(6, 6, dtype=torch.bool)
    assert value_infonce_loss(phi, phi, same, 0.1) < np.log(6)
    assert value_infonce_loss(phi, phi, all_same, 0.1) == pytest.approx(0.0, abs=1e-6)


def test_negatives_only_loss_decreases_with_similarity():
    a = torch.nn.functional.normalize(torch.randn(5, 8), dim=-1)
    mask = torch.ones(5, 5, dtype=torch.bool)
    assert negatives_only_loss(a, -a, mask, 0.1) < negatives_only_loss(a, a, mask, 0.1)


def test_future_pairs_stay_in_their_episode():
    eps = [np.full((10, 1), i, np.float32) + np.arange(10)[:, None] / 100 for i in range(5)]
    b = sample_future_pairs(EpisodeIndex(eps), 500, 3, np.random.default_rng(0))
    assert np.all(np.floor(b.x) == np.floor(b.x_future))
    assert np.all((b.offset >= 0) & (b.offset <= 3))
    assert np.all(b.x_future >= b.x)
    k = sample_future_pairs(EpisodeIndex(eps), 500, 3, np.random.default_rng(0), step=4)
    t = np.round((k.x % 1) * 100)  # each frame's time in its episode
    np.testing.assert_allclose(np.round((k.x_step % 1) * 100), np.minimum(t + 4, 9))
    assert np.all(np.floor(k.x_step) == np.floor(k.x))


def test_episode_pairs_are_two_frames_of_one_episode_in_either_order():
    eps = [np.full((10, 1), i, np.float32) + np.arange(10)[:, None] / 100 for i in range(5)]
    a, b, ep = sample_episode_pairs(EpisodeIndex(eps), 2000, np.random.default_rng(0))
    assert np.all(np.floor(a) == np.floor(b)) and np.all(np.floor(a[:, 0]) == ep)
    assert np.all(a != b)  # never the frame itself
    assert (b > a).mean() == pytest.approx(0.5, abs=0.05)  # the past as often as the future
    ta = np.round((a % 1) * 100)
    assert set(np.unique(ta)) == set(range(10))


def test_live_skills_are_the_codes_prior_episodes_express():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    # two behaviours, 20 frames each: left and right of the origin
    eps = [np.stack([np.linspace(0, s * 0.8, 20), np.zeros(20)], 1).astype(np.float32) for s in (-1, 1) for _ in range(4)]
    index = EpisodeIndex(eps)
    agent.fit_normalizer(index)
    rng = np.random.default_rng(0)
    for _ in range(300):
        agent.skill_step(index, rng)
    live = agent.find_live_skills(index)
    assert len(live) == 2 and agent.eval_skills() == live
    assert {agent.init_meta(rng) for _ in range(50)} == set(live)
    dead = next(z for z in range(4) if z not in live)
    assert agent.check_skill(live[0]) == live[0]
    with pytest.raises(ValueError, match=re.escape(f"{dead} is not one the model found in its prior; expected one of {live}")):
        agent.check_skill(dead)
    with pytest.raises(ValueError, match=r"expected an integer in \[0, 3\], got 7"):
        agent.check_skill(7)
    from vgsd_ros.learning.ddpg import relabel_skills

    relabelled = relabel_skills(torch.full((500,), dead), agent.live, 1.0)
    assert set(relabelled.tolist()) == set(live)
    off = VGSDAgent(small_cfg(live_skills=False), 2, 2)
    off.fit_normalizer(index)
    assert off.find_live_skills(index) == [0, 1, 2, 3]


@pytest.mark.parametrize("labels", ["episode", "future"])
def test_value_pairs_are_labelled_with_their_episodes_skill(labels):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(value_labels=labels), 2, 2)
    # two behaviours that end at the same place and stay there: from the left, from the right
    eps = [np.stack([np.r_[np.linspace(s * 0.8, 0, 16), np.zeros(4)], np.zeros(20)], 1).astype(np.float32) for s in (-1, 1) for _ in range(4)]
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


def test_replay_sample_shapes():
    r = EpisodeReplay(1000, 10, 2, 2)
    for z in range(3):
        r.add_episode(np.random.rand(11, 2).astype(np.float32), np.random.rand(10, 2), z)
    b = r.sample(16, 3, 4, np.random.default_rng(0))
    assert b["obs_seq"].shape == (16, 4, 2) and b["future_seq"].shape == (16, 3, 2)
    # history windows end at each x_{t+i}, the earliest states clipped to x_0
    r.add_episode(np.repeat(np.arange(11, dtype=np.float32)[:, None], 2, 1), np.zeros((10, 2)), 0)
    h = r.sample(64, 3, 4, np.random.default_rng(1), history=5)
    assert h["history_seq"].shape == (64, 4, 5, 2)
    mine = h["episode"] == 3
    ends = h["obs_seq"][mine, :, 0]
    np.testing.assert_array_equal(h["history_seq"][mine, :, -1, 0], ends)
    np.testing.assert_array_equal(h["history_seq"][mine, :, 0, 0], np.maximum(ends - 4, 0))
    with pytest.raises(ValueError, match="expected 11 observations"):
        r.add_episode(np.zeros((5, 2)), np.zeros((10, 2)), 0)


def test_agent_updates_and_rewards():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(), 2, 2)
    rng = np.random.default_rng(0)
    index = EpisodeIndex([np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(6)])
    agent.fit_normalizer(index)
    losses = [agent.skill_step(index, rng)["skill_loss"] for _ in range(60)]
    assert np.mean(losses[-10:]) < np.mean(losses[:10])
    values = [agent.value_step(index, rng)["value_loss"] for _ in range(60)]
    assert np.mean(values[-10:]) < np.mean(values[:10])
    r = EpisodeReplay(1000, 10, 2, 2)
    for z in range(4):
        r.add_episode(rng.normal(size=(11, 2)).astype(np.float32), rng.uniform(-1, 1, (10, 2)), z)
    m = agent.update(r, rng)
    assert np.isfinite(m["critic_loss"]) and np.isfinite(m["intr_reward"])
    agent.cfg = agent.cfg.updated({"adaptation_negatives": "both"})
    assert "adaptation_loss" in agent.value_step(index, rng, r)
    # agent futures as extra negatives can only raise the prior InfoNCE loss on the same batch
    torch.manual_seed(1)
    with torch.no_grad():
        plain = agent.value_loss(index, np.random.default_rng(5)).item()
        futures = agent.normalizer(torch.as_tensor(r.sample_pairs(32, 4, rng)["x_future"]))
        with_agent = agent.value_loss(index, np.random.default_rng(5), futures).item()
    assert with_agent > plain
    a = agent.act(np.zeros(2), 1)  # noise-free: the actor's output on the normalised state
    with torch.no_grad():
        np.testing.assert_allclose(a, agent.ddpg.actor(agent.policy_input(np.zeros(2)), torch.tensor([1]))[0].numpy(), atol=1e-6)
    # the matching term's sign: with the value term off, the skill q_enc reads scores highest
    agent.cfg = agent.cfg.updated({"value_weight": 0.0})
    x = np.array([1.0, 1.0])
    rewards = [agent.reward_for(x, k, x, x) for k in range(4)]
    assert int(np.argmax(rewards)) == agent.skill_estimate(x)
    assert max(rewards) <= 0.0


@pytest.mark.parametrize("timing", ["causal", "forward"])
def test_cached_reward_terms_give_the_computed_rewards(timing):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_timing=timing, lookahead="none" if timing == "forward" else "reward", act_by="actor"), 2, 2)
    rng = np.random.default_rng(0)
    index = EpisodeIndex([np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(6)])
    agent.fit_normalizer(index)
    for _ in range(20):
        agent.skill_step(index, rng), agent.value_step(index, rng)
    r = EpisodeReplay(50, 10, 2, 2)  # 5 slots: the later episodes overwrite the first
    episodes = [(rng.normal(size=(11, 2)).astype(np.float32), z % 4) for z in range(8)]
    for added, (obs, z) in enumerate(episodes):
        r.add_episode(obs, rng.uniform(-1, 1, (10, 2)), z)
        if added in (2, 3):  # synced part way, then the ring wraps past those slots
            agent.frozen_reward_cache(r)
        cache = agent.frozen_reward_cache(r)
    assert cache.synced == r.added == 8
    b = r.sample(64, 3, agent.cfg.reward_horizon, rng)
    skill = torch.as_tensor(rng.integers(4, size=64))
    torch.testing.assert_close(agent.batch_intr_reward(b, skill, cache), agent.batch_intr_reward(b, skill), atol=1e-5, rtol=1e-5)
    past = agent.normalizer(torch.as_tensor(b["past_seq"][:, 0]))
    torch.testing.assert_close(cache.phi_at(b["episode"], b["past_t"][:, 0], skill), agent.value.phi(past, skill), atol=1e-6, rtol=1e-5)
    # any step of the phase-1 models drops the cache; with value_adaptation there is none
    agent.value_step(index, rng)
    assert agent.frozen_reward_cache(r) is not cache
    agent.cfg = agent.cfg.updated({"value_adaptation": True})
    assert agent.frozen_reward_cache(r) is None


def test_noise_box_widens_to_the_states_the_agent_reached():
    agent = VGSDAgent(small_cfg(noise_covers_replay=True), 2, 2)
    index = EpisodeIndex([np.stack([np.linspace(0, 0.5, 20), np.zeros(20)], 1).astype(np.float32) for _ in range(3)])
    agent.fit_normalizer(index)
    prior_low, prior_high = agent.noise_low.clone(), agent.noise_high.clone()
    replay = EpisodeReplay(100, 10, 2, 2)
    replay.add_episode(np.tile(np.array([[0.0, 0.0], [1.0, -1.0]], np.float32), (6, 1))[:11], np.zeros((10, 2)), 0)
    agent.learn(replay, index, np.random.default_rng(0))
    reached = agent.normalizer(torch.tensor([[1.0, -1.0]]))[0]
    assert torch.all(agent.noise_high >= torch.maximum(prior_high, reached)) and torch.all(agent.noise_low <= torch.minimum(prior_low, reached))
    assert agent.noise_high[0] == reached[0] and agent.noise_low[1] == reached[1]  # where the agent went past the prior's box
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
    return EpisodeIndex([np.stack([ramp * dx, ramp * dy], 1).astype(np.float32) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)) for _ in range(3)])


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


def test_noise_agent_negatives_keep_where_the_agent_went_off_the_prior_unrewarding():
    # The agent runs past the prior to (0.8, 0.8) and stays there. With the agent's futures as
    # negatives of the uniform anchors too, staying there is worth less after the adaptation, and
    # staying at a mode's end is not.
    index = four_paths_prior()
    corner = np.array([0.8, 0.8], np.float32)
    replay = EpisodeReplay(1000, 19, 2, 2)
    for z in range(4):
        replay.add_episode(np.concatenate([np.linspace([0, 0], corner, 8), np.repeat(corner[None], 12, 0)]).astype(np.float32), np.zeros((19, 2)), z)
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
            agent.widen_noise_box(replay.obs[:replay.size])
            for _ in range(300):
                agent.value_step(index, rng, replay)
            with torch.no_grad():
                x = agent.normalizer(torch.as_tensor(corner[None])).repeat(4, 1)
                corner_values.append(agent.value.value(x, torch.arange(4), x).max().item())
                ends = agent.normalizer(torch.tensor([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.5], [0.0, -0.5]]))
                end_values.append(torch.stack([agent.value.value(ends, torch.full((4,), k), ends) for k in range(4)]).max(0).values.min().item())
        staying[on] = (np.mean(corner_values), np.mean(end_values))
    assert staying[True][0] < staying[False][0] - 0.05
    assert staying[True][1] > staying[False][1] - 0.05


@pytest.mark.parametrize("timing", ["causal", "forward"])
def test_episode_rewards_read_each_step_as_training_does(timing):
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_timing=timing, reward_horizon=3, lookahead="none", act_by="actor"), 2, 2)
    obs = np.cumsum(np.random.default_rng(0).normal(size=(9, 2)), 0)
    k, T = 3, 8
    if timing == "causal":  # the reward node's call: from x_{t+1-k} to x_{t+1}
        expected = [agent.reward_for(obs[max(t + 1 - k, 0)], 2, obs[t + 1], obs[t + 1]) for t in range(T)]
    else:
        expected = [agent.reward_for(obs[t], 2, obs[min(t + k, T)], obs[t + 1]) for t in range(T)]
    np.testing.assert_allclose(agent.episode_rewards(obs, 2), expected, rtol=1e-5, atol=1e-5)


def test_checkpoint_round_trip_and_errors(tmp_path):
    agent = VGSDAgent(small_cfg(), 2, 2)
    save_checkpoint(tmp_path / "run", agent, {"env_steps": 5})
    assert not list((tmp_path / "run").glob("*.tmp"))
    loaded, meta = load_checkpoint(tmp_path / "run")
    assert meta["env_steps"] == 5 and loaded.num_skills == 4
    for k, v in agent.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v)
    with pytest.raises(FileNotFoundError, match="no model.pt"):
        load_checkpoint(tmp_path / "nowhere")
    # a checkpoint from before live skills offers all K
    payload = torch.load(tmp_path / "run" / "model.pt", weights_only=False)
    del payload["state_dict"]["live"]
    torch.save(payload, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt")[0].live_skills == [0, 1, 2, 3]
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a vgsd_ros model"):
        load_checkpoint(tmp_path / "bad.pt")
    # the DDPG width fixes the actor's and critic's shapes: a clear message, not a state_dict error
    with pytest.raises(ValueError, match="policy_hidden is 0 there, 16 in the config"):
        load_checkpoint(tmp_path / "run", {"policy_hidden": 16})
    # a checkpoint from before policy_hidden used the phase-1 width
    del payload["config"]["policy_hidden"]
    torch.save(payload, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt")[0].cfg.policy_hidden == 0


def test_config_from_ros_parameter_file(tmp_path, repo):
    cfg = load_config(repo / "config" / "pointmass.yaml")
    assert cfg.joint_names == ["root_x", "root_y"]
    f = tmp_path / "c.yaml"
    f.write_text("trainer_node:\n  ros__parameters:\n    num_skills: 5\n    bogus: 1\n")
    with pytest.raises(ValueError, match=r"unknown trainer_node parameters \['bogus'\]"):
        load_config(f)
    assert load_config(None, {"num_skills": 6}).num_skills == 6
    with pytest.raises(ValueError, match="num_skills must be a whole number, got '6'"):
        load_config(None, {"num_skills": "6"})  # typed, not cast: a string is not a count


def test_config_rejects_unknown_choices():
    from vgsd_ros.learning.config import VGSDConfig

    with pytest.raises(ValueError, match="reward_timing must be one of causal, forward"):
        VGSDConfig().updated({"reward_timing": "sideways"})
    with pytest.raises(ValueError, match="skill_relabel must be in"):
        VGSDConfig(skill_relabel=1.5)
    with pytest.raises(ValueError, match="policy_hidden must be >= 0"):
        VGSDConfig(policy_hidden=-1)
    # the DDPG nets take policy_hidden where it is set, the shared hidden width otherwise
    assert VGSDConfig(hidden=64).policy_width == 64 and VGSDConfig(hidden=64, policy_hidden=32).policy_width == 32
    assert VGSDAgent(small_cfg(policy_hidden=16), 2, 2).ddpg.actor.net[0].out_features == 16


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

    cfg = small_cfg(stddev=0.4, stddev_final=0.1, seed_frames=100, train_steps=300, value_adaptation=False)
    assert exploration_stddev(cfg, 0) == exploration_stddev(cfg, 100) == pytest.approx(0.4)
    assert exploration_stddev(cfg, 200) == pytest.approx(0.25)
    assert exploration_stddev(cfg, 300) == exploration_stddev(cfg, 900) == pytest.approx(0.1)
    # train_skills sets it on the learner before each episode: acting and target smoothing use it
    agent, index = agent_on_a_line_prior(cfg)
    train_skills(agent, PointMass(), index, 300)
    assert agent.ddpg.stddev == pytest.approx(exploration_stddev(cfg, 250))  # the last episode's start
    # phase 3 explores with a constant noise, whatever was set before: from learned skills the
    # one phase 2 ends on, from scratch the one it starts with
    agent.cfg = agent.cfg.updated({"act_by": "lookahead"})
    agent.ddpg.stddev = 0.33
    finetune(agent, PointMass(), parse_task("reach:0.5,0"), 50, eval_every=50, eval_episodes=1)
    assert agent.ddpg.stddev == pytest.approx(0.1)
    assert agent.cfg.act_by == "actor"  # the task is the actor's to learn: the lookahead plans for the intrinsic reward
    finetune(agent, PointMass(), parse_task("reach:0.5,0"), 50, pretrained=False, eval_every=50, eval_episodes=1)
    assert agent.ddpg.stddev == pytest.approx(0.4)


def test_every_phase2_episode_logs_how_far_its_skill_went():
    from vgsd_ros.envs.pointmass import PointMass
    from vgsd_ros.learning.train import train_skills

    cfg = small_cfg(seed_frames=100, train_steps=200, value_adaptation=False)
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
        assert torch.allclose(after[:, [0, 2]] / (after[:, [0, 2]].sum(1, keepdim=True) + after[:, [1, 3]].sum(1, keepdim=True)), rest, atol=0.02)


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


def branch_skills(skill_splits: int, seed: int) -> list[int]:
    """The skill each episode of ``forked_prior`` expresses after skill pretraining."""
    from vgsd_ros.learning.pretrain import train_skills_on_prior

    index = EpisodeIndex(forked_prior())
    cfg = small_cfg(seed=seed, pretrain_steps=900, skill_splits=skill_splits).updated({"hidden": 128, "pretrain_batch": 128})
    torch.manual_seed(seed)
    agent = VGSDAgent(cfg, 2, 2)
    agent.fit_normalizer(index)
    train_skills_on_prior(agent, index, np.random.default_rng(seed))
    codes = agent.skills.skill_of(agent.normalizer(torch.as_tensor(index.frames))).numpy()
    return [int(np.bincount(codes[s:s + n], minlength=4).argmax()) for s, n in zip(index.starts, index.lengths)]


def test_split_skills_let_the_branches_of_a_fork_have_their_own_skills():
    def separated(per_episode: list[int]) -> bool:
        branches = [set(per_episode[4 * b:4 * b + 4]) for b in range(4)]
        return all(len(b) == 1 for b in branches) and len(set().union(*branches)) == 4

    seeds = range(3)
    assert all(separated(branch_skills(2, seed)) for seed in seeds)
    # without the splits InfoNCE often leaves codes dead, and a fork's branches share one
    assert sum(separated(branch_skills(0, seed)) for seed in seeds) < len(seeds)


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
        owner = agent.episode_skills(index)
        assert set(owner) == set(live)
        return owner

    # unmerged, the fans are cut in two along their spread (by InfoNCE itself here)
    assert len(set(owners(skill_splits=0, skill_gap=0.0))) == 4
    for splits in (0, 2):
        owner = owners(skill_splits=splits)
        assert len(set(owner)) == 2 and [len(set(owner[np.array(labels) == lab])) for lab in (0, 1)] == [1, 1]


def test_gap_ratio_tells_a_cut_fan_from_two_branches():
    from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio

    r = np.linspace(0, 0.8, 20)[:, None]
    line = lambda deg: r * [np.cos(np.radians(deg)), np.sin(np.radians(deg))]  # noqa: E731
    fan = episode_distances([line(a) for a in np.linspace(-3, 3, 12)])
    assert gap_ratio(fan, np.arange(6), np.arange(6, 12)) < 2.0
    branches = episode_distances([line(a) for a in np.r_[np.linspace(27, 33, 6), np.linspace(-33, -27, 6)]])
    assert gap_ratio(branches, np.arange(6), np.arange(6, 12)) > 7.0
    assert gap_ratio(fan, np.arange(1), np.arange(1, 2)) is None  # no spacing to measure against


def test_lookahead_picks_the_command_with_the_highest_modelled_reward():
    from vgsd_ros.learning.lookahead import candidate_commands

    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(lookahead="reward", reward_horizon=3), 2, 2)
    commands = candidate_commands(2, 5)
    assert commands.shape == (25, 2) and torch.equal(agent.commands, commands)
    x, past = torch.randn(6, 2), torch.randn(6, 2)
    skill = torch.arange(6) % 4
    chosen = agent.planner.lookahead(x, past, skill, None)
    for i in range(6):  # the same choice, one row and one command at a time
        with torch.no_grad():
            nxt = agent.dynamics(x[i].expand(25, 2), commands)
            r = agent.compute_intr_reward(past[i].expand(25, 2), skill[i].expand(25), nxt, nxt)
        torch.testing.assert_close(chosen[i], commands[r.argmax()])
    assert candidate_commands(9, 5).shape == (256, 9)  # too many for a grid: samples


def test_act_by_lookahead_plans_from_the_last_k_states():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_horizon=3, plan_horizon=1, act_by="lookahead"), 2, 2)
    assert agent.act_history == 3
    obs = np.cumsum(np.random.default_rng(0).normal(scale=0.3, size=(6, 2)), 0)
    n = lambda a: agent.normalizer(torch.as_tensor(a, dtype=torch.float32)[None])  # noqa: E731
    for recent, past in ((obs, obs[-3]), (obs[:2], obs[0])):  # fewer than k: the episode's first state
        for z in range(4):
            expected = agent.planner.lookahead(n(recent[-1]), n(past), torch.tensor([z]), n(recent[-3:] if len(recent) >= 3 else np.concatenate([recent[:1], recent])).reshape(1, -1))[0]
            np.testing.assert_allclose(agent.act(recent, z), expected.numpy(), atol=1e-6)
    agent.ddpg.stddev = 0.5
    explored = np.stack([agent.act(obs, 1, explore=True) for _ in range(20)])
    assert np.abs(explored).max() <= 1.0 and len(np.unique(explored.round(6), axis=0)) > 1
    actor = VGSDAgent(small_cfg(reward_horizon=3, act_by="actor", actor_history=False, teacher_every=0, plan_labels=0), 2, 2)
    assert actor.act_history == 1
    taught = VGSDAgent(small_cfg(reward_horizon=3, act_by="actor", actor_history=False), 2, 2)
    assert taught.act_history == 3  # its teacher plans from the last k states
    np.testing.assert_allclose(actor.act(obs, 2), actor.ddpg.actor(actor.policy_input(obs[-1]), torch.tensor([2]))[0].detach().numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="act_by lookahead needs lookahead"):
        VGSDConfig(lookahead="none", act_by="lookahead")


def test_plan_is_the_best_two_segment_sequence_over_the_horizon():
    from vgsd_ros.learning.lookahead import imagine

    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_horizon=4, lookahead_levels=3, act_by="lookahead", plan_first_candidates=9), 2, 2)
    assert agent.planner.steps == 4 and agent.planner.switch_steps == [1, 2]
    commands = agent.commands
    # every sequence, written out: each command held, or switched to another at step 1 or 2
    seqs = [torch.stack([a] * 4) for a in commands]
    seqs += [torch.stack([a] * s + [b] * (4 - s)) for s in (1, 2) for a in commands for b in commands]
    seqs = torch.stack(seqs)
    obs = np.cumsum(np.random.default_rng(1).normal(scale=0.3, size=(7, 2)), 0)
    for recent in (obs, obs[:2]):  # fewer than k: padded with the episode's first state
        window = agent.recent_window(recent, agent.act_history)
        for z in range(4):
            with torch.no_grad():
                states = imagine(agent.dynamics, window[-1], seqs)
                reward = sum(agent.compute_intr_reward(window[i].expand(len(seqs), 2), torch.full((len(seqs),), z), states[:, i], states[:, i])
                             for i in range(4))
            np.testing.assert_allclose(agent.act(recent, z), seqs[reward.argmax(), 0].numpy(), atol=1e-6)
    # exploring, the command is the one-step lookahead's plus noise
    agent.ddpg.stddev = 1e-6
    np.testing.assert_allclose(agent.act(obs, 1, explore=True), agent.planner.plan(agent.recent_window(obs, 4), torch.tensor([1]), one_step=True).numpy(), atol=1e-4)
    # a batch of windows plans each row as it would alone (the actor's labels in training)
    windows = torch.stack([agent.recent_window(obs[:n], 4) for n in (2, 5, 7)])
    skills = torch.tensor([0, 3, 1])
    batch = agent.planner.plan_batch(windows, skills)
    for w, z, a in zip(windows, skills, batch):
        torch.testing.assert_close(a, agent.planner.plan(w, z))
    # with fewer first candidates, each switch starts from the best commands held so far
    pruned = VGSDAgent(small_cfg(reward_horizon=4, lookahead_levels=3, act_by="lookahead", plan_first_candidates=2), 2, 2)
    pruned.load_state_dict(agent.state_dict())
    window = agent.recent_window(obs, 4)
    for z in range(4):
        with torch.no_grad():
            states = imagine(agent.dynamics, window[-1], seqs)
            reward = torch.stack([agent.compute_intr_reward(window[i].expand(len(seqs), 2), torch.full((len(seqs),), z), states[:, i], states[:, i])
                                  for i in range(4)], 1)
        allowed = torch.zeros(len(seqs), dtype=torch.bool)
        allowed[:9] = True  # every command held
        for j, s in enumerate((1, 2)):
            top = reward[:9, :s].sum(1).topk(2).indices
            for f in top:
                allowed[9 + 81 * j + 9 * f: 9 + 81 * j + 9 * f + 9] = True
        best = torch.where(allowed, reward.sum(1), -torch.inf).argmax()
        np.testing.assert_allclose(pruned.act(obs, z), seqs[best, 0].numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="plan_horizon must be in 0..reward_horizon"):
        small_cfg(reward_horizon=4, plan_horizon=5)


def test_dynamics_model_learns_pointmass_steps():
    from vgsd_ros.envs import make_env
    from vgsd_ros.learning.lookahead import DynamicsModel, candidate_commands

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    env = make_env("pointmass")
    x, a, nxt = [], [], []
    for _ in range(4000):
        env.set_position(rng.uniform(-0.9, 0.9, 2))
        x.append(env.joint_positions())
        a.append(rng.uniform(-1, 1, 2))
        nxt.append(env.step(a[-1]))
    x, a, nxt = (torch.as_tensor(np.stack(v), dtype=torch.float32) for v in (x, a, nxt))
    model = DynamicsModel(2, 2, 64)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(3000):
        i = torch.randint(len(x), (256,))
        loss = model.loss(x[i], a[i], nxt[i])
        opt.zero_grad()
        loss.backward()
        opt.step()
    commands = candidate_commands(2, 5)  # PointMass's own levels
    errors = []
    for start in ([0.3, -0.2], [-0.6, 0.5], [0.0, 0.0]):
        expected = []
        for c in commands.numpy():
            env.set_position(np.array(start))
            expected.append(env.step(c))
        with torch.no_grad():
            predicted = model(torch.tensor(start, dtype=torch.float32).expand(25, 2), commands).numpy()
        errors.append(np.abs(predicted - np.stack(expected)))
    errors = np.stack(errors)
    # a level is 0.0125 m a step: the commands' outcomes stay apart, though the snapping's
    # staircase in the command is smoothed
    assert errors.mean() < 0.003 and errors.max() < 0.0125


def test_actor_regresses_onto_lookahead_targets_and_config_checks():
    from vgsd_ros.learning.ddpg import DDPG

    torch.manual_seed(0)
    ddpg = DDPG(2, 4, 2, 32, 1e-3, 1e-3, 0.9, 1, 0.01, 0.2, 0.3)
    obs, skill = torch.randn(64, 2), torch.arange(64) % 4
    target = torch.where(skill[:, None] < 2, 1.0, -1.0).repeat(1, 2)
    for _ in range(600):
        ddpg.update(obs, skill, torch.zeros(64, 2), torch.zeros(64, 1), obs, actor_target=(obs[:32], skill[:32], target[:32]))
    with torch.no_grad():
        torch.testing.assert_close(ddpg.actor(obs[:32], skill[:32]), 0.9 * target[:32], atol=0.05, rtol=0)
    with pytest.raises(ValueError, match="lookahead 'reward' needs reward_timing causal"):
        VGSDConfig(lookahead="reward", reward_timing="forward")
    with pytest.raises(ValueError, match="finetune_critic_warmup must be >= 0"):
        VGSDConfig(finetune_critic_warmup=-1)


def test_ddpg_critic_only_steps_leave_the_actor():
    """Phase 3's warm-up: with ``learn_actor`` off an update trains the critic alone."""
    from vgsd_ros.learning.ddpg import DDPG

    torch.manual_seed(0)
    ddpg = DDPG(2, 4, 2, 32, 1e-3, 1e-3, 0.9, 1, 0.01, 0.2, 0.3)
    actor = {k: v.clone() for k, v in ddpg.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in ddpg.critic.state_dict().items()}
    obs, skill = torch.randn(64, 2), torch.arange(64) % 4
    ddpg.learn_actor = False
    metrics = ddpg.update(obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs)
    assert "actor_loss" not in metrics
    for k, v in ddpg.actor.state_dict().items():
        torch.testing.assert_close(v, actor[k])
    assert any(not torch.equal(v, critic[k]) for k, v in ddpg.critic.state_dict().items())
    ddpg.learn_actor = True
    assert "actor_loss" in ddpg.update(obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs)
    assert any(not torch.equal(v, actor[k]) for k, v in ddpg.actor.state_dict().items())


def test_a_save_removes_the_temp_files_of_killed_saves(tmp_path):
    agent, _ = agent_on_a_line_prior(small_cfg())
    for name in ("model.pt", "run.json", "config.yaml"):
        (tmp_path / f".{name}abc123.tmp").write_bytes(b"half a file")
    (tmp_path / "notes.tmp").write_text("the user's")
    save_checkpoint(tmp_path, agent, {"env_steps": 7})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.yaml", "model.pt", "notes.tmp", "run.json"]
    assert load_checkpoint(tmp_path)[1]["env_steps"] == 7

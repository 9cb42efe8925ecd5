"""The Table 1 baselines on VGSD's DDPG core, and phase 3 (finetuning)."""

import math

import numpy as np
import pytest
import torch

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs import make_env
from vgsd_ros.learning.baselines import BASELINES, DIAYN, DISCERN, GCRL, GAIfo, ScratchDDPG, make_baseline
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.finetune import ReachTask, finetune, parse_task, steps_to
from vgsd_ros.learning.learner import Batch
from vgsd_ros.learning.train import train_skills


def small_cfg(**kw):
    return VGSDConfig(num_skills=4, hidden=32, batch_size=32, seed_frames=100, **kw)


def line_prior(n=8, T=20):
    """Straight lines from the origin in n directions (PointMass-sized)."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return EpisodeIndex(
        [np.outer(np.linspace(0, 0.8, T + 1), [np.cos(a), np.sin(a)]).astype(np.float32) for a in angles]
    )


def replay_of(prior: EpisodeIndex, T=20):
    r = EpisodeReplay(10_000, T, 2, 2)
    for i, start in enumerate(prior.starts):
        r.add_episode(prior.frames[start : start + T + 1], np.zeros((T, 2)), i % 4)
    return r


def states(obs_seq: torch.Tensor) -> Batch:
    """A batch of normalised state sequences alone (B × n+1 × D), for a reward that reads nothing else."""
    return Batch({}, None, obs_seq, obs_seq)


def test_gcrl_relabels_with_futures_of_the_same_episode_and_rewards_reaching():
    torch.manual_seed(0)
    prior = line_prior()
    gcrl = GCRL(small_cfg(), prior, 2)
    r = replay_of(prior)
    rng = np.random.default_rng(0)
    batch = gcrl.sample(r, 256, rng)
    b = batch.rows
    goals = gcrl.batch_condition(batch, rng).numpy()
    # a HER goal is a state of the transition's own episode, after x_{t+1}
    in_episode = [np.isclose(r.obs[e, t + 1 :], g).all(1).any() for e, t, g in zip(b["episode"], b["t"], goals)]
    assert 0.3 < np.mean(in_episode) < 0.8  # her_future = 0.5 (plus prior goals that happen to lie there)
    reward = gcrl.rewards(batch, batch.raw_seq[:, 3])  # the goal is x_{t+3}, 4 cm a step apart
    assert reward.shape == (256, 3)
    assert torch.all(reward[:, 2] == 0) and torch.all(reward[:, 0] == -1)
    assert len(gcrl.eval_skills()) == 4
    ends = prior.starts + prior.lengths - 1
    assert all(z in ends for z in gcrl.eval_skills())  # eval goals: final states of prior episodes


def test_diayn_reward_is_log_q_plus_log_k_and_grows_with_training():
    torch.manual_seed(0)
    prior = line_prior()
    diayn = DIAYN(small_cfg(), prior, 2)
    assert torch.all(diayn.normalizer.std == 1)  # DIAYN never reads the prior's states
    r = replay_of(prior)
    batch = diayn.sample(r, 64, np.random.default_rng(0))
    raw = batch.raw_seq
    skill = torch.as_tensor(batch.rows["skill"])
    with torch.no_grad():
        before = diayn.rewards(batch, skill)
        logq = (
            torch.log_softmax(diayn.disc(raw[:, 1:]), -1).gather(-1, skill[:, None, None].expand(-1, 3, 1)).squeeze(-1)
        )
    torch.testing.assert_close(before, logq + math.log(4))
    rng = np.random.default_rng(1)
    for _ in range(150):
        diayn.learn_aux(r, prior, rng)
    with torch.no_grad():
        after = diayn.rewards(batch, skill)
    assert after.mean() > before.mean() + 0.3


def test_gaifo_discriminator_tells_prior_from_agent_transitions():
    torch.manual_seed(0)
    prior = line_prior()
    gaifo = GAIfo(small_cfg(), prior, 2)
    r = EpisodeReplay(10_000, 20, 2, 2)
    rng = np.random.default_rng(0)
    for _ in range(8):  # the agent jitters about the origin
        r.add_episode(rng.normal(scale=0.02, size=(21, 2)).astype(np.float32), np.zeros((20, 2)), 0)
    for _ in range(80):
        m = gaifo.learn_aux(r, prior, rng)
    assert m["disc_prior_acc"] > 0.7 and m["disc_agent_acc"] > 0.7  # the prior's starts overlap the agent's jitter
    seq = lambda a: gaifo.normalizer(torch.as_tensor(a[None]))  # noqa: E731
    with torch.no_grad():
        on_prior = gaifo.rewards(states(seq(prior.frames[:4])), None).mean()
        off_prior = gaifo.rewards(states(seq(r.obs[0, :4])), None).mean()
    assert on_prior > off_prior


def test_discern_embedding_learns_which_goal_an_episode_reached():
    torch.manual_seed(0)
    prior = line_prior()
    discern = DISCERN(small_cfg(), prior, 2)
    r = EpisodeReplay(10_000, 20, 2, 2)
    ends = prior.starts + prior.lengths - 1
    for i in range(8):  # each episode reaches its goal, a prior end state
        r.add_episode(prior.frames[prior.starts[i] : ends[i] + 1], np.zeros((20, 2)), int(ends[i]))
    rng = np.random.default_rng(0)
    losses = [discern.learn_aux(r, prior, rng)["embed_loss"] for _ in range(40)]
    assert losses[-1] < 0.5 * losses[0]
    goal = discern.goals[[int(ends[0])]]
    with torch.no_grad():
        reward = discern.rewards(states(discern.normalizer(torch.as_tensor(r.obs[:2, -2:]))), goal.expand(2, -1))
    assert reward[0].min() > reward[1].max()  # its own end is closer to goal 0 than episode 1's


@pytest.mark.parametrize("method", sorted(BASELINES))
def test_every_baseline_trains_and_gives_k_skills(method):
    torch.manual_seed(0)
    prior = line_prior()
    env = make_env("pointmass")
    learner = make_baseline(method, small_cfg(), prior, 2)
    train_skills(learner, env, prior, 200)
    skills = learner.eval_skills()
    assert len(skills) == 4
    for z in skills:
        a = learner.act(np.zeros(2), z, explore=True)
        assert a.shape == (2,) and np.all(np.abs(a) <= 1)
    with pytest.raises(ValueError, match="method: expected one of"):
        make_baseline("bc", small_cfg(), prior, 2)


def test_reach_task_parsing_and_reward():
    task = parse_task("reach:0, 0.8")
    assert task == ReachTask((0.0, 0.8)) and task.name == "reach:0,0.8"
    assert parse_task("reach:0.5,-0.2,r=0.2").radius == 0.2
    for bad in ("reach:", "go:1,2", "reach:1,2,r=-1", "reach:a,b"):
        with pytest.raises(ValueError, match="task"):
            parse_task(bad)
    r = task.reward(torch.tensor([[[0.0, 0.75], [0.0, 0.5]]]))
    assert r.tolist() == [[1.0, 0.0]]
    assert task.success(np.array([[0, 0], [0.05, 0.79]])) and not task.success(np.array([[0, 0.8], [0, 0]]))
    assert steps_to([(0, 0.0), (500, 0.5), (1000, 0.9), (1500, 1.0)], 0.8) == 1000
    assert steps_to([(0, 0.0)], 0.8) is None


def test_a_task_with_regions_to_avoid_asks_for_a_path():
    task = parse_task("reach:0,0.8; avoid:0,0.4,r=0.2")
    assert task.name == "reach:0,0.8;avoid:0,0.4,r=0.2" and parse_task(task.name) == task
    # a step inside the disc to avoid costs 1; inside the target earns 1
    assert task.reward(torch.tensor([[[0.0, 0.45], [0.0, 0.8], [0.5, 0.5]]])).tolist() == [[-1.0, 1.0, 0.0]]
    straight = np.stack([np.zeros(9), np.linspace(0, 0.8, 9)], 1)  # through the disc
    around = np.array([[0, 0], [0.3, 0.2], [0.3, 0.6], [0, 0.8]])
    assert not task.success(straight) and task.success(around)
    for bad in (
        "reach:0,0.8;avoid:0,0.4",
        "reach:0,0.8;avoid:0,0.4,r=0",
        "reach:0,0.8;avoid:1,r=0.1",
        "reach:0,0.8;stay:1,1",
    ):
        with pytest.raises(ValueError, match="task"):
            parse_task(bad)


def test_best_skill_is_the_one_earning_the_task_reward_else_ending_nearest():
    from vgsd_ros.learning.finetune import best_skill

    class Straight:
        """Skill z runs at full speed along its own direction; no noise to explore with."""

        cfg = small_cfg()
        act_history = 1
        directions = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])

        def eval_skills(self):
            return [0, 1, 2, 3]

        def act(self, obs, skill, explore=False):
            return self.directions[skill]

    env = make_env("pointmass")
    assert best_skill(Straight(), env, parse_task("reach:0,0.95,r=0.1")) == 1  # north ends at the wall by the target
    assert best_skill(Straight(), env, parse_task("reach:-0.3,-0.2,r=0.05")) == 2  # none reaches it: west ends nearest
    # north crosses a disc to avoid on its way: its return is below zero, but it ends by the target
    assert best_skill(Straight(), env, parse_task("reach:0,0.98,r=0.05;avoid:0,0.4,r=0.3")) == 1


def test_a_kept_actor_waits_for_the_fresh_critic_warmup_after_the_seed_phase():
    torch.manual_seed(0)
    learner = make_baseline("diayn", small_cfg(finetune_keep="actor", finetune_critic_warmup=100), line_prior(), 2)
    actor = {k: v.clone() for k, v in learner.actor.state_dict().items()}
    finetune(
        learner,
        make_env("pointmass"),
        parse_task("reach:0.3,0"),
        200,
        pretrained=True,
        eval_every=200,
        eval_episodes=1,
        skill=1,
    )
    # seed phase 0..100, then the critic alone to 200: the actor has not moved
    assert all(torch.equal(learner.actor.state_dict()[k], v) for k, v in actor.items())
    finetune(
        learner,
        make_env("pointmass"),
        parse_task("reach:0.3,0"),
        300,
        pretrained=True,
        eval_every=300,
        eval_episodes=1,
        skill=1,
    )
    assert any(not torch.equal(learner.actor.state_dict()[k], v) for k, v in actor.items())


def test_a_path_that_ends_in_the_target_scores_above_one_that_passes_through_it():
    from vgsd_ros.learning.finetune import episode_score

    task = parse_task("reach:0.5,0")
    through = np.stack([np.linspace(0, 1, 21), np.zeros(21)], 1)  # 4 steps inside, ends outside
    late = np.stack([np.r_[np.zeros(19), 0.45, 0.5], np.zeros(21)], 1)  # 2 steps inside, ends there
    assert episode_score(task, [through])[1] > episode_score(task, [late])[1]
    assert episode_score(task, [late]) > episode_score(task, [through])
    assert episode_score(task, [late, through])[0] == 0.5
    # nothing earned: the nearer end decides; a penalty earns nothing
    near, far = np.array([[0, 0], [0.3, 0]]), np.array([[0, 0], [-0.3, 0]])
    assert episode_score(task, [near]) > episode_score(task, [far])
    avoid = parse_task("reach:0.5,0;avoid:-0.3,0,r=0.1")
    assert episode_score(avoid, [far])[1] == 0.0


def test_skill_code_grid_mixes_two_skills_nearest_the_first_first():
    from vgsd_ros.learning.finetune import CODE_WEIGHTS, skill_code_grid

    codes = skill_code_grid(2, 0, 4)
    assert len(codes) == len(CODE_WEIGHTS) ** 2 - 2  # not nothing, nor the plain second skill
    assert all(c[1] == 0 and c[3] == 0 for c in codes)
    assert {(c[2].item(), c[0].item()) for c in codes}.isdisjoint({(0.0, 0.0), (0.0, 1.0)})
    near = [(c - torch.tensor([0.0, 0.0, 1.0, 0.0])).norm().item() for c in codes]
    assert near == sorted(near) and near[0] == 0 and near[1] == 0.25  # the first skill itself first


def test_code_search_acts_as_the_best_scoring_code_tried():
    """Each search episode acts by the next code, without noise; the skill then acts as whichever
    code scored best so far (the first, the plain skill, until another scores higher)."""
    from vgsd_ros.learning.finetune import CODE_WEIGHTS, CodeSearch, episode_score, rank_skills

    torch.manual_seed(0)
    learner = make_baseline("diayn", small_cfg(), line_prior(), 2)
    env, task = make_env("pointmass"), parse_task("reach:0.1,0.1,r=0.3")
    ranked = rank_skills(learner, env, task)
    search = CodeSearch.over(learner.actor, ranked)
    first = ranked[0][0]
    columns = learner.actor.skill_columns()
    tried = []
    rng = np.random.default_rng(0)
    for _ in range(6):
        code = search.codes[0]
        obs, _ = search.episode(learner, env, task, rng)
        tried.append((episode_score(task, [obs]), code))
    best = max(tried, key=lambda t: t[0])[1]
    assert torch.equal(search.best, best) and len(search.codes) == len(CODE_WEIGHTS) ** 2 - 2 - 6
    assert torch.equal(tried[0][1], torch.nn.functional.one_hot(torch.tensor(first), len(best)).float())
    x = torch.randn(5, learner.actor.net[0].in_features - len(best))
    acts = learner.actor(x, torch.full((5,), first))
    learner.actor.set_skill_code(first, best, columns)  # what it should already be
    torch.testing.assert_close(acts, learner.actor(x, torch.full((5,), first)))
    assert search.found() == {z: round(float(w), 4) for z, w in enumerate(best) if w}


def test_code_search_refines_the_best_code_by_a_compass_search_once_the_grid_is_tried():
    from vgsd_ros.learning.ddpg import Actor
    from vgsd_ros.learning.finetune import REFINE_EPISODES, REFINE_STEP, CodeSearch

    actor = Actor(2, 4, 2, hidden=16)
    best = torch.tensor([0.5, 0.0, 0.75, 0.0])
    search = CodeSearch(actor, (0, 2), [], actor.skill_columns(), best)
    assert search.live  # the grid is empty: the best code's four neighbours are queued
    h = REFINE_STEP
    assert sorted(c.tolist() for c in search.codes) == sorted(
        [[0.5 + h, 0, 0.75, 0], [0.5 - h, 0, 0.75, 0], [0.5, 0, 0.75 + h, 0], [0.5, 0, 0.75 - h, 0]]
    )
    search.tried |= {tuple(c.tolist()) for c in search.codes}
    search.codes.clear()  # none scored higher: the next round halves the step
    assert search.live and search.step == h / 2
    assert sorted(c.tolist() for c in search.codes)[0] == [0.5 - h / 2, 0, 0.75, 0]
    search.solved = True  # a code that succeeds ends the search
    assert not search.live
    spent = CodeSearch(actor, (0, 2), [], actor.skill_columns(), best, refine_left=0)
    assert not spent.live and REFINE_EPISODES > 0


def test_finetune_seed_search_tries_codes_in_the_seed_phase_then_finetunes_the_best():
    from vgsd_ros.learning.finetune import SELECTION_TRIALS

    torch.manual_seed(0)
    learner = make_baseline("diayn", small_cfg(finetune_keep="actor", finetune_seed="search"), line_prior(), 2)
    learner.cfg = learner.cfg.updated({"seed_frames": 400})
    env = make_env("pointmass")
    out = finetune(learner, env, parse_task("reach:0.3,0.3"), 500, pretrained=True, eval_every=500, eval_episodes=1)
    assert out["code"] and set(out["code"]) <= set(learner.eval_skills()) and out["skill"] in out["code"]
    # the choice's rollouts
    assert out["selection_steps"] == len(learner.eval_skills()) * SELECTION_TRIALS * env.episode_length
    # a skill given (GCRL's goal, or --skill) is finetuned as it is: nothing to mix
    given = finetune(
        make_baseline("diayn", small_cfg(finetune_keep="actor", finetune_seed="search"), line_prior(), 2),
        make_env("pointmass"),
        parse_task("reach:0.3,0.3"),
        100,
        pretrained=True,
        eval_every=100,
        eval_episodes=1,
        skill=1,
    )
    assert given["code"] is None and given["skill"] == 1 and given["selection_steps"] == 0


def test_finetune_keep_actor_starts_from_the_actor_with_a_fresh_critic_and_scratch_schedule():
    torch.manual_seed(0)
    prior = line_prior()
    learner = make_baseline(
        "diayn", small_cfg(finetune_keep="actor", finetune_actor_lr=1e-5, finetune_critic_warmup=0), prior, 2
    )
    actor = {k: v.clone() for k, v in learner.actor.state_dict().items()}
    critic = learner.ddpg.critic
    out = finetune(
        learner, make_env("pointmass"), parse_task("reach:0.3,0"), 150, pretrained=True, eval_every=150, eval_episodes=1
    )
    assert out["curve"][0][0] == 0 and learner.ddpg.stddev == learner.cfg.stddev  # phase 2's starting noise
    assert learner.ddpg.critic is not critic and learner.ddpg.critic_target is not critic  # re-initialised
    assert all(p.requires_grad for p in learner.ddpg.critic.parameters())
    moved = learner.actor.state_dict()
    assert any(not torch.equal(moved[k], v) for k, v in actor.items())  # the kept actor learnt after the seed phase
    assert [g["lr"] for g in learner.ddpg.actor_opt.param_groups] == [1e-5]  # finetune_actor_lr


@pytest.mark.parametrize("seed_phase", ["random", "skills", "skill_paths", "springboard"])
def test_finetune_seed_skills_explores_by_the_other_skills_in_every_other_seed_episode(seed_phase):
    torch.manual_seed(0)
    learner = make_baseline("diayn", small_cfg(finetune_keep="actor", finetune_seed=seed_phase), line_prior(), 2)
    learner.cfg = learner.cfg.updated({"seed_frames": 400})
    asked, act = [], learner.act
    learner.act = lambda obs, skill, explore=False: asked.append((skill, explore)) or act(obs, skill, explore)
    out = finetune(
        learner,
        make_env("pointmass"),
        parse_task("reach:0.3,0"),
        500,
        pretrained=True,
        eval_every=500,
        eval_episodes=1,
        skill=2,
    )
    explored = [z for z, explore in asked if explore]  # the finetuning episodes (evaluation acts without noise)
    # 8 seed episodes of 50 steps, then 2 by the finetuned skill
    if seed_phase == "random":
        assert explored == [2] * 100  # held random commands throughout the seed phase
    elif seed_phase == "springboard":  # the finetuned skill for a random start of 4 episodes, then held random commands
        assert set(explored) == {2} and 100 < len(explored) < 100 + 4 * 50
    else:
        seed_skills = explored[:-100]
        assert len(seed_skills) == 4 * 50 and set(seed_skills) - {2} and explored[-100:] == [2] * 100
        episodes = np.reshape(seed_skills, (4, 50))
        switches = (np.diff(episodes, axis=1) != 0).any(axis=1)
        if seed_phase == "skills":  # one skill an episode
            assert not switches.any()
        else:  # a path of skills, each held a while (SEED_HOLD_MAX 50: about two an episode)
            assert switches.any()
    assert out["skill"] == 2


def test_gcrl_given_a_goal_commands_it():
    prior = line_prior()
    gcrl = GCRL(small_cfg(), prior, 2)
    z = gcrl.add_goal(np.array([0.4, 0.6]))
    assert z == len(prior.frames) and gcrl.meta_condition(torch.tensor([z])).tolist() == [
        [0.4000000059604645, 0.6000000238418579]
    ]
    assert gcrl.act(np.zeros(2), z).shape == (2,)
    with pytest.raises(ValueError, match="goal: expected 2 values"):
        gcrl.add_goal(np.zeros(3))


def test_finetune_learns_a_reach_task_from_scratch():
    torch.manual_seed(0)
    env = make_env("pointmass")
    cfg = VGSDConfig(hidden=64, batch_size=64, seed_frames=500)
    learner = ScratchDDPG(cfg, 2, 2)
    out = finetune(
        learner, env, parse_task("reach:0.3,0,r=0.15"), 3000, pretrained=False, eval_every=1000, eval_episodes=4
    )
    steps, rates = zip(*out["curve"])
    assert steps == (0, 1000, 2000, 3000) and out["skill"] == 0
    assert rates[-1] >= 0.75  # a reach 0.3 m away, dense enough for plain DDPG in 3000 steps

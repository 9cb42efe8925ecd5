"""The VGSD agent: skills and value model from prior data, a skill-conditioned DDPG policy,
and the intrinsic reward that ties them together (URLB's "meta" interface)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.pairs import EpisodeIndex, sample_episode_pairs, sample_future_pairs
from vgsd_ros.data.replay import CommandLabels, EpisodeReplay
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.ddpg import DDPG, TaskReward, relabel_skills
from vgsd_ros.learning.lookahead import DynamicsModel, Planner, candidate_commands
from vgsd_ros.learning.losses import negatives_only_loss, skill_infonce_loss, value_infonce_loss
from vgsd_ros.learning.nets import adam, one_hot
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.reward_cache import FrozenRewardCache
from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio
from vgsd_ros.learning.skill_model import SkillModel
from vgsd_ros.learning.value_model import ValueModel


def _same(ids: torch.Tensor) -> torch.Tensor:
    return ids[:, None] == ids[None, :]


class VGSDAgent(nn.Module):
    """``obs_dim``: the policy's observation; its first ``reward_dim`` values (all by default)
    are what the prior shows and the skill and value models read, the rest the robot's own
    joints, which a video prior cannot show (learning/camera_env.py)."""

    def __init__(self, cfg: VGSDConfig, obs_dim: int, action_dim: int, reward_dim: int | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.obs_dim, self.action_dim, self.num_skills = obs_dim, action_dim, cfg.num_skills
        self.reward_dim = obs_dim if reward_dim is None else reward_dim
        if not 0 < self.reward_dim <= obs_dim:
            raise ValueError(f"reward_dim: expected 1..{obs_dim} (the observation's width), got {self.reward_dim}")
        self.normalizer = ObsNormalizer(obs_dim)
        self.register_buffer("noise_low", -3 * torch.ones(self.reward_dim))
        self.register_buffer("noise_high", 3 * torch.ones(self.reward_dim))
        self.register_buffer("live", torch.ones(cfg.num_skills, dtype=torch.bool))  # find_live_skills
        self.skills = SkillModel(self.reward_dim, cfg.num_skills, cfg.hidden)
        self.value = ValueModel(self.reward_dim, cfg.num_skills, cfg.hidden, cfg.repr_dim)
        self.ddpg = DDPG(
            obs_dim, cfg.num_skills, action_dim, cfg.policy_width, cfg.actor_lr, cfg.critic_lr,
            cfg.gamma, cfg.nstep, cfg.critic_tau, cfg.stddev, cfg.stddev_clip, cfg.action_l2, cfg.skill_heads,
            obs_dim * self.critic_history, obs_dim * self.policy_history,
        )
        self.skill_opt = adam(self.skills.parameters(), cfg.skill_lr)
        self.value_opt = adam(self.value.parameters(), cfg.value_lr)
        with torch.random.fork_rng():  # leaves the global stream, so every other model's draws, as before
            torch.manual_seed(cfg.seed)
            self.dynamics = DynamicsModel(obs_dim, action_dim, cfg.dynamics_hidden)
        self.dynamics_opt = adam(self.dynamics.parameters(), cfg.dynamics_lr)
        self.register_buffer("commands", candidate_commands(action_dim, cfg.lookahead_levels, generator=torch.Generator().manual_seed(cfg.seed)), persistent=False)
        self.planner = Planner(self)
        self.plan_labels = CommandLabels(cfg.plan_label_capacity)
        self._labelled = 0  # replay episodes ever added that label_new_episodes has seen

    @property
    def critic_history(self) -> int:
        """How many recent states the critic sees: the causal reward for reaching x_{t+1} reads
        x_{t+1−k}, so with the last k states in its input the critic's target is Markov (the
        actor sees them too with ``actor_history``, ``policy_history``)."""
        return self.cfg.reward_horizon if self.cfg.critic_history and self.cfg.reward_timing == "causal" else 1

    @property
    def policy_history(self) -> int:
        """How many recent states the actor sees (``actor_history``): the critic's window, or x_t alone."""
        return self.critic_history if self.cfg.actor_history else 1

    @property
    def act_history(self) -> int:
        """How many recent states ``act`` (and ``teach``) reads: the actor's, or where the planner
        acts the last k, whose oldest the causal reward of the next state reads."""
        plans = self.cfg.act_by == "lookahead" or self.labels_with_plan
        return max(self.policy_history, self.cfg.reward_horizon if plans else 1)

    def recent_window(self, obs: np.ndarray, h: int) -> torch.Tensor:
        """The last ``h`` of raw ``obs`` (one observation, D, or the recent ones, oldest first,
        n × D), normalised, h × D; the oldest is repeated where there are fewer (as training
        clips windows at an episode's start)."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        window = obs[-h:] if len(obs) >= h else np.concatenate([np.repeat(obs[:1], h - len(obs), 0), obs])
        return self.normalizer(torch.as_tensor(window))

    @torch.no_grad()
    def check_observation(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` if the model can read it: finite, and finite once standardised (a reading of
        1e308 is finite but not after normalisation); else a ValueError naming the values."""
        z = self.normalizer(torch.as_tensor(np.asarray(obs, dtype=np.float64), dtype=torch.float32))
        if not torch.isfinite(z).all() or z.abs().max() > 1e6:
            raise ValueError(f"observation: expected finite joint positions near the prior's range, got {np.asarray(obs).tolist()}")
        return obs

    def policy_input(self, obs: np.ndarray) -> torch.Tensor:
        """The actor's normalised input (1 × policy_history·D) from raw ``obs`` (``recent_window``)."""
        return self.recent_window(obs, self.policy_history).reshape(1, -1)

    # ----- the skill ("meta") interface -----
    @property
    def live_skills(self) -> list[int]:
        """The skills this agent trains and offers: those the prior expresses (all K when
        ``live_skills`` is off)."""
        return torch.nonzero(self.live).flatten().tolist()

    def init_meta(self, rng: np.random.Generator) -> int:
        """A skill for a new episode, uniform over the live skills."""
        return int(rng.choice(self.live_skills))

    def check_skill(self, skill: int) -> int:
        """``skill`` if this agent offers it, else a ValueError that says which it offers."""
        if not 0 <= skill < self.num_skills:
            raise ValueError(f"skill: expected an integer in [0, {self.num_skills - 1}], got {skill}")
        if not self.live[skill]:
            raise ValueError(f"skill: {skill} is not one the model found in its prior; expected one of {self.live_skills}")
        return skill

    @torch.no_grad()
    def act(self, obs: np.ndarray, skill: int, explore: bool = False) -> np.ndarray:
        """A command for the latest observation; ``obs`` may also hold the recent ones, oldest
        first (``act_history`` of them are read). By ``act_by``: the DDPG actor's (one forward
        pass; ``explore`` adds its exploration noise), or, opt-in, the planner's (``Planner.plan``;
        exploring, the one-step lookahead's command plus that noise)."""
        z = torch.tensor([skill])
        if self.cfg.act_by == "actor":
            return self.ddpg.act(self.policy_input(obs), z, explore)[0].numpy().astype(np.float64)
        window = self.recent_window(obs, self.act_history)
        if explore:
            # the horizon's plan costs about 40 times as much a step, and exploring, the
            # dynamics model needs coverage, not the skill's best path
            return self.ddpg.explore(self.planner.plan(window, z, one_step=True)).numpy().astype(np.float64)
        return self.planner.plan(window, z).numpy().astype(np.float64)

    def teaches(self, episode: int) -> bool:
        """Whether phase-2 episode ``episode`` (counted from the end of the seed phase) is acted
        by the planner (``teach``): every ``teacher_every``-th, while the actor learns from it."""
        return self.labels_with_plan and self.cfg.teacher_every > 0 and episode % self.cfg.teacher_every == 0

    @torch.no_grad()
    def teach(self, obs: np.ndarray, skill: int, explore: bool = True) -> np.ndarray:
        """The planner's command for the latest of ``obs`` (the recent ones, oldest first), kept
        as the actor's label for that state, plus the exploration noise (DART: the teacher's
        paths widened by the noise, each state with the teacher's noise-free command)."""
        window = self.recent_window(obs, self.cfg.reward_horizon)
        z = torch.tensor([skill])
        command = self.planner.plan(window, z)
        self.plan_labels.add(window[None, -self.policy_history:].flatten(1).numpy(), z.numpy(), command[None].numpy())
        return (self.ddpg.explore(command) if explore else command).numpy().astype(np.float64)

    @torch.no_grad()
    def live_skill_of(self, x: torch.Tensor) -> torch.Tensor:
        """The live skill q_enc finds most likely in each normalised state: a code no prior
        episode expresses has no behaviour, so it is never the answer."""
        return self.skills.encode(x).masked_fill(~self.live, -1.0).argmax(dim=-1)

    @torch.no_grad()
    def skill_estimate(self, obs: np.ndarray) -> int:
        """The live skill q_enc reads in ``obs``."""
        return int(self.live_skill_of(self.normalizer(torch.as_tensor(obs, dtype=torch.float32)[None]))[0])

    def compute_intr_reward(
        self, x: torch.Tensor, skill: torch.Tensor, x_future: torch.Tensor, x_next: torch.Tensor
    ) -> torch.Tensor:
        """r = w_v·phi(x_t, z)ᵀpsi(x_{t+k}) + sign·w_m·||z − q_enc(x_{t+1})||² on normalised inputs.

        The matching term is read on the state the action led to, so it credits that action.
        """
        return self.reward_of_terms(self.value.phi(x, skill), skill, self.value.psi(x_future), self.skills.encode(x_next))

    def reward_of_terms(self, phi: torch.Tensor, skill: torch.Tensor, psi_future: torch.Tensor, q_next: torch.Tensor) -> torch.Tensor:
        """``compute_intr_reward`` from its per-state terms: phi(x, z), psi(x_future) and q_enc(x_next)."""
        cfg = self.cfg
        match = (one_hot(skill, self.num_skills) - q_next).pow(2).sum(-1)
        return cfg.value_weight * ValueModel.similarity(phi, psi_future) + cfg.match_sign * cfg.match_weight * match

    @torch.no_grad()
    def state_reward_terms(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """phi(x, z) for every skill (N × K × R), psi(x) (N × R) and q_enc(x) (N × K) of raw states N × D."""
        x = self.normalizer(raw)
        N, K = len(x), self.num_skills
        phi = self.value.phi(x.repeat_interleave(K, 0), torch.arange(K).repeat(N)).reshape(N, K, -1)
        return phi, self.value.psi(x), self.skills.encode(x)

    def frozen_reward_cache(self, replay: EpisodeReplay) -> FrozenRewardCache | None:
        """``replay``'s per-state reward terms, brought up to date; None where the value model
        learns in phase 2 (``value_adaptation``), so the terms would go stale."""
        if self.cfg.value_adaptation:
            return None
        cache = getattr(self, "_reward_cache", None)
        if cache is None or cache.replay is not replay:
            cache = self._reward_cache = FrozenRewardCache(replay, self.num_skills, self.cfg.repr_dim)
        cache.sync(self.state_reward_terms)
        return cache

    def _phase1_models_changed(self) -> None:
        """Drop the cached reward terms: the skill or value model has just changed."""
        self._reward_cache = None

    @torch.no_grad()
    def reward_for(self, obs: np.ndarray, skill: int, obs_future: np.ndarray, obs_next: np.ndarray) -> float:
        """The intrinsic reward for one transition, on raw observations (the reward node's call)."""
        t = lambda a: self.normalizer(torch.as_tensor(np.asarray(a), dtype=torch.float32)[None])  # noqa: E731
        return float(self.compute_intr_reward(t(obs), torch.tensor([skill]), t(obs_future), t(obs_next))[0])

    @torch.no_grad()
    def episode_rewards(self, obs: np.ndarray, skill: int) -> np.ndarray:
        """The reward of each step of one episode (``obs``: T+1 raw observations), read as in
        training (``reward_timing``), with the k-step partner clipped at the episode's ends."""
        T, k = len(obs) - 1, self.cfg.reward_horizon
        x = self.normalizer(torch.as_tensor(np.asarray(obs), dtype=torch.float32))
        t = torch.arange(T)
        z = torch.full((T,), skill)
        if self.cfg.reward_timing == "causal":
            return self.compute_intr_reward(x[(t + 1 - k).clamp_min(0)], z, x[t + 1], x[t + 1]).numpy()
        return self.compute_intr_reward(x[t], z, x[(t + k).clamp_max(T)], x[t + 1]).numpy()

    # ----- phase 1 -----
    def fit_normalizer(self, index: EpisodeIndex) -> None:
        frames = index.frames.reshape(len(index.frames), -1)  # finite and within float32 (EpisodeIndex)
        self.normalizer.fit(frames, shared=self.cfg.obs_scaling == "shared")
        z = self.normalizer(torch.as_tensor(frames))
        low, high = z.min(0).values, z.max(0).values
        margin = self.cfg.noise_margin * (high - low)
        self.noise_low.copy_(low - margin)
        self.noise_high.copy_(high + margin)

    @torch.no_grad()
    def widen_noise_box(self, states: np.ndarray) -> None:
        """Widen the uniform negatives' box to cover raw ``states`` (the agent's, in phase 2).

        The value model has no data on states the prior never visits; left alone there, it
        extrapolated a mode's direction past the mode's end, and skills ran on into the walls.
        """
        z = self.normalizer(torch.as_tensor(states, dtype=torch.float32).reshape(-1, self.obs_dim))[:, :self.reward_dim]
        self.noise_low.copy_(torch.minimum(self.noise_low, z.min(0).values))
        self.noise_high.copy_(torch.maximum(self.noise_high, z.max(0).values))

    def noise_states(self, n: int) -> torch.Tensor:
        """Uniform states over the prior's box (normalised) widened by ``noise_margin``."""
        return self.noise_low + (self.noise_high - self.noise_low) * torch.rand(n, self.reward_dim)

    def _prior_batch(self, index: EpisodeIndex, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """Normalised x_t, x_{t+Δ} (Δ uniform in 1..horizon), episode ids, a past state, whether
        there is one, and the value's positive (x_{t+k} or x_{t+Δ}, by ``value_future``)."""
        step = self.cfg.reward_horizon if self.cfg.value_future == "reward_horizon" else None
        b = sample_future_pairs(index, self.cfg.pretrain_batch, self.cfg.horizon, rng, step)
        n = lambda a: self.normalizer(torch.as_tensor(a))  # noqa: E731
        return n(b.x), n(b.x_future), torch.as_tensor(b.episode), n(b.x_past), torch.as_tensor(b.has_past), n(b.x_step)

    def skill_step(self, index: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        if self.cfg.skill_pairs == "episode":
            # Any two frames of a trajectory: a skill is what the whole trajectory does. With
            # forward pairs only, q_enc was free to give a path's first and second half codes of
            # their own (docs/method.md), and a skill for the first half stops half way.
            a, b, episode = sample_episode_pairs(index, self.cfg.pretrain_batch, rng)
            x, xf, ep = self.normalizer(torch.as_tensor(a)), self.normalizer(torch.as_tensor(b)), torch.as_tensor(episode)
        else:
            x, xf, ep, *_ = self._prior_batch(index, rng)
        loss = skill_infonce_loss(self.skills.encode(x), self.skills.decode(xf), _same(ep))
        self._phase1_models_changed()
        self.skill_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.skill_opt.step()
        return {"skill_loss": loss.item()}

    @torch.no_grad()
    def find_live_skills(self, index: EpisodeIndex) -> list[int]:
        """Mark live the skills that some prior episode expresses (the skill most of its frames
        read); with ``live_skills`` off, all K. A code no episode expresses has no behaviour in
        the prior to learn, so it is neither trained nor offered."""
        if not self.cfg.live_skills:
            self.live.fill_(True)
            return self.live_skills
        live = torch.zeros_like(self.live)
        live[torch.as_tensor(self.episode_skills(index))] = True
        self.live.copy_(live)
        return self.live_skills

    def split_into_dead_skills(self, index: EpisodeIndex, seed: int) -> list[int]:
        """Copy the codes of the live skills, most-read first, into the dead ones
        (``SkillModel.split_skills``); returns the skills that were dead."""
        live = self.find_live_skills(index)
        dead = [k for k in range(self.num_skills) if k not in live]
        if not dead:
            return []
        counts = torch.bincount(self.skills.skill_of(self._prior_frames(index)), minlength=self.num_skills)
        sources = sorted(live, key=lambda k: -int(counts[k]))
        self.skills.split_skills([sources[i % len(sources)] for i in range(len(dead))], dead, torch.Generator().manual_seed(seed))
        self._phase1_models_changed()
        # fresh moments: the copies' rows had none, the sources' belong to the unsplit code
        self.skill_opt = adam(self.skills.parameters(), self.cfg.skill_lr)
        return dead

    def _prior_frames(self, index: EpisodeIndex) -> torch.Tensor:
        """Every prior frame, flat and normalised."""
        return self.normalizer(torch.as_tensor(index.frames.reshape(len(index.frames), -1)))

    @torch.no_grad()
    def episode_skills(self, index: EpisodeIndex) -> np.ndarray:
        """The skill each prior episode expresses: the code most of its frames read."""
        codes = self.skills.skill_of(self._prior_frames(index)).numpy()
        return np.array([np.bincount(codes[s:s + n], minlength=self.num_skills).argmax()
                         for s, n in zip(index.starts, index.lengths)])

    @torch.no_grad()
    def episode_skill_share(self, frames: np.ndarray) -> tuple[int, float]:
        """The live skill q_enc gives most of one episode's raw ``frames`` and the share of frames it gives it."""
        codes = self.live_skill_of(self.normalizer(torch.as_tensor(np.asarray(frames, dtype=np.float32)).reshape(len(frames), -1)))
        counts = torch.bincount(codes, minlength=self.num_skills)
        return int(counts.argmax()), float(counts.max()) / len(frames)

    def cached_episode_skills(self, index: EpisodeIndex) -> np.ndarray:
        """``episode_skills`` of ``index``, computed once: the value model learns with the skills frozen."""
        if getattr(self, "_episode_skills_of", (None,))[0] is not index:
            self._episode_skills_of = (index, self.episode_skills(index))
        return self._episode_skills_of[1]

    @torch.no_grad()
    def merge_inseparable_skills(self, index: EpisodeIndex) -> list[tuple[int, int, float]]:
        """Merge live skills that no gap parts: where the two skills' nearest episodes are not
        ``skill_gap`` times further apart than an episode is from its nearest neighbour
        in its own skill (``skill_gaps.gap_ratio``); returns each merge as (skill, into, ratio).
        The caller marks the live skills afterwards (``find_live_skills``).

        A split (``split_into_dead_skills``) also parts one behaviour along its spread (the
        PointMass priors' ±3° jitter), which leaves each half too few episodes to learn from;
        there neighbours across the cut are as close as neighbours on either side. Two
        behaviours, such as the branches of a fork, leave a gap between them.
        """
        # At most skill_gap_sample episodes of each skill are compared, so the cost stays flat
        # as the prior grows (all E² pairs of 10 000 episodes would take hours).
        owner = self.episode_skills(index)
        rng = np.random.default_rng(self.cfg.seed)
        cap = self.cfg.skill_gap_sample
        sample = np.sort(np.concatenate([rng.choice(g, min(len(g), cap), replace=False)
                                         for g in (np.flatnonzero(owner == z) for z in np.unique(owner))]))
        # raw frames: per-dimension standardising would blow up a dimension that varies only
        # within a behaviour (a fan of lines along one axis), and every spread with it
        dist = episode_distances([index.frames[index.starts[i]:index.starts[i] + index.lengths[i]] for i in sample])
        merges = []
        while True:
            groups = {int(z): np.flatnonzero(owner[sample] == z) for z in np.unique(owner[sample])}
            ratios = [(r, a, b) for a in groups for b in groups if a < b
                      and (r := gap_ratio(dist, groups[a], groups[b])) is not None]
            if not ratios or min(ratios)[0] >= self.cfg.skill_gap:
                break
            ratio, a, b = min(ratios)
            small, big = sorted((a, b), key=lambda z: len(groups[z]))
            self.skills.merge_skills([small], big)
            self._phase1_models_changed()
            merges.append((small, big, float(ratio)))
            owner = self.episode_skills(index)  # merged probabilities can move a third skill's episodes too
        return merges

    def value_loss(self, index: EpisodeIndex, rng: np.random.Generator, agent_futures: torch.Tensor | None = None) -> torch.Tensor:
        """Cosine InfoNCE on prior pairs, each labelled with the skill its future expresses.

        ``agent_futures`` (normalised states the agent reached) join as negatives of every prior
        anchor: the ``prior_anchors`` reading of the agent-data adaptation; with
        ``noise_agent_negatives``, of every uniform anchor too.
        """
        x, xf, ep, xp, has_past, x_pos = self._prior_batch(index, rng)
        # The positive is the state k steps ahead, the pair the reward asks about.
        if self.cfg.value_labels == "episode":
            # The skill the pair's episode expresses: a skill is what the whole trajectory does.
            # Read in a future state instead, the last leg of a path that ends where another
            # mode ends (PointMass detour) took the other mode's label, and its skill had no value there.
            skill = torch.as_tensor(self.cached_episode_skills(index))[ep]
        else:
            # the skill q_enc reads in a future up to ``horizon`` ahead ("from here the prior
            # moves into z"), so every skill is labelled from the start of its paths
            skill = self.skills.skill_of(xf)
        negatives = [agent_futures] if agent_futures is not None else []
        if self.cfg.noise_negatives > 0:
            negatives.append(self.noise_states(self.cfg.noise_negatives))
        extra = self.value.psi(torch.cat(negatives)) if negatives else None
        past = self.value.psi(xp) if self.cfg.past_negatives else None
        psi_future = self.value.psi(x_pos)
        loss = value_infonce_loss(self.value.phi(x, skill), psi_future, _same(ep), self.cfg.value_temperature,
                                  extra, self.cfg.adaptation_weight, past, has_past)
        if self.cfg.noise_anchor_weight > 0:
            # From states the prior never visits, no future is likely: lower phi there for all.
            noise = self.noise_states(len(x))
            z = torch.as_tensor(rng.integers(self.num_skills, size=len(x)))
            futures = psi_future
            if self.cfg.noise_self_negatives:
                # Nor is staying there, or drifting among such states: without these pairs
                # phi(x)ᵀpsi(x) off the prior was free, and it came out as high as at a mode's
                # end, so skills ran on past their mode into the walls and stayed there.
                futures = torch.cat([psi_future, self.value.psi(noise)])
            if agent_futures is not None and self.cfg.noise_agent_negatives:
                # Nor is reaching where the agent went. The adaptation pushes psi of the agent's
                # futures away from phi of the prior's anchors, and this term pushes phi off the
                # prior away from psi of the prior's futures: both into the same part of the
                # sphere, so phi(x)ᵀpsi(x) rose wherever the agent went off the prior (diagonal:
                # staying at the wall beyond a mode, from about 0 to +1.7–2.0 a step, nearly a
                # mode end's value), and skills ran on into the walls. ``extra`` starts with them.
                futures = torch.cat([futures, extra[:len(agent_futures)]])
            every = torch.ones(len(x), len(futures), dtype=torch.bool)
            loss = loss + self.cfg.noise_anchor_weight * negatives_only_loss(
                self.value.phi(noise, z), futures, every, self.cfg.value_temperature)
        return loss

    def value_step(self, index: EpisodeIndex, rng: np.random.Generator, replay: EpisodeReplay | None = None) -> dict[str, float]:
        mode = self.cfg.adaptation_negatives if replay is not None and replay.size > 1 else "none"
        agent = None
        if mode != "none":  # one sample of agent pairs serves both adaptation terms
            agent = replay.sample_pairs(self.cfg.pretrain_batch, self.cfg.horizon, rng, self.cfg.adapt_recent_episodes)
        agent_futures = self.normalizer(torch.as_tensor(agent["x_future"])) if mode in ("prior_anchors", "both") else None
        loss = self.value_loss(index, rng, agent_futures)
        out = {"value_loss": loss.item()}
        if mode in ("reached", "unreached", "both"):
            adapt = self.adaptation_loss(agent)
            out["adaptation_loss"] = adapt.item()
            loss = loss + self.cfg.adaptation_weight * adapt
        self._phase1_models_changed()
        self.value_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.value_opt.step()
        return out

    # ----- phase 2 -----
    def adaptation_loss(self, b: dict[str, np.ndarray]) -> torch.Tensor:
        """Negatives only, from a sample of agent pairs ``b``: never a positive, so the agent's behaviour is never
        declared good. ``adaptation_negatives`` picks the reading of the paper:

        - ``unreached`` (the design's "futures the agent did not reach"): from agent
          states under z, the futures reached in episodes of other skills.
        - ``reached``: the futures the agent reached (its own and the batch's) are negatives
          from its states. This lowers the value of whatever the agent does, on the prior's
          paths too: in runs on PointMass the reward along each mode's path fell below that of
          stopping short of it.
        """
        x = self.normalizer(torch.as_tensor(b["x"]))
        xf = self.normalizer(torch.as_tensor(b["x_future"]))
        skill = torch.as_tensor(b["skill"])
        if self.cfg.adaptation_negatives in ("reached", "both"):
            is_negative = torch.ones(len(skill), len(skill), dtype=torch.bool)
        else:
            is_negative = skill[:, None] != skill[None, :]
        return negatives_only_loss(self.value.phi(x, skill), self.value.psi(xf), is_negative, self.cfg.value_temperature)

    def eval_skills(self) -> list[int]:
        """The skills evaluation rolls out: the live ones."""
        return self.live_skills

    def learn(self, replay: EpisodeReplay, prior: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        """The updates due after one episode of T steps: the planner's labels of the episodes
        added since the last call (``plan_labels``), T / update_every DDPG updates, and a
        value-model step (prior pairs plus the agent-data adaptation) every ``adapt_every`` of them."""
        cfg = self.cfg
        metrics: dict[str, float] = {}
        if cfg.noise_covers_replay:
            self.widen_noise_box(replay.obs[:replay.size])
        if self.labels_with_plan:
            if self._labelled == 0:
                self.warm_up_dynamics(replay, rng)
            metrics.update(self.label_new_episodes(replay, rng))
        for i in range(replay.T // cfg.update_every):
            metrics.update(self.update(replay, rng))
            if cfg.value_adaptation and (i + 1) % cfg.adapt_every == 0:
                metrics.update(self.value_step(prior, rng, replay))
        return metrics

    @property
    def labels_with_plan(self) -> bool:
        """Whether the actor regresses onto the planner's commands (``teach``, ``label_new_episodes``)
        rather than the one-step lookahead's on replay rows."""
        return (self.cfg.plan_labels > 0 or self.cfg.teacher_every > 0) and self.cfg.lookahead != "none"

    def dynamics_step(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> float:
        loss = self.dynamics.loss(obs, action, next_obs)
        self.dynamics_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.dynamics_opt.step()
        return loss.item()

    def warm_up_dynamics(self, replay: EpisodeReplay, rng: np.random.Generator) -> None:
        """``dynamics_warmup`` dynamics-model steps on the replay (the seed phase), before the
        planner it imagines with first teaches."""
        for _ in range(self.cfg.dynamics_warmup):
            b = replay.sample(self.cfg.batch_size, 1, 1, rng)
            seq = self.normalizer(torch.as_tensor(b["obs_seq"]))
            self.dynamics_step(seq[:, 0], torch.as_tensor(b["action"]), seq[:, 1])

    def label_new_episodes(self, replay: EpisodeReplay, rng: np.random.Generator) -> dict[str, float]:
        """The planner's command at ``plan_labels`` states of each episode added since the last
        call, under that episode's skill, into ``plan_labels`` (the actor's regression targets).

        Most phase-2 episodes are acted by the actor, so its own states get labels (DAgger) beside
        the teacher's episodes (``teach``): where it drifts off the teacher's paths it still learns
        the way back.
        """
        cfg = self.cfg
        new = min(replay.added - self._labelled, replay.size)
        if new <= 0:
            return {}
        self._labelled = replay.added
        if cfg.plan_labels == 0:
            return {}
        k, h = self.cfg.reward_horizon, self.policy_history
        eps = replay.recent_episodes(new)
        ep = np.repeat(eps, cfg.plan_labels)
        t = rng.integers(0, replay.T, size=len(ep))
        idx = np.maximum(t[:, None] - np.arange(k - 1, -1, -1), 0)  # the last k states up to x_t, clipped at the start
        windows = self.normalizer(torch.as_tensor(replay.obs[ep[:, None], idx]))
        skills = torch.as_tensor(replay.skill[ep])
        commands = torch.cat([self.planner.plan_batch(w, z) for w, z in zip(windows.split(16), skills.split(16))])
        self.plan_labels.add(windows[:, k - h:].flatten(1).numpy(), skills.numpy(), commands.numpy())
        return {"plan_labels": float(len(self.plan_labels))}

    def update(self, replay: EpisodeReplay, rng: np.random.Generator, task_reward: TaskReward | None = None) -> dict[str, float]:
        """One DDPG update on intrinsic rewards computed from the current models (as URLB does),
        or, with ``task_reward`` (phase 3), on that extrinsic reward of the raw next states."""
        cfg = self.cfg
        h = self.critic_history
        b = replay.sample(cfg.batch_size, cfg.nstep, cfg.reward_horizon, rng, history=h)
        raw_seq = torch.as_tensor(b["obs_seq"])
        obs_seq = self.normalizer(raw_seq)
        skill = torch.as_tensor(b["skill"])
        if task_reward is None:
            skill = relabel_skills(skill, self.live, cfg.skill_relabel)
        n = cfg.nstep
        cache = self.frozen_reward_cache(replay) if task_reward is None else None
        with torch.no_grad():
            if task_reward is not None:
                rew = task_reward(raw_seq[:, 1:])
            else:
                rew = self.batch_intr_reward(b, skill, cache)
        critic_obs = next_critic_obs = None
        if h > 1:
            windows = self.normalizer(torch.as_tensor(b["history_seq"])).flatten(2)  # B × n+1 × h·D
            critic_obs, next_critic_obs = windows[:, 0], windows[:, n]
        action = torch.as_tensor(b["action"])
        actor_obs, next_actor_obs = obs_seq[:, 0], obs_seq[:, n]
        if self.policy_history > 1:
            actor_obs, next_actor_obs = critic_obs, next_critic_obs
        target = dyn_loss = None
        if cfg.lookahead != "none" and task_reward is None:
            dyn_loss = self.dynamics_step(obs_seq[:, 0], action, obs_seq[:, 1])
            if self.labels_with_plan:
                if len(self.plan_labels):
                    target = tuple(torch.as_tensor(a) for a in self.plan_labels.sample(cfg.batch_size, rng))
            else:
                rows = min(cfg.lookahead_batch, len(skill))
                window = None if critic_obs is None else critic_obs[:rows]
                if cache is not None:
                    past_phi = cache.phi_at(b["episode"][:rows], b["past_t"][:rows, 0], skill[:rows])
                else:
                    past_phi = self.value.phi(self.normalizer(torch.as_tensor(b["past_seq"][:rows, 0])), skill[:rows])
                target = (actor_obs[:rows], skill[:rows], self.planner.lookahead_from_phi(obs_seq[:rows, 0], past_phi, skill[:rows], window))
        metrics = self.ddpg.update(actor_obs, skill, action, rew, next_actor_obs, critic_obs, next_critic_obs, target)
        if dyn_loss is not None:
            metrics["dynamics_loss"] = dyn_loss
        metrics["task_reward" if task_reward is not None else "intr_reward"] = rew.mean().item()
        return metrics

    @torch.no_grad()
    def batch_intr_reward(self, b: dict[str, np.ndarray], skill: torch.Tensor, cache: FrozenRewardCache | None = None) -> torch.Tensor:
        """The n intrinsic rewards of each row of a replay batch ``b`` under ``skill`` (B × n),
        read by ``reward_timing``; from the states' cached terms where ``cache`` is given."""
        n = b["obs_seq"].shape[1] - 1
        next_t = b["t"][:, None] + 1 + np.arange(n)
        causal = self.cfg.reward_timing == "causal"
        if cache is not None:
            # r_t for arriving at x_{t+1} from x_{t+1−k} (causal) or for x_{t+k} from x_t (forward)
            x_t, future_t = (b["past_t"], next_t) if causal else (next_t - 1, b["future_t"])
            phi, psi, q = cache.reward_terms(b["episode"], x_t, future_t, next_t, skill)
            return self.reward_of_terms(phi, skill[:, None], psi, q)
        obs_seq = self.normalizer(torch.as_tensor(b["obs_seq"]))
        B = len(skill)
        flat = lambda a: a.reshape(B * n, -1)  # noqa: E731
        nxt = obs_seq[:, 1:]
        if causal:
            # r_t rewards arriving at x_{t+1}: how well x_{t+1} continues the prior's skill
            # from x_{t+1−k}. Known when the action's result is, as the reward node does.
            past = self.normalizer(torch.as_tensor(b["past_seq"]))
            rew = self.compute_intr_reward(flat(past), skill.repeat_interleave(n), flat(nxt), flat(nxt))
        else:
            fut_seq = self.normalizer(torch.as_tensor(b["future_seq"]))
            rew = self.compute_intr_reward(flat(obs_seq[:, :n]), skill.repeat_interleave(n), flat(fut_seq), flat(nxt))
        return rew.reshape(B, n)

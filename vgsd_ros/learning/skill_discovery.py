"""Skill discovery from the prior (phase 1's skill model): InfoNCE steps on frame pairs, which
codes are live, splitting live codes into dead ones and merging skills no gap parts."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex, sample_episode_pairs
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.losses import same_ids, skill_infonce_loss
from vgsd_ros.learning.nets import adam
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio, nearest_episodes, widest_gap_split
from vgsd_ros.learning.skill_model import SkillModel

#: at most this many episodes of each skill are compared for the merges and splits, so their cost stays flat as the
#: prior grows (all E² pairs of 10 000 episodes would take hours)
GAP_SAMPLE = 200
#: the supervised fit's step after a split along a gap (``fit_episode_skills``): ten times InfoNCE's
FIT_LR = 3e-3


class SkillDiscovery:
    """The skill part of ``VGSDAgent``: its skill model (q_enc, q_dec), the mask of live skills
    (a buffer of the agent's) and the skill model's optimiser, on the agent's normalised prior
    frames; ``models_changed`` is called whenever the skill model changes."""

    def __init__(
        self,
        cfg: VGSDConfig,
        normalizer: ObsNormalizer,
        skills: SkillModel,
        live: torch.Tensor,
        models_changed: Callable[[], None],
    ) -> None:
        self.cfg, self.normalizer, self.skills, self.live = cfg, normalizer, skills, live
        self.num_skills = cfg.num_skills
        self.models_changed = models_changed
        self.optimizer = adam(skills.parameters(), cfg.pretrain_lr)

    @property
    def live_skills(self) -> list[int]:
        """The skills this agent trains and offers: those the prior expresses."""
        return torch.nonzero(self.live).flatten().tolist()

    @torch.no_grad()
    def live_skill_of(self, x: torch.Tensor) -> torch.Tensor:
        """The live skill q_enc finds most likely in each normalised state: a code no prior
        episode expresses has no behaviour, so it is never the answer."""
        return self.skills.encode(x).masked_fill(~self.live, -1.0).argmax(dim=-1)

    @torch.no_grad()
    def skill_estimate(self, obs: np.ndarray) -> int:
        """The live skill q_enc reads in ``obs``."""
        return int(self.live_skill_of(self.normalizer(torch.as_tensor(obs, dtype=torch.float32)[None]))[0])

    def skill_step(self, index: EpisodeIndex, rng: np.random.Generator) -> dict[str, float]:
        # Any two frames of a trajectory: a skill is what the whole trajectory does. With
        # forward pairs only, q_enc was free to give a path's first and second half codes of
        # their own (docs/decisions.md), and a skill for the first half stops half way.
        a, b, episode = sample_episode_pairs(index, self.cfg.pretrain_batch, rng)
        x, xf = self.normalizer(torch.as_tensor(a)), self.normalizer(torch.as_tensor(b))
        loss = skill_infonce_loss(self.skills.encode(x), self.skills.decode(xf), same_ids(torch.as_tensor(episode)))
        self.models_changed()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return {"skill_loss": loss.item()}

    @torch.no_grad()
    def find_live_skills(self, index: EpisodeIndex) -> list[int]:
        """Mark live the skills that some prior episode expresses (the skill most of its frames
        read). A code no episode expresses has no behaviour in the prior to learn, so it is
        neither trained nor offered."""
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
        self.skills.split_skills(
            [sources[i % len(sources)] for i in range(len(dead))], dead, torch.Generator().manual_seed(seed)
        )
        self.models_changed()
        # fresh moments: the copies' rows had none, the sources' belong to the unsplit code
        self.optimizer = adam(self.skills.parameters(), self.cfg.pretrain_lr)
        return dead

    def split_along_gaps(self, index: EpisodeIndex, rng: np.random.Generator) -> list[tuple[int, int, float]]:
        """Give the episodes beyond a live skill's widest gap a dead code of their own wherever
        that gap is ``skill_gap`` neighbour spacings wide (the merges' test: they would not join
        the two), and fit q_enc and q_dec to the episodes' skills (``fit_episode_skills``);
        returns each split as (skill, new skill, gap ratio).

        InfoNCE parts a skill wherever it first finds a difference: on the PointMass priors,
        along one heading's ±3° jitter (which the merges undo) rather than between a short and
        a long reach of that heading, whose first frames are the same (docs/method.md). The
        episodes' distances see where they stop.
        """
        owner = self.episode_skills(index)
        # one sample and its distances, as the merges use: a split changes owners, not distances
        sample, dist = self._episode_sample(index, owner)
        splits = []
        while True:
            dead = sorted(set(range(self.num_skills)) - set(owner.tolist()))
            if not dead:
                break
            gaps = []
            for z in np.unique(owner):
                stay, go = widest_gap_split(dist, np.flatnonzero(owner[sample] == z))
                ratio = gap_ratio(dist, stay, go) if len(go) else None
                if ratio is not None and ratio >= self.cfg.skill_gap:
                    gaps.append((ratio, int(z), sample[stay], sample[go]))
            if not gaps:
                break
            ratio, z, stay, go = max(gaps, key=lambda g: g[0])
            new = dead[0]
            # every episode of z (the sample may hold only some) joins the side of its nearest sampled one
            members = np.flatnonzero(owner == z)
            refs = np.concatenate([stay, go])
            near = nearest_episodes(self._episodes(index, members), self._episodes(index, refs))
            owner[members[near >= len(stay)]] = new
            splits.append((z, new, float(ratio)))
        if splits:
            self.skills.unmerge([new for _, new, _ in splits])
            self.fit_episode_skills(index, owner, rng)
            self.optimizer = adam(self.skills.parameters(), self.cfg.pretrain_lr)
        return splits

    def fit_episode_skills(self, index: EpisodeIndex, owner: np.ndarray, rng: np.random.Generator) -> int:
        """Cross-entropy steps of q_enc and q_dec on prior frames, each frame's target its
        episode's skill in ``owner``, until every episode expresses its skill (checked every 100
        steps) or for at most ``pretrain_steps``, at ``FIT_LR``; returns the steps taken.

        A supervised fit, so a larger step than InfoNCE's: the PointMass priors' per-axis
        normalisation blows up their ±3° jitter, and at ``pretrain_lr`` a short and a long reach
        were still mixed after 900 steps (test_skill_discovery)."""
        episode_of = np.repeat(np.arange(len(index.starts)), index.lengths)
        target = torch.as_tensor(owner[episode_of])
        frames = self._prior_frames(index)
        fit = adam(self.skills.parameters(), FIT_LR)
        steps = 0
        while steps < self.cfg.pretrain_steps and not np.array_equal(self.episode_skills(index), owner):
            for _ in range(100):
                rows = torch.as_tensor(rng.integers(0, len(frames), self.cfg.pretrain_batch))
                x, z = frames[rows], target[rows][:, None]
                loss = -(
                    self.skills.encode(x).gather(1, z).clamp_min(1e-8).log().mean()
                    + self.skills.decode(x).gather(1, z).clamp_min(1e-8).log().mean()
                )
                fit.zero_grad(set_to_none=True)
                loss.backward()
                fit.step()
            steps += 100
        self.models_changed()
        return steps

    def _episode_sample(self, index: EpisodeIndex, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At most ``GAP_SAMPLE`` episodes of each skill (sorted) and their distances."""
        rng = np.random.default_rng(self.cfg.seed)
        cap = GAP_SAMPLE
        sample = np.sort(
            np.concatenate(
                [
                    rng.choice(g, min(len(g), cap), replace=False)
                    for g in (np.flatnonzero(owner == z) for z in np.unique(owner))
                ]
            )
        )
        # raw frames: per-dimension standardising would blow up a dimension that varies only
        # within a behaviour (a fan of lines along one axis), and every spread with it
        return sample, episode_distances(self._episodes(index, sample))

    @staticmethod
    def _episodes(index: EpisodeIndex, which: np.ndarray) -> list[np.ndarray]:
        """The raw frames of episodes ``which``."""
        return [index.frames[index.starts[i] : index.starts[i] + index.lengths[i]] for i in which]

    def _prior_frames(self, index: EpisodeIndex) -> torch.Tensor:
        """Every prior frame, flat and normalised."""
        return self.normalizer(torch.as_tensor(index.frames.reshape(len(index.frames), -1)))

    @torch.no_grad()
    def episode_skills(self, index: EpisodeIndex) -> np.ndarray:
        """The skill each prior episode expresses: the code most of its frames read."""
        codes = self.skills.skill_of(self._prior_frames(index)).numpy()
        return np.array(
            [
                np.bincount(codes[s : s + n], minlength=self.num_skills).argmax()
                for s, n in zip(index.starts, index.lengths)
            ]
        )

    @torch.no_grad()
    def episode_skill_share(self, frames: np.ndarray) -> tuple[int, float]:
        """The live skill q_enc gives most of one episode's raw ``frames`` and the share of frames it gives it."""
        codes = self.live_skill_of(
            self.normalizer(torch.as_tensor(np.asarray(frames, dtype=np.float32)).reshape(len(frames), -1))
        )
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
        owner = self.episode_skills(index)
        sample, dist = self._episode_sample(index, owner)
        merges = []
        while True:
            groups = {int(z): np.flatnonzero(owner[sample] == z) for z in np.unique(owner[sample])}
            ratios = [
                (r, a, b)
                for a in groups
                for b in groups
                if a < b and (r := gap_ratio(dist, groups[a], groups[b])) is not None
            ]
            if not ratios or min(ratios)[0] >= self.cfg.skill_gap:
                break
            ratio, a, b = min(ratios)
            small, big = sorted((a, b), key=lambda z: len(groups[z]))
            self.skills.merge_skills([small], big)
            self.models_changed()
            merges.append((small, big, float(ratio)))
            owner = self.episode_skills(index)  # merged probabilities can move a third skill's episodes too
        return merges

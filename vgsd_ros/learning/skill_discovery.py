"""Skill discovery from the prior (phase 1's skill model): InfoNCE steps on frame pairs, which
codes are live, splitting live codes into dead ones and merging skills no gap parts."""

from __future__ import annotations

import numpy as np
import torch

from vgsd_ros.data.pairs import EpisodeIndex, sample_episode_pairs
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.losses import same_ids, skill_infonce_loss
from vgsd_ros.learning.nets import adam
from vgsd_ros.learning.normalizer import ObsNormalizer
from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio
from vgsd_ros.learning.skill_model import SkillModel


class SkillDiscovery:
    """The skill part of ``VGSDAgent``: its skill model (q_enc, q_dec), its optimiser and the
    mask of live skills, on the agent's normalised prior frames."""

    cfg: VGSDConfig
    num_skills: int
    normalizer: ObsNormalizer
    skills: SkillModel
    live: torch.Tensor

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
        if self.cfg.skill_pairs == "episode":
            # Any two frames of a trajectory: a skill is what the whole trajectory does. With
            # forward pairs only, q_enc was free to give a path's first and second half codes of
            # their own (docs/method.md), and a skill for the first half stops half way.
            a, b, episode = sample_episode_pairs(index, self.cfg.pretrain_batch, rng)
            x, xf, ep = self.normalizer(torch.as_tensor(a)), self.normalizer(torch.as_tensor(b)), torch.as_tensor(episode)
        else:
            x, xf, ep, *_ = self._prior_batch(index, rng)
        loss = skill_infonce_loss(self.skills.encode(x), self.skills.decode(xf), same_ids(ep))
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

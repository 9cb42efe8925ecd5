"""Which skill code does each prior mode get? Phase 1's skill model alone, over seeds.

    .venv/bin/python probes/skill_codes.py BAG [--seeds 0,1,2] [--skill-splits N] [--skill-gap G] [--skill-pairs P]

Trains q_enc/q_dec as `vgsd pretrain` does (default config, the given seed, `skill_splits` and
`skill_gap`), prints each merge and each split along a gap with its gap ratio (a large
`--skill-gap` merges down to one skill and so shows every ratio) and, per labelled mode of BAG, the
skills its episodes express (the code most of an episode's frames read) and the number of live
skills. A mode that shares its skill with another mode cannot be reproduced by a skill of its own.
About 30 s a seed on this 2-core machine.
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    import torch

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.learning.agent import VGSDAgent
    from vgsd_ros.learning.config import VGSDConfig
    from vgsd_ros.learning.pretrain import train_skills_on_prior

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--skill-splits", type=int, default=VGSDConfig.skill_splits)
    parser.add_argument("--skill-gap", type=float, default=VGSDConfig.skill_gap)
    parser.add_argument("--pretrain-steps", type=int, default=VGSDConfig.pretrain_steps)
    args = parser.parse_args()
    prior = read_prior(args.bag)
    index = EpisodeIndex(prior.episodes)
    for seed in (int(s) for s in args.seeds.split(",")):
        cfg = VGSDConfig(
            seed=seed,
            skill_splits=args.skill_splits,
            skill_gap=args.skill_gap,
            pretrain_steps=args.pretrain_steps,
        )
        torch.manual_seed(seed)
        agent = VGSDAgent(cfg, index.obs_dim, 2)
        agent.fit_normalizer(index)
        merges = []
        live = train_skills_on_prior(
            agent,
            index,
            np.random.default_rng(seed),
            log=lambda _, m, __: merges.append(m) if "merged_skill" in m or "split_skill" in m else None,
        )
        by_mode: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        for skill, label in zip(agent.discovery.episode_skills(index), prior.labels):
            by_mode[label][int(skill)] += 1
        owners: collections.Counter = collections.Counter()  # episodes per skill, over all modes
        for c in by_mode.values():
            owners.update(c)
        own = sum(all(owners[z] == c[z] for z in c) for c in by_mode.values())
        print(
            f"seed {seed}, skill_splits {args.skill_splits}, skill_gap {args.skill_gap}: {len(live)} live skills; "
            f"{own}/{len(by_mode)} modes have skills of their own"
        )
        if merges:
            print(
                "  merged (gap ratio): "
                + ", ".join(
                    f"{m['merged_skill']}→{m['into']} ({m['gap_ratio']:.2f})" for m in merges if "merged_skill" in m
                )
            )
            print(
                "  split (gap ratio): "
                + ", ".join(
                    f"{m['split_skill']}→{m['into']} ({m['gap_ratio']:.2f})" for m in merges if "split_skill" in m
                )
            )
        for label in sorted(by_mode):
            print(f"  {label:22s} " + ", ".join(f"skill {z}: {n} episodes" for z, n in sorted(by_mode[label].items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())

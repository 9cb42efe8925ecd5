"""How the skill merge's cost grows with the prior: 1 000 against 10 000 PointMass-like episodes.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/skill_gap_scaling.py

Times ``VGSDAgent.merge_inseparable_skills`` (an untrained skill model: the cost, not the
merges, is measured) on E random-walk episodes of 51 frames, E = 1 000 and 10 000. Writes
benchmarks/skill_gap_scaling.json.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    import numpy as np
    import torch

    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.learning.agent import VGSDAgent
    from vgsd_ros.learning.config import VGSDConfig

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    report = {}
    for episodes in (1000, 10000):
        index = EpisodeIndex([np.cumsum(rng.normal(0, 0.02, (51, 2)), 0) for _ in range(episodes)])
        agent = VGSDAgent(VGSDConfig(), 2, 2)
        agent.fit_normalizer(index)
        t = time.perf_counter()
        merges = agent.merge_inseparable_skills(index)
        report[str(episodes)] = {"seconds": round(time.perf_counter() - t, 2), "merges": len(merges)}
        print(f"{episodes} episodes: {report[str(episodes)]['seconds']} s, {len(merges)} merges", flush=True)
    report["ratio_10k_over_1k"] = round(report["10000"]["seconds"] / report["1000"]["seconds"], 2)
    print(f"10 000 / 1 000: {report['ratio_10k_over_1k']}x")
    (ROOT / "benchmarks/skill_gap_scaling.json").write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""State trajectories to a bag in the project's conventions: a marker, then ``joint_states``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from msg_adapters import array_to_joint_state
from vgsd_ros.data.bag_writer import BagWriter

EPISODE_GAP_NS = 1_000_000_000  # 1 s of silence between episodes


def write_state_episodes(
    path: str | Path,
    episodes: Sequence[np.ndarray],
    labels: Sequence[str],
    joint_names: Sequence[str],
    control_period: float,
    *,
    storage: str = "mcap",
    topic: str = "/joint_states",
    marker_topic: str = "/episode",
) -> Path:
    """Write each episode (T × len(joint_names) positions) after an ``episode`` marker."""
    if len(episodes) != len(labels):
        raise ValueError(f"labels: expected one per episode ({len(episodes)}), got {len(labels)}")
    period_ns = int(round(control_period * 1e9))
    t = EPISODE_GAP_NS
    with BagWriter(path, storage) as bag:
        ts = bag.types
        for positions, label in zip(episodes, labels):
            bag.write(marker_topic, ts.String(data=label), t)
            for x in np.asarray(positions, dtype=np.float64):
                t += period_ns
                bag.write(topic, array_to_joint_state(joint_names, x, ts, stamp_ns=t), t)
            t += EPISODE_GAP_NS
    return Path(path)

"""A prior gathered from live topics: joint states and ``episode`` markers as they arrive,
cut into episodes and kept as a dataset file. No ROS here; ``trainer_node`` feeds it."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from msg_adapters import JointSelector, stamp_to_ns
from vgsd_ros.data.atomic import atomic_write_bytes
from vgsd_ros.data.bag_reader import place_markers, split_episodes

DATASET_FILE = "dataset.npz"


class LiveIngestion:
    """Frames and markers of one ingestion. Markers are placed among the frames by publication
    time, not by arrival: an executor takes one message per ready subscription in turn, so when
    it falls behind, a marker is taken ahead of the last frames of the episode before it
    (``bag_reader.place_markers``)."""

    def __init__(self, joint_names: Sequence[str] = ()) -> None:
        self.selector = JointSelector(list(joint_names)) if joint_names else None
        self.frames: list[np.ndarray] = []
        self.stamps: list[int] = []  # header stamps
        self.frame_times: list[int] = []  # publication times (MessageInfo source_timestamp)
        self.markers: list[tuple[int, str]] = []  # (publication time, label)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.selector.joint_names) if self.selector is not None else ()

    def add_joint_state(self, msg: Any, published_ns: int) -> None:
        """One JointState (rclpy or rosbags); a ValueError names what is wrong with it. The
        first message fixes the joints when none were given."""
        if self.selector is None:
            self.selector = JointSelector(list(msg.name))
        self.frames.append(self.selector(msg))
        self.stamps.append(stamp_to_ns(msg.header.stamp))
        self.frame_times.append(int(published_ns))

    def add_marker(self, label: str, published_ns: int) -> None:
        self.markers.append((int(published_ns), label))

    def episodes(self) -> list[tuple[np.ndarray, str | None, np.ndarray]]:
        """(frames, label, stamps) of every episode ingested so far."""
        return split_episodes(self.frames, self.stamps, place_markers(self.frame_times, self.markers))

    def save(self, out: str | Path) -> list[np.ndarray]:
        """Write ``out/dataset.npz`` (the episodes, their labels beside them for inspection:
        training never reads them) and return the episodes."""
        parts = self.episodes()
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        arrays = {f"episode_{i:04d}": e for i, (e, _, _) in enumerate(parts)}
        labels = json.dumps([lab for _, lab, _ in parts])
        atomic_write_bytes(out / DATASET_FILE, lambda f: np.savez(f, labels=np.array(labels), **arrays))
        return [e for e, _, _ in parts]

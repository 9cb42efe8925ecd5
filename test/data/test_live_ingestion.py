"""Live ingestion without ROS: JointStates and markers in, episodes and a dataset file out."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from vgsd_ros.data.live_ingestion import DATASET_FILE, LiveIngestion


def joint_state(t_ns: int, x: float, names=("y", "x")) -> SimpleNamespace:
    stamp = SimpleNamespace(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    values = {"x": x, "y": -x}
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=list(names), position=[values[n] for n in names])


def test_markers_are_placed_by_publication_time_not_arrival(tmp_path):
    ingest = LiveIngestion(["x", "y"])
    for i in range(6):
        if i == 3:
            ingest.add_marker("second", published_ns=3 * 100 - 1)
        ingest.add_joint_state(joint_state(i * 100, float(i)), published_ns=i * 100)
    # a marker that arrives after the frames it comes before (an executor behind)
    ingest.add_marker("first", published_ns=-1)
    parts = ingest.episodes()
    assert [lab for _, lab, _ in parts] == ["first", "second"]
    np.testing.assert_array_equal(parts[0][0], [[0, 0], [1, -1], [2, -2]])
    np.testing.assert_array_equal(parts[1][2], [300, 400, 500])

    episodes = ingest.save(tmp_path / "run")
    with np.load(tmp_path / "run" / DATASET_FILE) as f:
        assert json.loads(str(f["labels"])) == ["first", "second"]
        np.testing.assert_array_equal(f["episode_0001"], episodes[1])


def test_the_first_message_fixes_the_joints_and_a_bad_one_is_named():
    ingest = LiveIngestion()
    ingest.add_joint_state(joint_state(0, 1.0, names=("x", "y")), 0)
    ingest.add_joint_state(joint_state(1, 2.0, names=("y", "x")), 1)  # another order, same joints
    assert ingest.joint_names == ("x", "y")
    np.testing.assert_array_equal(ingest.frames[1], [2.0, -2.0])
    with pytest.raises(ValueError, match=r"missing \['y'\]"):
        ingest.add_joint_state(joint_state(2, 3.0, names=("x",)), 2)
    assert len(ingest.frames) == 2  # nothing kept of the bad message

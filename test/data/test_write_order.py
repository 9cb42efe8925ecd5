"""Bags whose clock goes backwards: the write order read from the storage, and read_prior's error."""

import numpy as np
import pytest

from msg_adapters import array_to_joint_state
from vgsd_ros.data.bag_reader import read_prior
from vgsd_ros.data.bag_writer import BagWriter
from vgsd_ros.data.write_order import Backwards, first_backwards, written_stamps
from vgsd_ros.paths import shipped_path

NAMES = ("root_x", "root_y")


def write_restarted_clock(path, storage):
    """Two episodes, the second recorded after the clock restarted from an earlier time."""
    with BagWriter(path, storage=storage) as bag:
        for label, t0 in (("first", 5_000), ("second", 1_000)):
            bag.write("/episode", bag.types.String(data=label), t0)
            for i in range(4):
                bag.write(
                    "/joint_states", array_to_joint_state(NAMES, np.full(2, float(i)), bag.types), t0 + 100 * (i + 1)
                )


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_restarted_clock_is_found_in_write_order_and_refused(tmp_path, storage):
    write_restarted_clock(tmp_path / "bag", storage)
    # the second episode's marker (t=1000) was written after the first's states (up to t=5400)
    assert first_backwards(tmp_path / "bag", {"/episode", "/joint_states"}) == Backwards("/episode", 1, 1_000, 5_000)
    assert first_backwards(tmp_path / "bag", {"/joint_states"}) == Backwards("/joint_states", 4, 1_100, 5_400)
    with pytest.raises(
        ValueError,
        match=r"bag .*bag: time goes backwards on /episode: its message 1 \(t=1000 ns\) "
        r"was written after one at t=5000 ns; .*merged and reordered",
    ):
        read_prior(tmp_path / "bag")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_in_order_bags_pass_with_equal_stamps_and_topics_interleaved(tmp_path, storage):
    with BagWriter(tmp_path / "bag", storage=storage) as bag:
        for t in (10, 10, 20):  # a marker and a state at one instant, topics in any order
            bag.write("/joint_states", array_to_joint_state(NAMES, np.zeros(2), bag.types), t)
            bag.write("/episode", bag.types.String(data="x"), t - 5)
    assert first_backwards(tmp_path / "bag", {"/episode", "/joint_states"}) is None
    # read in time order: markers at 5, 5, 15 cut states 10, 10 | 20; the one-state episode is dropped
    assert [len(e) for e in read_prior(tmp_path / "bag").episodes] == [2]


def test_every_message_of_a_many_chunk_mcap_is_read_in_write_order():
    bag = shipped_path("bags/kitchen_prior")  # 16 MB of frames: many chunks
    stamps = [t for _, t in written_stamps(bag)]
    assert len(stamps) == 12_700 and stamps == sorted(stamps)


@pytest.mark.parametrize("name", ["pointmass_cardinal", "pointmass_outback"])
def test_shipped_state_bags_go_forward(name):
    assert first_backwards(shipped_path(f"bags/{name}"), {"/episode", "/joint_states"}) is None

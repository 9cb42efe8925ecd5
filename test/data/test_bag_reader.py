"""Bags written here, in both storage formats, read back through the project's ingestion."""

import numpy as np
import pytest

from msg_adapters import array_to_compressed, array_to_image, array_to_joint_state
from vgsd_ros.data.bag_reader import frame_codec, has_topic, read_prior
from vgsd_ros.data.bag_writer import BagWriter
from vgsd_ros.data.episodes_bag import write_state_episodes
from vgsd_ros.data.prior import write_pointmass_prior

NAMES = ("root_x", "root_y")


def episodes(n=3, T=6):
    rng = np.random.default_rng(1)
    return [rng.normal(size=(T, 2)) for _ in range(n)]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_markers_split_episodes_and_labels_stay_apart(tmp_path, storage):
    eps = episodes()
    write_state_episodes(tmp_path / "bag", eps, ["a", "b", "c"], NAMES, 0.1, storage=storage)
    prior = read_prior(tmp_path / "bag")
    assert prior.kind == "state" and prior.joint_names == NAMES
    assert prior.labels == ["a", "b", "c"]
    for got, want in zip(prior.episodes, eps):
        np.testing.assert_allclose(got, want)
        assert got.dtype == np.float64  # observations only: no label column anywhere


def test_shuffled_joint_order_and_extra_topics(tmp_path):
    eps = episodes(2)
    with BagWriter(tmp_path / "bag") as bag:
        ts = bag.types
        t = 0
        for i, e in enumerate(eps):
            bag.write("/episode", ts.String(data=f"ep{i}"), t)
            for x in e:
                t += 100_000_000
                names, vals = (
                    (["extra", "root_y", "root_x"], [9.0, x[1], x[0]])
                    if t % 2
                    else (["root_x", "extra", "root_y"], [x[0], 9.0, x[1]])
                )
                bag.write("/joint_states", array_to_joint_state(names, np.array(vals), ts, stamp_ns=t), t)
                bag.write("/camera/image_raw", array_to_image(np.zeros((2, 2, 3), np.uint8), ts), t)
                bag.write("/rosout_like", ts.String(data="noise"), t)
    prior = read_prior(tmp_path / "bag", joint_names=NAMES)
    assert len(prior) == 2
    for got, want in zip(prior.episodes, eps):
        np.testing.assert_allclose(got, want)


def test_no_markers_splits_on_time_gaps_or_is_one_episode(tmp_path):
    with BagWriter(tmp_path / "gaps") as bag:
        t = 0
        for ep in range(3):
            for i in range(5):
                t += 100_000_000
                bag.write(
                    "/joint_states", array_to_joint_state(NAMES, np.array([ep, i], float), bag.types, stamp_ns=t), t
                )
            t += 2_000_000_000
    prior = read_prior(tmp_path / "gaps")
    assert [len(e) for e in prior.episodes] == [5, 5, 5]
    assert prior.labels == [None, None, None]
    one = read_prior(tmp_path / "gaps", gap_s=10.0)
    assert [len(e) for e in one.episodes] == [15]


def test_live_markers_are_placed_by_publication_time_not_arrival():
    from vgsd_ros.data.bag_reader import place_markers, split_episodes

    # published: a, f0, f1, f2, b, f3, f4; taken: f0, a, f1, b (ahead of f2), f2, f3, f4
    frame_times = [11, 12, 13, 21, 22]
    arrived = [(20, "b"), (10, "a")]
    marks = place_markers(frame_times, arrived)
    assert marks == [(0, "a"), (3, "b")]
    frames = [np.full(2, float(t)) for t in frame_times]
    parts = split_episodes(frames, frame_times, marks)
    assert [(len(e), label) for e, label, _ in parts] == [(3, "a"), (2, "b")]


def test_video_prior(tmp_path):
    frames = np.random.default_rng(0).integers(0, 255, (4, 8, 8, 3), dtype=np.uint8)
    with BagWriter(tmp_path / "video", storage="sqlite3") as bag:
        bag.write("/episode", bag.types.String(data="task"), 0)
        for i, f in enumerate(frames):
            bag.write("/camera/image_raw", array_to_image(f, bag.types, stamp_ns=i + 1), i + 1)
    prior = read_prior(tmp_path / "video", topic="camera/image_raw")
    assert prior.kind == "image" and prior.labels == ["task"]
    np.testing.assert_array_equal(prior.episodes[0], frames)


@pytest.mark.parametrize(
    "coding, expected",
    [("raw", ""), ("png", ""), ("jpeg:75", "jpeg:75"), ("jpeg:90", "jpeg:90"), ("jpeg:30", "jpeg:30")],
)
def test_frame_codec_reads_how_the_frames_were_coded(tmp_path, coding, expected):
    frame = np.random.default_rng(0).integers(0, 255, (16, 16, 3), dtype=np.uint8)
    with BagWriter(tmp_path / "video", storage="sqlite3") as bag:
        if coding == "raw":
            msg = array_to_image(frame, bag.types, stamp_ns=1)
        else:
            fmt, _, quality = coding.partition(":")
            msg = array_to_compressed(frame, bag.types, fmt=fmt, quality=int(quality or 90), stamp_ns=1)
        bag.write("/camera/image_raw", msg, 1)
        bag.write("/joint_states", array_to_joint_state(NAMES, np.zeros(2), bag.types, stamp_ns=1), 1)
    assert frame_codec(tmp_path / "video", "camera/image_raw") == expected
    assert frame_codec(tmp_path / "video", "joint_states") == ""  # states are not frames
    assert has_topic(tmp_path / "video", "joint_states") and not has_topic(tmp_path / "video", "object_states")


def test_namespaced_topic_is_found(tmp_path):
    write_state_episodes(
        tmp_path / "bag", episodes(1), ["x"], NAMES, 0.1, topic="/robot_1/joint_states", marker_topic="/robot_1/episode"
    )
    assert read_prior(tmp_path / "bag").labels == ["x"]


def test_bad_bags_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        read_prior(tmp_path / "missing")
    (tmp_path / "corrupt").mkdir()
    (tmp_path / "corrupt" / "metadata.yaml").write_text("not: [a bag")
    with pytest.raises(ValueError, match="not a readable rosbag2 bag"):
        read_prior(tmp_path / "corrupt")
    with BagWriter(tmp_path / "empty") as bag:
        bag.write("/episode", bag.types.String(data="x"), 1)
    with pytest.raises(ValueError, match="no observation topic 'joint_states'"):
        read_prior(tmp_path / "empty")
    write_state_episodes(tmp_path / "ok", episodes(1), ["x"], NAMES, 0.1)
    with pytest.raises(ValueError, match=r"missing \['knee'\]"):
        read_prior(tmp_path / "ok", joint_names=["knee"])


def test_damaged_bags_are_one_line_errors_naming_bag_and_topic(tmp_path):
    from msg_adapters import array_to_joint_state

    # a torn chunk in the middle of an MCAP file
    write_state_episodes(
        tmp_path / "ok", [np.random.default_rng(i).normal(size=(200, 2)) for i in range(20)], ["a"] * 20, NAMES, 0.1
    )
    mcap = next((tmp_path / "ok").glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 200] = b"\xff" * 200
    mcap.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"bag .*ok: damaged after \d+ messages"):
        read_prior(tmp_path / "ok")
    # a message whose bytes are not CDR of its type
    with BagWriter(tmp_path / "garbage", storage="sqlite3") as bag:
        bag.write("/episode", bag.types.String(data="a"), 1)
        bag.write("/joint_states", array_to_joint_state(NAMES, np.zeros(2), bag.types, stamp_ns=2), 2)
        bag.write_raw("/joint_states", "sensor_msgs/msg/JointState", b"\x00\x01\x00\x00garbage", 3)
    with pytest.raises(
        ValueError,
        match="garbage: /joint_states at t=3 ns: a message that does not decode as sensor_msgs/msg/JointState",
    ):
        read_prior(tmp_path / "garbage")
    # episode markers of the wrong type would have been skipped, every episode read as one
    with BagWriter(tmp_path / "wrong_markers") as bag:
        for i in range(3):
            bag.write("/episode", array_to_joint_state(("x",), np.zeros(1), bag.types), 10 * i)
            bag.write("/joint_states", array_to_joint_state(NAMES, np.zeros(2), bag.types), 10 * i + 1)
            bag.write("/joint_states", array_to_joint_state(NAMES, np.ones(2), bag.types), 10 * i + 2)
    with pytest.raises(
        ValueError, match="episode marker topic /episode holds sensor_msgs/msg/JointState; expected std_msgs/msg/String"
    ):
        read_prior(tmp_path / "wrong_markers")


def test_writer_refuses_to_overwrite(tmp_path):
    write_state_episodes(tmp_path / "bag", episodes(1), ["x"], NAMES, 0.1)
    with pytest.raises(FileExistsError):
        write_state_episodes(tmp_path / "bag", episodes(1), ["x"], NAMES, 0.1)


def test_pointmass_prior_bag(tmp_path):
    write_pointmass_prior("bifurcate", 16, tmp_path / "bif")
    prior = read_prior(tmp_path / "bif")
    assert len(prior) == 16 and len(set(prior.labels)) == 8
    assert all(len(e) == 51 for e in prior.episodes)


@pytest.mark.parametrize("case", ["missing", "damaged"])
def test_bag_player_exits_nonzero_on_a_bad_bag(tmp_path, case):
    import os
    import subprocess
    import sys

    bag = tmp_path / "bag"
    if case == "damaged":
        write_state_episodes(
            bag, [np.random.default_rng(i).normal(size=(200, 2)) for i in range(20)], ["a"] * 20, NAMES, 0.1
        )
        mcap = next(bag.glob("*.mcap"))
        data = bytearray(mcap.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 200] = b"\xff" * 200
        mcap.write_bytes(bytes(data))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "vgsd_ros.nodes.bag_player",
            "--ros-args",
            "-p",
            f"bag:={bag}",
            "-p",
            "wait_for_subscribers:=0",
            "-p",
            "rate:=1000.0",
            "-p",
            "linger_s:=0.0",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=os.environ.copy(),
    )
    assert done.returncode == 1, done.stdout + done.stderr
    said = done.stdout + done.stderr
    assert ("no such file" in said) if case == "missing" else ("damaged after" in said), said


def test_a_bag_that_ends_short_of_its_metadata_is_damaged(tmp_path):
    import sqlite3

    write_state_episodes(tmp_path / "bag", episodes(3), ["a"] * 3, NAMES, 0.1, storage="sqlite3")
    db = next((tmp_path / "bag").glob("*.db3"))
    with sqlite3.connect(db) as con:  # rows lost, the metadata unchanged: the reader raises nothing
        con.execute("DELETE FROM messages WHERE id > 10")
    with pytest.raises(ValueError, match=r"damaged after 10 messages: its metadata lists \d+ on these topics"):
        read_prior(tmp_path / "bag")


def test_a_prior_unlike_one_of_behaviours_is_read_and_said_so(tmp_path):
    from msg_adapters import array_to_joint_state

    # eight episodes of 51 frames, recorded back to back without markers or gaps, never moving,
    # and two stamps repeated
    with BagWriter(tmp_path / "flat") as bag:
        for i in range(408):
            t = (i - (i in (10, 20))) * 100_000_000
            bag.write("/joint_states", array_to_joint_state(NAMES, np.zeros(2), bag.types, stamp_ns=t), t)
    prior = read_prior(tmp_path / "flat")
    assert len(prior) == 1 and len(prior.episodes[0]) == 408
    said = " ".join(prior.notes)
    assert "no episode markers and no time gap: its 408 frames are read as one episode" in said
    assert "2 messages on /joint_states repeat the stamp" in said and "never changes" in said
    assert read_prior(write_state_episodes(tmp_path / "ok", episodes(3), ["a"] * 3, NAMES, 0.1)).notes == []

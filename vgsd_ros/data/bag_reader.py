"""Prior data from rosbag2 bags: observations split into episodes, labels kept apart.

Any rosbag2 bag (MCAP or sqlite3) read with rosbags; no ROS install needed. Observations come
from one topic holding JointState (state priors) or Image/CompressedImage (video priors); other
topics are ignored. Episodes start at each message on the ``episode`` topic; a bag without markers
is split on time gaps, or is one episode.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from msg_adapters import JointSelector, any_image_to_array
from msg_adapters.types import default_typestore
from vgsd_ros.data.write_order import first_backwards

JOINT_STATE = "sensor_msgs/msg/JointState"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = ("sensor_msgs/msg/Image", COMPRESSED_IMAGE)
MARKER_TYPE = "std_msgs/msg/String"


@dataclass
class PriorData:
    """Episodes of observations (T_i × D arrays, or T_i × H × W × 3 frames) and, apart, labels.

    Training reads ``episodes`` only; ``labels`` (the marker texts) serve evaluation.
    """

    episodes: list[np.ndarray]
    labels: list[str | None]
    kind: str  # "state", "image", or "features" (video through an encoder: data/feature_cache.py)
    joint_names: tuple[str, ...] = ()
    stamps_ns: list[np.ndarray] = field(default_factory=list)
    frame_size: tuple[int, int] | None = None  # (height, width) of a video's frames
    # what was read but looks unlike a prior of behaviours (one long episode, no motion, repeated
    # stamps): said to the user, not refused
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def num_frames(self) -> int:
        return sum(len(e) for e in self.episodes)

    def mapped(self, fn: Callable[[np.ndarray], np.ndarray]) -> "PriorData":
        """The same episodes, each passed through ``fn`` (frames → observations)."""
        return replace(self, episodes=[fn(e) for e in self.episodes])

    def mapped_each(self, fns: Sequence[Callable[[np.ndarray], np.ndarray]]) -> "PriorData":
        """The same episodes, each through its own function of ``fns`` (one per episode)."""
        if len(fns) != len(self.episodes):
            raise ValueError(f"expected one function per episode ({len(self.episodes)}), got {len(fns)}")
        return replace(self, episodes=[fn(e) for fn, e in zip(fns, self.episodes)])


def _match_topic(wanted: str, topics: Sequence[str], what: str, path_desc: str) -> str | None:
    """The bag topic for a relative name: exact ``/name`` first, then a unique namespaced match."""
    name = wanted.lstrip("/")
    if "/" + name in topics:
        return "/" + name
    hits = [t for t in topics if t.endswith("/" + name)]
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise ValueError(f"{path_desc}: {what} topic {wanted!r} is ambiguous, matches {hits}; give the full name")
    return None


def _split_on_gaps(stamps: np.ndarray, gap_s: float | None) -> list[slice]:
    if len(stamps) < 2:
        return [slice(0, len(stamps))]
    dt = np.diff(stamps)
    threshold = gap_s * 1e9 if gap_s is not None else 5.0 * float(np.median(dt))
    cuts = np.flatnonzero(dt > threshold) + 1
    bounds = np.concatenate([[0], cuts, [len(stamps)]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def place_markers(frame_times: Sequence[int], markers: Sequence[tuple[int, str]]) -> list[tuple[int, str]]:
    """Markers as ``split_episodes`` takes them, (index of the first frame after the marker,
    label), from when each was published: ``markers`` are (publication time, label) and
    ``frame_times`` the frames' publication times, in the order they arrived (one publisher's
    order). Markers and frames come on different topics, and a subscriber that falls behind
    does not take them in the order they were sent."""
    times = np.asarray(frame_times, dtype=np.int64)
    return [(int(np.searchsorted(times, t, side="left")), label) for t, label in sorted(markers, key=lambda m: m[0])]


def split_episodes(
    frames: Sequence[np.ndarray],
    stamps: Sequence[int],
    marks: Sequence[tuple[int, str]],
    gap_s: float | None = None,
    min_length: int = 2,
) -> list[tuple[np.ndarray, str | None, np.ndarray]]:
    """Cut a stream of frames into (frames, label, stamps) episodes.

    ``marks`` are (index of the first frame after the marker, label). Frames before the first
    marker form an unlabelled episode; without markers the stream is split on time gaps.
    """
    stamp_arr = np.asarray(stamps, dtype=np.int64)
    if marks:
        starts = [(0, None), *marks] if marks[0][0] > 0 else list(marks)
        ends = [s for s, _ in starts[1:]] + [len(frames)]
        segments = [(slice(s, e), label) for (s, label), e in zip(starts, ends)]
    else:
        segments = [(s, None) for s in _split_on_gaps(stamp_arr, gap_s)]
    return [
        (np.stack(frames[seg]), label, stamp_arr[seg]) for seg, label in segments if seg.stop - seg.start >= min_length
    ]


def open_bag(path: Path):
    """An open rosbags AnyReader of the bag at ``path``, or a ValueError naming it."""
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise ValueError(f"bag {path}: no such file or directory")
    try:
        reader = AnyReader([path], default_typestore=default_typestore())
        reader.open()
    except Exception as exc:  # rosbags raises several types for unreadable bags
        raise ValueError(f"bag {path}: not a readable rosbag2 bag ({exc})") from exc
    return reader


def _observation_topic(topics: dict[str, str], topic: str, path: Path) -> tuple[str, str]:
    """The bag's topic for ``topic`` and its kind of observation, "state" or "image"."""
    obs_topic = _match_topic(topic, list(topics), "observation", f"bag {path}")
    if obs_topic is None:
        raise ValueError(f"bag {path}: no observation topic {topic!r}; topics are {sorted(topics)}")
    msgtype = topics[obs_topic]
    if msgtype == JOINT_STATE:
        return obs_topic, "state"
    if msgtype in IMAGE_TYPES:
        return obs_topic, "image"
    raise ValueError(f"bag {path}: topic {obs_topic} holds {msgtype}; expected {JOINT_STATE} or one of {IMAGE_TYPES}")


def bag_messages(reader, connections, path: Path):
    """``reader.messages`` where a damaged file (a torn chunk, a bad index) is a ValueError
    naming the bag and how far reading got; so is a file that ends, without an error, short of
    the messages its metadata lists (lost chunks or rows)."""
    count = 0
    try:
        for item in reader.messages(connections=connections):
            yield item
            count += 1
    except Exception as exc:  # rosbags and its storage plugins raise many types for damaged files
        raise ValueError(f"bag {path}: damaged after {count} messages ({type(exc).__name__}: {exc})") from None
    listed = sum(c.msgcount for c in connections)
    if count < listed:
        raise ValueError(
            f"bag {path}: damaged after {count} messages: its metadata lists {listed} on these topics, the rest "
            "could not be read"
        )


def has_topic(path: str | Path, topic: str) -> bool:
    """Whether the bag at ``path`` has ``topic`` (exact, or one namespaced match); metadata only."""
    path = Path(path)
    reader = open_bag(path)
    try:
        return _match_topic(topic, [c.topic for c in reader.connections], "topic", f"bag {path}") is not None
    finally:
        reader.close()


def observation_kind(path: str | Path, topic: str) -> str:
    """Whether ``topic`` of the bag at ``path`` holds "state" or "image" observations (its
    metadata only: no message is read)."""
    path = Path(path)
    reader = open_bag(path)
    try:
        return _observation_topic({c.topic: c.msgtype for c in reader.connections}, topic, path)[1]
    finally:
        reader.close()


#: the IJG's standard luminance quantisation table (JPEG Annex K), from which a quality is derived
_JPEG_LUMINANCE = np.array(
    [
        16,
        11,
        10,
        16,
        24,
        40,
        51,
        61,
        12,
        12,
        14,
        19,
        26,
        58,
        60,
        55,
        14,
        13,
        16,
        24,
        40,
        57,
        69,
        56,
        14,
        17,
        22,
        29,
        51,
        87,
        80,
        62,
        18,
        22,
        37,
        56,
        68,
        109,
        103,
        77,
        24,
        35,
        55,
        64,
        81,
        104,
        113,
        92,
        49,
        64,
        78,
        87,
        103,
        121,
        120,
        101,
        72,
        92,
        95,
        98,
        112,
        100,
        103,
        99,
    ]
)


def jpeg_quality(data: bytes) -> int:
    """The IJG quality (1–100) a JPEG was written with, from its luminance quantisation table."""
    import io

    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        table = np.sort(np.asarray(im.quantization[0]))  # zig-zag or raster order: compare as sorted values
    best, error = 90, np.inf
    for q in range(1, 101):
        scale = 5000 / q if q < 50 else 200 - 2 * q
        expected = np.sort(np.clip(np.floor((_JPEG_LUMINANCE * scale + 50) / 100), 1, 255))
        e = np.abs(expected - table).sum()
        if e < error:
            best, error = q, e
    return best


def frame_codec(path: str | Path, topic: str) -> str:
    """How the frames of ``topic`` in the bag at ``path`` were coded, from its first message:
    ``jpeg:Q`` (JPEG CompressedImage of quality Q) or "" (raw Image, or PNG: lossless)."""
    path = Path(path)
    reader = open_bag(path)
    try:
        obs_topic, kind = _observation_topic({c.topic: c.msgtype for c in reader.connections}, topic, path)
        connections = [c for c in reader.connections if c.topic == obs_topic]
        if kind != "image" or connections[0].msgtype != COMPRESSED_IMAGE:
            return ""
        for conn, _, raw in bag_messages(reader, connections, path):
            msg = reader.deserialize(raw, conn.msgtype)
            if "jpeg" in msg.format or "jpg" in msg.format:
                return f"jpeg:{jpeg_quality(bytes(msg.data))}"
            return ""
        return ""
    finally:
        reader.close()


def read_prior(
    paths: str | Path | Sequence[str | Path],
    *,
    topic: str = "joint_states",
    joint_names: Sequence[str] | None = None,
    marker_topic: str = "episode",
    gap_s: float | None = None,
    image_size: tuple[int, int] | None = None,
    min_length: int = 2,
) -> PriorData:
    """Read prior episodes from one or more bags.

    ``joint_names`` selects and orders JointState joints (default: the first message's names).
    ``gap_s`` splits marker-less bags where consecutive stamps are further apart (default: five
    times the median period). Episodes shorter than ``min_length`` are dropped.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("prior: expected at least one bag path")
    episodes: list[np.ndarray] = []
    labels: list[str | None] = []
    stamps_out: list[np.ndarray] = []
    notes: list[str] = []
    kind = None
    names: tuple[str, ...] = tuple(joint_names) if joint_names else ()
    for path in paths:
        reader = open_bag(path)
        try:
            topics = {c.topic: c.msgtype for c in reader.connections}
            obs_topic, this_kind = _observation_topic(topics, topic, path)
            if kind is not None and this_kind != kind:
                raise ValueError(f"bag {path}: holds {this_kind} observations, earlier bags {kind}")
            kind = this_kind
            marker = _match_topic(marker_topic, list(topics), "marker", f"bag {path}")
            if marker is not None and topics[marker] != MARKER_TYPE:
                # markers of another type would be skipped without a word, and every episode
                # of the bag read as one
                raise ValueError(
                    f"bag {path}: episode marker topic {marker} holds {topics[marker]}; expected {MARKER_TYPE} "
                    "(the task name of each episode)"
                )
            wanted = [c for c in reader.connections if c.topic in (obs_topic, marker)]
            selector = JointSelector(names) if names else None
            frames: list[np.ndarray] = []
            stamps: list[int] = []
            marks: list[tuple[int, str]] = []  # (index of the next frame, label)
            for conn, t_ns, raw in bag_messages(reader, wanted, path):
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # rosbags raises its own error types for bad CDR
                    raise ValueError(
                        f"bag {path}: {conn.topic} at t={t_ns} ns: a message that does not decode as "
                        f"{conn.msgtype} ({type(exc).__name__}: {exc})"
                    ) from None
                if conn.topic == marker:
                    marks.append((len(frames), str(msg.data)))
                    continue
                if kind == "state":
                    if selector is None:
                        names = tuple(msg.name)
                        selector = JointSelector(names)
                    try:
                        frames.append(selector(msg))
                    except ValueError as exc:
                        raise ValueError(f"bag {path}: {obs_topic} at t={t_ns} ns: {exc}") from exc
                else:
                    try:
                        frames.append(np.array(any_image_to_array(msg, expected_size=image_size)))
                    except ValueError as exc:
                        raise ValueError(f"bag {path}: {obs_topic} at t={t_ns} ns: {exc}") from exc
                    if image_size is None:
                        image_size = frames[-1].shape[:2]
                stamps.append(t_ns)
        finally:
            reader.close()
        if not frames:
            raise ValueError(f"bag {path}: topic {obs_topic} holds no messages")
        backwards = first_backwards(path, {obs_topic} | ({marker} if marker else set()))
        if backwards is not None:
            raise ValueError(
                f"bag {path}: {backwards}; read in time order its episodes would come out merged and "
                "reordered. Re-record it, or rewrite its stamps so that each topic's time goes forward"
            )
        split = split_episodes(frames, stamps, marks, gap_s, min_length)
        notes += _notes_on(path, obs_topic, kind, frames, stamps, marks, split)
        for frames_ep, label, stamps_ep in split:
            episodes.append(frames_ep)
            labels.append(label)
            stamps_out.append(stamps_ep)
    if not episodes:
        raise ValueError(f"prior {', '.join(map(str, paths))}: no episode of at least {min_length} frames")
    frame_size = tuple(int(v) for v in episodes[0].shape[1:3]) if kind == "image" else None
    return PriorData(
        episodes=episodes,
        labels=labels,
        kind=kind,
        joint_names=names,
        stamps_ns=stamps_out,
        frame_size=frame_size,
        notes=notes,
    )


def _notes_on(
    path: Path, topic: str, kind: str, frames: list, stamps: list[int], marks: list, split: list
) -> list[str]:
    """What a user should hear about a bag that reads, but unlike a prior of behaviours."""
    notes = []
    if not marks and len(split) == 1 and len(frames) > 100:
        notes.append(
            f"bag {path}: no episode markers and no time gap: its {len(frames)} frames are read as one episode "
            "(publish a std_msgs/String on 'episode' before each one, or leave a gap between them)"
        )
    repeats = int(np.sum(np.diff(np.asarray(stamps, dtype=np.int64)) == 0))
    if repeats:
        notes.append(f"bag {path}: {repeats} messages on {topic} repeat the stamp of the one before")
    if kind == "state" and np.ptp(np.stack(frames), axis=0).max() == 0:
        notes.append(f"bag {path}: {topic} never changes: the prior shows no motion to learn skills from")
    return notes

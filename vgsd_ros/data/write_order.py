"""The order a rosbag2 bag's messages were written in, which its readers do not show.

rosbags' readers (as ``ros2 bag play``) yield messages sorted by log time, so a bag whose clock
went backwards while recording (a simulator restarted under ``use_sim_time``, a writer stamping
out of order) reads as if its messages had been recorded in another order: episodes cut by their
markers or by time gaps come out merged and reversed. Only the storage keeps the write order:
sqlite3's message ids and the sequence of an MCAP file's message records.
"""

from __future__ import annotations

import sqlite3
import struct
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_FOOTER, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 0x02, 0x04, 0x05, 0x06, 0x0F


@dataclass(frozen=True)
class Backwards:
    """A message written after another of its topic but stamped earlier."""

    topic: str
    index: int  # the message's place among its topic's messages, in write order
    stamp_ns: int
    previous_ns: int

    def __str__(self) -> str:
        return (
            f"time goes backwards on {self.topic}: its message {self.index} (t={self.stamp_ns} ns) was written "
            f"after one at t={self.previous_ns} ns"
        )


def storage_files(bag: Path) -> tuple[str, list[Path]]:
    """The bag's storage identifier and its files, in recording order (from metadata.yaml)."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info["storage_identifier"], [bag / p for p in info["relative_file_paths"]]


def _file_bytes(path: Path) -> bytes:
    """A storage file's bytes, decompressed where the bag compresses whole files (``*.zstd``)."""
    if path.suffix != ".zstd":
        return path.read_bytes()
    import zstandard

    with path.open("rb") as f:
        return zstandard.ZstdDecompressor().stream_reader(f).read()


def written_stamps(bag: str | Path) -> Iterator[tuple[str, int]]:
    """(topic, log time) of every message of the bag, in the order they were written."""
    storage, files = storage_files(Path(bag))
    stamps = _sqlite3_stamps if storage == "sqlite3" else _mcap_stamps
    for path in files:
        yield from stamps(path)


def first_backwards(bag: str | Path, topics: set[str]) -> Backwards | None:
    """The first message on one of ``topics`` stamped earlier than the one its topic wrote
    before it (equal stamps are in order), or None where each topic's time only goes forward."""
    last: dict[str, int] = {}
    count: dict[str, int] = {}
    for topic, t in written_stamps(bag):
        if topic not in topics:
            continue
        if t < last.get(topic, t):
            return Backwards(topic, count[topic], t, last[topic])
        last[topic], count[topic] = t, count.get(topic, 0) + 1
    return None


def _sqlite3_stamps(path: Path) -> Iterator[tuple[str, int]]:
    if path.suffix == ".zstd":  # sqlite reads files only: a decompressed copy
        with tempfile.TemporaryDirectory() as tmp:
            plain = Path(tmp) / path.stem
            plain.write_bytes(_file_bytes(path))
            yield from _sqlite3_stamps(plain)
        return
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        yield from db.execute(
            "SELECT topics.name, messages.timestamp FROM messages "
            "JOIN topics ON messages.topic_id = topics.id ORDER BY messages.id"
        )
    finally:
        db.close()


def _records(buf: bytes | memoryview) -> Iterator[tuple[int, memoryview]]:
    """(opcode, content) of the MCAP records in ``buf``, in file order."""
    view, pos = memoryview(buf), 0
    while pos + 9 <= len(view):
        op, length = struct.unpack_from("<BQ", view, pos)
        pos += 9
        if pos + length > len(view):
            raise ValueError(f"an MCAP record runs past the end ({length} bytes at offset {pos})")
        yield op, view[pos : pos + length]
        pos += length


def _string(view: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", view, pos)
    return bytes(view[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def _decompress(compression: str, data: memoryview, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(bytes(data))
    raise ValueError(f"an MCAP chunk compressed with {compression!r}; expected zstd, lz4 or none")


def _mcap_stamps(path: Path) -> Iterator[tuple[str, int]]:
    data = _file_bytes(path)
    if not data.startswith(MCAP_MAGIC):
        raise ValueError(f"{path}: not an MCAP file")
    channels: dict[int, str] = {}

    def walk(buf: bytes | memoryview) -> Iterator[tuple[str, int]]:
        for op, rec in _records(buf):
            if op == _OP_CHANNEL:
                (cid,) = struct.unpack_from("<H", rec, 0)
                channels[cid] = _string(rec, 4)[0]
            elif op == _OP_MESSAGE:
                cid, _seq, log_time = struct.unpack_from("<HIQ", rec, 0)
                yield channels.get(cid, ""), log_time
            elif op == _OP_CHUNK:
                _start, _end, size, _crc = struct.unpack_from("<QQQI", rec, 0)
                compression, pos = _string(rec, 28)
                (n,) = struct.unpack_from("<Q", rec, pos)
                yield from walk(_decompress(compression, rec[pos + 8 : pos + 8 + n], size))
            elif op in (_OP_DATA_END, _OP_FOOTER):
                return  # the summary after it repeats channels and indexes, no messages

    yield from walk(memoryview(data)[len(MCAP_MAGIC) :])

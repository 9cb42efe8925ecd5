"""Writing rosbag2 bags (MCAP by default, sqlite3 on request) with rosbags."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from msg_adapters.types import MessageTypes, default_typestore, rosbags_types

STORAGES = ("mcap", "sqlite3")


class BagWriter:
    """A rosbag2 writer keyed by topic: ``write(topic, msg, t_ns)`` adds connections as needed.

    Use as a context manager; the bag is complete (metadata written) when it closes.
    """

    def __init__(self, path: str | Path, storage: str = "mcap") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        if storage not in STORAGES:
            raise ValueError(f"storage: expected one of {STORAGES}, got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag: {self.path} exists already; choose a new output path")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.typestore = default_typestore()
        self.types: MessageTypes = rosbags_types(self.typestore)
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self._connections: dict[str, Any] = {}

    def __enter__(self) -> "BagWriter":
        self._writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self._writer.close()

    def write(self, topic: str, msg: Any, t_ns: int) -> None:
        """Serialise a rosbags message and write it."""
        self.write_raw(topic, msg.__msgtype__, self.typestore.serialize_cdr(msg, msg.__msgtype__), t_ns)

    def write_raw(self, topic: str, msgtype: str, raw: bytes, t_ns: int) -> None:
        """Write CDR bytes as they come off the wire (an rclpy ``raw=True`` subscription)."""
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._connections[topic] = conn
        self._writer.write(conn, int(t_ns), raw)

"""builtin_interfaces/Time ⇄ integer nanoseconds and float seconds."""

from __future__ import annotations

from typing import Any

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """Nanoseconds of a Time message (rclpy or rosbags)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_to_sec(stamp: Any) -> float:
    return stamp_to_ns(stamp) / NS_PER_S


def ns_to_stamp(ns: int, time_cls: type) -> Any:
    """A Time message of class ``time_cls`` for ``ns`` nanoseconds (``ns`` must be ≥ 0)."""
    if ns < 0:
        raise ValueError(f"stamp: expected a non-negative time, got {ns} ns")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return time_cls(sec=sec, nanosec=nanosec)

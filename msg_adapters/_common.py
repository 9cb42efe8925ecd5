"""Helpers shared by the adapters: telling rclpy messages from rosbags dataclasses."""

from __future__ import annotations

import array
from typing import Any

import numpy as np


def is_rosbags_type(msg_or_cls: Any) -> bool:
    """True for rosbags' message dataclasses (they carry ``__msgtype__``), False for rclpy ones."""
    return hasattr(msg_or_cls, "__msgtype__")


def to_sequence_field(values: np.ndarray, typecode: str, rosbags: bool) -> Any:
    """Pack a contiguous numpy array for a ``sequence<...>`` field with one memory copy.

    rclpy's generated setters accept ``array.array`` without the per-element checks they run on
    other sequences; ``frombytes`` fills it with a single memcpy. rosbags wants numpy arrays.
    """
    values = np.ascontiguousarray(values)
    if rosbags:
        return values
    packed = array.array(typecode)
    packed.frombytes(memoryview(values).cast("B"))
    return packed


def field_as_array(values: Any, dtype: np.dtype | type) -> np.ndarray:
    """A zero-copy numpy view of a sequence field (array.array, bytes, numpy) where possible."""
    if isinstance(values, np.ndarray):
        return values.astype(dtype, copy=False)
    if isinstance(values, (array.array, bytes, bytearray, memoryview)):
        return np.frombuffer(values, dtype=dtype)
    return np.asarray(values, dtype=dtype)


def require_finite(values: np.ndarray, field: str) -> None:
    """Raise a ValueError naming ``field`` if it holds NaN or infinity."""
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise ValueError(f"{field}: expected finite values, got {values[bad]!r} at index {bad}")

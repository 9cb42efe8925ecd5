"""JointState and Float64MultiArray ⇄ numpy, with joint selection by name."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from msg_adapters._common import field_as_array, require_finite, to_sequence_field
from msg_adapters.types import MessageTypes, make_header


class JointSelector:
    """Pick named joints out of JointState messages, in a fixed order, whatever order they come in.

    The index map is computed once per distinct ``name`` list and reused, so the steady state is
    one fancy-indexing copy per message.
    """

    def __init__(self, joint_names: Sequence[str], field: str = "position") -> None:
        if field not in ("position", "velocity", "effort"):
            raise ValueError(f"field: expected position, velocity or effort, got {field!r}")
        self.joint_names = tuple(joint_names)
        self.field = field
        self._last_names: tuple[str, ...] | None = None
        self._index: np.ndarray | None = None

    def _index_for(self, names: tuple[str, ...]) -> np.ndarray:
        if names != self._last_names:
            where = {n: i for i, n in enumerate(names)}
            missing = [n for n in self.joint_names if n not in where]
            if missing:
                raise ValueError(
                    f"name: expected joints {list(self.joint_names)}, missing {missing} (got {list(names)})"
                )
            self._index = np.array([where[n] for n in self.joint_names], dtype=np.intp)
            self._last_names = names
        return self._index

    def __call__(self, msg: Any) -> np.ndarray:
        index = self._index_for(tuple(msg.name))
        values = field_as_array(getattr(msg, self.field), np.float64)
        if values.size != len(msg.name):
            raise ValueError(f"{self.field}: expected {len(msg.name)} values (one per name), got {values.size}")
        out = values[index]
        require_finite(out, self.field)
        return out


def joint_state_to_array(msg: Any, joint_names: Sequence[str], field: str = "position") -> np.ndarray:
    """Values of ``joint_names`` (in that order) from one JointState."""
    return JointSelector(joint_names, field)(msg)


def array_to_joint_state(
    joint_names: Sequence[str],
    position: np.ndarray,
    types: MessageTypes,
    *,
    velocity: np.ndarray | None = None,
    stamp_ns: int = 0,
    frame_id: str = "",
) -> Any:
    position = np.asarray(position, dtype=np.float64).reshape(-1)
    if position.size != len(joint_names):
        raise ValueError(f"position: expected {len(joint_names)} values, got {position.size}")
    vel = np.zeros(0) if velocity is None else np.asarray(velocity, dtype=np.float64).reshape(-1)
    return types.JointState(
        header=make_header(types, stamp_ns, frame_id),
        name=list(joint_names),
        position=to_sequence_field(position, "d", types.rosbags),
        velocity=to_sequence_field(vel, "d", types.rosbags),
        effort=to_sequence_field(np.zeros(0), "d", types.rosbags),
    )


def float64_multiarray_to_array(msg: Any, expected_len: int | None = None, name: str = "data") -> np.ndarray:
    """The data of a Float64MultiArray as a flat array, checked for length and NaN."""
    data = field_as_array(msg.data, np.float64)
    if expected_len is not None and data.size != expected_len:
        raise ValueError(f"{name}: expected {expected_len} values, got {data.size}")
    require_finite(data, name)
    return data


def array_to_float64_multiarray(values: np.ndarray, types: MessageTypes) -> Any:
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    layout = types.MultiArrayLayout(
        dim=[types.MultiArrayDimension(label="data", size=values.size, stride=values.size)],
        data_offset=0,
    )
    return types.Float64MultiArray(layout=layout, data=to_sequence_field(values, "d", types.rosbags))

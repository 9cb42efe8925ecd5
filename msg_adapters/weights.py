"""Network weights as a std_msgs/UInt8MultiArray: named arrays travel over DDS as data, never as code.

The layout's first dimension names the format (``WEIGHTS_FORMAT``; its ``size`` the number of
arrays, its ``stride`` the bytes in all); each further dimension is one array: ``label``
``name|dtype|d0,d1,...``, ``size`` its bytes, ``stride`` its byte offset in ``data``. Arrays are
little-endian float32, float64 or int64. A receiver gives the names, shapes and dtypes it expects
and gets a clear error for anything else, so a policy never loads weights of another network.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from msg_adapters._common import field_as_array, to_sequence_field
from msg_adapters.types import MessageTypes

WEIGHTS_FORMAT = "vgsd_weights/1"
DTYPES = {"float32": np.dtype("<f4"), "float64": np.dtype("<f8"), "int64": np.dtype("<i8")}

#: name → (shape, dtype name) that a receiver expects
WeightsSpec = Mapping[str, tuple[tuple[int, ...], str]]


def weights_spec(weights: Mapping[str, np.ndarray]) -> dict[str, tuple[tuple[int, ...], str]]:
    """The names, shapes and dtypes of ``weights`` (what ``weights_from_msg`` checks against)."""
    return {name: (tuple(a.shape), np.asarray(a).dtype.name) for name, a in weights.items()}


def weights_to_msg(weights: Mapping[str, np.ndarray], types: MessageTypes) -> Any:
    """A UInt8MultiArray holding ``weights`` (name → array), in this module's layout."""
    dims, chunks, offset = [], [], 0
    for name, array in weights.items():
        array = np.asarray(array)
        if "|" in name or not name:
            raise ValueError(f"weights: array names must be non-empty and hold no '|', got {name!r}")
        if array.dtype.name not in DTYPES:
            raise ValueError(f"weights: {name} is {array.dtype}; expected one of {', '.join(DTYPES)}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"weights: {name} holds non-finite values")
        raw = np.ascontiguousarray(array, dtype=DTYPES[array.dtype.name]).tobytes()
        shape = ",".join(str(n) for n in array.shape)
        dims.append(types.MultiArrayDimension(label=f"{name}|{array.dtype.name}|{shape}", size=len(raw), stride=offset))
        chunks.append(raw)
        offset += len(raw)
    head = types.MultiArrayDimension(label=WEIGHTS_FORMAT, size=len(dims), stride=offset)
    data = np.frombuffer(b"".join(chunks), dtype=np.uint8)
    return types.UInt8MultiArray(
        layout=types.MultiArrayLayout(dim=[head, *dims], data_offset=0),
        data=to_sequence_field(data, "B", types.rosbags),
    )


def weights_from_msg(msg: Any, expected: WeightsSpec | None = None) -> dict[str, np.ndarray]:
    """The named arrays of a ``weights_to_msg`` message; with ``expected``, exactly those names,
    shapes and dtypes, or a ValueError that says which differ."""
    dims = list(msg.layout.dim)
    if not dims or dims[0].label != WEIGHTS_FORMAT:
        got = dims[0].label if dims else "no layout"
        raise ValueError(f"weights message: expected format {WEIGHTS_FORMAT}, got {got!r}")
    buffer = field_as_array(msg.data, np.uint8).tobytes()
    head, dims = dims[0], dims[1:]
    if head.size != len(dims) or head.stride != len(buffer):
        raise ValueError(
            f"weights message: its layout promises {head.size} arrays in {head.stride} bytes, "
            f"holds {len(dims)} in {len(buffer)}"
        )
    out: dict[str, np.ndarray] = {}
    for d in dims:
        try:
            name, dtype, shape_text = d.label.split("|")
            shape = tuple(int(n) for n in shape_text.split(",")) if shape_text else ()
            dt = DTYPES[dtype]
        except (ValueError, KeyError):
            raise ValueError(f"weights message: unreadable array label {d.label!r}") from None
        if d.size != int(np.prod(shape, dtype=np.int64)) * dt.itemsize or d.stride + d.size > len(buffer):
            raise ValueError(f"weights message: {name} does not fit its {d.size} bytes at {d.stride}")
        out[name] = np.frombuffer(buffer, dtype=dt, count=d.size // dt.itemsize, offset=d.stride).reshape(shape).copy()
    if expected is not None:
        got = weights_spec(out)
        want = {k: (tuple(s), t) for k, (s, t) in expected.items()}
        if got != want:
            missing = sorted(set(want) - set(got))
            extra = sorted(set(got) - set(want))
            wrong = sorted(k for k in set(want) & set(got) if want[k] != got[k])
            details = "; ".join(
                part
                for part in (
                    f"missing {missing}" if missing else "",
                    f"unexpected {extra}" if extra else "",
                    ", ".join(f"{k} is {got[k]}, expected {want[k]}" for k in wrong),
                )
                if part
            )
            raise ValueError(f"weights message: not the expected network ({details})")
    return out

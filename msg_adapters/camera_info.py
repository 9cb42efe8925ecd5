"""sensor_msgs/CameraInfo from a pinhole camera's vertical field of view, and back to K."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from msg_adapters._common import field_as_array, to_sequence_field
from msg_adapters.types import MessageTypes, make_header


def intrinsics_from_fovy(width: int, height: int, fovy_deg: float) -> np.ndarray:
    """3×3 K of a camera with square pixels, as MuJoCo renders it (``fovy`` is vertical)."""
    if width <= 0 or height <= 0 or not 0 < fovy_deg < 180:
        raise ValueError(f"camera: expected positive size and 0 < fovy < 180, got {width}x{height}, {fovy_deg}")
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def camera_info_from_intrinsics(
    k: np.ndarray,
    width: int,
    height: int,
    types: MessageTypes,
    *,
    stamp_ns: int = 0,
    frame_id: str = "camera",
) -> Any:
    """A distortion-free CameraInfo (plumb_bob, zero D, identity R, P = [K | 0])."""
    k = np.asarray(k, dtype=np.float64).reshape(3, 3)
    p = np.zeros((3, 4))
    p[:, :3] = k
    return types.CameraInfo(
        header=make_header(types, stamp_ns, frame_id),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=to_sequence_field(np.zeros(5), "d", types.rosbags),
        k=k.reshape(-1).copy(),
        r=np.eye(3).reshape(-1),
        p=p.reshape(-1),
        binning_x=0,
        binning_y=0,
        roi=types.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def camera_info_to_intrinsics(msg: Any) -> np.ndarray:
    """The 3×3 K of a CameraInfo."""
    k = field_as_array(msg.k, np.float64)
    if k.size != 9:
        raise ValueError(f"k: expected 9 values, got {k.size}")
    return k.reshape(3, 3).copy()

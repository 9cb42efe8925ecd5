"""sensor_msgs/Image and CompressedImage ⇄ numpy (H×W×C uint8), in a few memory copies."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from msg_adapters._common import field_as_array, to_sequence_field
from msg_adapters.types import MessageTypes, make_header

#: channels of each supported 8-bit encoding
CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}


@lru_cache(maxsize=None)
def _to_rgb_code(encoding: str) -> int:
    import cv2

    return {
        "bgr8": cv2.COLOR_BGR2RGB,
        "rgba8": cv2.COLOR_RGBA2RGB,
        "bgra8": cv2.COLOR_BGRA2RGB,
        "mono8": cv2.COLOR_GRAY2RGB,
    }[encoding]


def _channels(encoding: str, field: str = "encoding") -> int:
    try:
        return CHANNELS[encoding]
    except KeyError:
        raise ValueError(f"{field}: expected one of {sorted(CHANNELS)}, got {encoding!r}") from None


def image_to_array(
    msg: Any,
    *,
    to_rgb: bool = True,
    expected_size: tuple[int, int] | None = None,
) -> np.ndarray:
    """View an Image as an array: H×W×3 RGB when ``to_rgb`` (default), else its own layout.

    rgb8 (and any encoding with ``to_rgb=False``) comes back as a read-only view of the message's
    buffer, row padding (``step`` > width × channels) stripped without a copy; other encodings
    cost one copy. ``expected_size`` is (height, width).
    """
    encoding = str(msg.encoding)
    channels = _channels(encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if expected_size is not None and (height, width) != tuple(expected_size):
        raise ValueError(
            f"image size: expected {expected_size[0]}x{expected_size[1]} (height x width), got {height}x{width}"
        )
    row = width * channels
    if step < row:
        raise ValueError(f"step: expected at least {row} (width {width} x {channels} channels), got {step}")
    data = field_as_array(msg.data, np.uint8)
    if data.size != step * height:
        raise ValueError(f"data: expected {step * height} bytes (step {step} x height {height}), got {data.size}")
    arr = data.reshape(height, step)[:, :row].reshape(height, width, channels)
    if not to_rgb or encoding == "rgb8":
        return arr
    import cv2  # its SIMD channel shuffles are several times faster than numpy's strided copies

    return cv2.cvtColor(arr, _to_rgb_code(encoding))


def array_to_image(
    arr: np.ndarray,
    types: MessageTypes,
    *,
    encoding: str = "rgb8",
    stamp_ns: int = 0,
    frame_id: str = "camera",
) -> Any:
    """An Image of ``encoding`` holding ``arr`` (H×W×C, or H×W for mono8), with one copy."""
    channels = _channels(encoding)
    arr = np.asarray(arr)
    if arr.dtype != np.uint8:
        raise ValueError(f"image array: expected dtype uint8, got {arr.dtype}")
    if arr.ndim == 2 and channels == 1:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] != channels:
        raise ValueError(f"image array: expected shape (H, W, {channels}) for {encoding}, got {arr.shape}")
    height, width = arr.shape[:2]
    return types.Image(
        header=make_header(types, stamp_ns, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=width * channels,
        data=to_sequence_field(arr.reshape(-1), "B", types.rosbags),
    )


def compressed_to_array(msg: Any, *, expected_size: tuple[int, int] | None = None) -> np.ndarray:
    """Decode a png/jpeg CompressedImage to H×W×3 RGB.

    OpenCV decodes to BGR whatever ``format`` says (image_transport compresses colour images as
    bgr8), so the channels are reversed once here.
    """
    import cv2

    fmt = str(msg.format).lower()
    if fmt and not any(k in fmt for k in ("png", "jpeg", "jpg")):
        raise ValueError(f"format: expected a png or jpeg CompressedImage, got {msg.format!r}")
    buf = field_as_array(msg.data, np.uint8)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if bgr is None:
        raise ValueError(f"data: could not decode {buf.size} bytes as {msg.format or 'an image'}")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    if expected_size is not None and rgb.shape[:2] != tuple(expected_size):
        raise ValueError(
            f"image size: expected {expected_size[0]}x{expected_size[1]} (height x width), "
            f"got {rgb.shape[0]}x{rgb.shape[1]}"
        )
    return rgb


def array_to_compressed(
    rgb: np.ndarray,
    types: MessageTypes,
    *,
    fmt: str = "jpeg",
    quality: int = 90,
    stamp_ns: int = 0,
    frame_id: str = "camera",
) -> Any:
    """Encode an H×W×3 RGB array as a CompressedImage in image_transport's format string."""
    import cv2

    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"image array: expected uint8 (H, W, 3) RGB, got {rgb.dtype} {rgb.shape}")
    if fmt not in ("jpeg", "png"):
        raise ValueError(f"fmt: expected 'jpeg' or 'png', got {fmt!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if fmt == "jpeg" else []
    ok, buf = cv2.imencode("." + ("jpg" if fmt == "jpeg" else "png"), rgb[:, :, ::-1], params)
    if not ok:
        raise ValueError(f"image array: OpenCV could not encode it as {fmt}")
    return types.CompressedImage(
        header=make_header(types, stamp_ns, frame_id),
        format=f"rgb8; {fmt} compressed bgr8",
        data=to_sequence_field(buf.reshape(-1), "B", types.rosbags),
    )


def any_image_to_array(msg: Any, *, expected_size: tuple[int, int] | None = None) -> np.ndarray:
    """RGB array of an Image or a CompressedImage (told apart by the ``format`` field)."""
    if hasattr(msg, "format"):
        return compressed_to_array(msg, expected_size=expected_size)
    return image_to_array(msg, expected_size=expected_size)

"""Reading panoramas: JPEG or PNG, 8- or 16-bit, grey, RGB or RGBA, any 2:1 size from 256x128 up."""

from __future__ import annotations

import hashlib
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from gprcli.errors import InputError

# Width and height may differ from 2:1 by this fraction (some cameras write 5376 x 2690, say).
ASPECT_TOLERANCE = 0.01
# Smallest panorama width (height: half of it) that still carries a room's layout; smaller input is an
# error. Readers of training data pass their own minimum (the synthetic tours may be smaller).
MIN_WIDTH = 256
# JPEG decoding at a scale of 1/2, 1/4 or 1/8 (the decoder's own downscaling of its DCT blocks) where the
# caller needs at most ``needed_width`` columns: the decoded image stays at least this many times as wide,
# so the caller's area resampling still averages 2 x 2 pixels or more, as from a 2048-wide ZInD panorama
# resized to the pipeline's 1024 (those, and anything less than 4 times as wide as needed, decode whole).
DECODE_MARGIN = 2
_REDUCED = {2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4, 8: cv2.IMREAD_REDUCED_COLOR_8}


def read_panorama(
    path: str | os.PathLike, size: tuple[int, int] | None = None, *, min_width: int = MIN_WIDTH,
    needed_width: int | None = None,
) -> np.ndarray:
    """Read an equirectangular panorama as float32 RGB in [0, 1], shape (H, W, 3).

    Args:
        path: image file.
        size: (W, H) to resize to (area interpolation), or None to keep the file's size.
        min_width: the smallest width accepted (height: half of it), checked on the file's own size.
        needed_width: the widest the caller will use the image: a JPEG at least 2 x ``DECODE_MARGIN``
            times as wide is decoded at 1/2, 1/4 or 1/8 of its size (:func:`decode_scale`), so a
            camera's 11008 x 5504 panorama costs 45 MB of floats instead of 727 MB. None: decode whole.
    Raises:
        InputError: the file is missing, unreadable, truncated, not 2:1 or smaller than ``min_width`` x
            ``min_width / 2``; the message names the file.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    data = np.fromfile(str(path), dtype=np.uint8)
    if data.size == 0:
        raise InputError(f"{path}: the file is empty")
    if not _looks_complete(data):
        raise InputError(f"{path}: the image is truncated")
    file_size = jpeg_size(data) if needed_width is not None else None
    scale = 1 if file_size is None else decode_scale(file_size[0], needed_width)
    if scale > 1:
        image = cv2.imdecode(data, _REDUCED[scale] | cv2.IMREAD_IGNORE_ORIENTATION)
        if image is not None:  # checked at the file's own size, as a whole decode would be
            _check_size(path, *file_size, min_width=min_width)
    else:
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path}: not a readable JPEG or PNG image")
    return to_rgb_float(image, path, size, min_width=0 if scale > 1 else min_width)


def decode_scale(width: int, needed_width: int) -> int:
    """The largest of 2, 4 and 8 that leaves a ``width``-wide image at least ``DECODE_MARGIN`` x
    ``needed_width`` wide; 1 if none does."""
    for scale in (8, 4, 2):
        if width // scale >= DECODE_MARGIN * needed_width:
            return scale
    return 1


# The JPEG frame headers (SOF0 to SOF15 but DHT, JPG and DAC), which carry the image's size.
_SOF = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def jpeg_size(data: np.ndarray) -> tuple[int, int] | None:
    """A JPEG's (width, height) from its frame header, without decoding it; None for anything else (PNG,
    a header not found)."""
    raw = memoryview(np.ascontiguousarray(data, dtype=np.uint8))  # the headers only are read, not copied
    if bytes(raw[:2]) != b"\xff\xd8":
        return None
    at = 2
    while at + 4 <= len(raw):
        if raw[at] != 0xFF:
            return None
        marker = raw[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:  # no length
            at += 2
            continue
        if marker in (0xD9, 0xDA):  # end of image, or the scan before any frame header
            return None
        length = int.from_bytes(raw[at + 2 : at + 4], "big")
        if marker in _SOF:
            if at + 9 > len(raw):
                return None
            height = int.from_bytes(raw[at + 5 : at + 7], "big")
            width = int.from_bytes(raw[at + 7 : at + 9], "big")
            return (width, height) if width and height else None
        at += 2 + length
    return None


def _looks_complete(data: np.ndarray) -> bool:
    """JPEG must end with EOI and PNG with IEND; OpenCV decodes a cut file silently otherwise."""
    head = data[:8].tobytes()
    if head[:2] == b"\xff\xd8":
        tail = data[-64:].tobytes()
        return b"\xff\xd9" in tail
    if head == b"\x89PNG\r\n\x1a\n":
        return data[-12:].tobytes()[4:8] == b"IEND"
    return True


def to_rgb_float(
    image: np.ndarray, name: str | os.PathLike = "image", size=None, *, min_width: int = MIN_WIDTH
) -> np.ndarray:
    """Any OpenCV-decoded image (BGR order, grey, BGRA; uint8 or uint16) -> float32 RGB (H, W, 3).

    Raises:
        InputError: not 2:1, or smaller than ``min_width`` x ``min_width / 2`` (before any resize to
            ``size``); the message starts with ``name``.
    """
    # Channels first, on the decoded integers (a quarter of the floats' memory), then one conversion: the
    # same floats as converting first, and one 2048 x 1024 float copy (25 MB) fewer.
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    elif image.shape[2] == 4:
        image = image[:, :, :3]  # BGRA: drop alpha
    elif image.shape[2] == 1:
        image = np.repeat(image, 3, axis=2)
    image = np.ascontiguousarray(image[:, :, ::-1])  # BGR -> RGB
    if image.dtype == np.uint16:
        image = image.astype(np.float32) / np.float32(65535.0)
    elif image.dtype == np.uint8:
        image = image.astype(np.float32) / np.float32(255.0)
    else:
        image = image.astype(np.float32)
    _check_size(name, image.shape[1], image.shape[0], min_width=min_width)
    if size is not None:
        image = resize_panorama(image, size)
    return np.ascontiguousarray(image, dtype=np.float32)


def _check_size(name: str | os.PathLike, w: int, h: int, *, min_width: int) -> None:
    """Raises InputError unless (w, h) is 2:1 (within ``ASPECT_TOLERANCE``) and at least ``min_width`` wide."""
    if abs(w / h - 2.0) > 2.0 * ASPECT_TOLERANCE:
        raise InputError(f"{name}: {w}x{h} is not an equirectangular panorama (width must be 2 x height)")
    if w < min_width or h < min_width // 2:
        raise InputError(f"{name}: {w}x{h} is too small (at least {min_width}x{min_width // 2} is needed)")


def resize_panorama(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize a float RGB panorama to (W, H): area averaging when shrinking, bilinear when enlarging."""
    h, w = image.shape[:2]
    if (w, h) == tuple(size):
        return image
    interp = cv2.INTER_AREA if w > size[0] else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(image), tuple(size), interpolation=interp)


def same_image(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two decoded panoramas are the same image (same shape, same pixels)."""
    return a.shape == b.shape and np.array_equal(a, b)


class PerImage:
    """Values computed from panoramas, kept for the last ``keep`` images, so that a view in many pairs is
    worked on once.

    An image that owns its pixels and is read-only (:func:`frozen`; the pipeline's decoded views are)
    cannot change, so it is known by its identity; any other image by its pixels and shape (hashing a
    1024 x 512 float image takes about 7 ms, longer than some of the values kept). Threads may share one
    (the values are computed outside its lock; two threads asking for the same new image both compute it).
    """

    def __init__(self, keep: int):
        self.keep = keep
        self._values: OrderedDict[bytes, Any] = OrderedDict()
        # The frozen images whose identity is a key of _values, kept alive so that no other takes it.
        self._frozen: dict[bytes, np.ndarray] = {}
        self._lock = threading.Lock()

    def get(self, image: np.ndarray, compute: Callable[[np.ndarray], Any]) -> Any:
        """``compute(image)``, or its kept value for the same image."""
        if _is_frozen(image):
            key = b"id" + id(image).to_bytes(8, "little")
        else:
            key = hashlib.blake2b(np.ascontiguousarray(image).tobytes(), digest_size=16).digest()
            key += repr(image.shape).encode()
        with self._lock:
            if key in self._values:
                self._values.move_to_end(key)
                return self._values[key]
        value = compute(image)
        with self._lock:
            self._values[key] = value
            if _is_frozen(image):
                self._frozen[key] = image
            while len(self._values) > self.keep:
                forgotten, _ = self._values.popitem(last=False)
                self._frozen.pop(forgotten, None)
        return value

    def clear(self) -> None:
        with self._lock:
            self._values.clear()
            self._frozen.clear()


def frozen(image: np.ndarray) -> np.ndarray:
    """``image`` made read-only (in place, and returned), so that :class:`PerImage` knows it by identity;
    an array that does not own its pixels is copied first (its owner could still change them)."""
    if not image.flags.owndata:
        image = image.copy()
    image.flags.writeable = False
    return image


def _is_frozen(image: np.ndarray) -> bool:
    return image.flags.owndata and not image.flags.writeable

"""Image payloads of ROS messages: encode for the writer, decode for the reader.

Colour images inside gaitlab are ``uint8`` arrays of shape (H, W, 3) in RGB order, or (H, W)
for a grayscale (``mono8``) camera. Depth images are ``uint16`` arrays of shape (H, W) in
millimetres, 0 meaning "no reading".

Decoding avoids copies where it can: raw ``rgb8``, ``mono8`` and little-endian ``16UC1`` images
come back as read-only views into the message buffer (decoding speed: docs/measurements.md).
Compressed payloads are decoded with OpenCV.

The ``compressedDepth`` transport (ROS image_transport_plugins) stores a 12-byte configuration
header — an ``int32`` format enum and two ``float32`` depth-quantisation parameters — followed by
a PNG: a 16-bit PNG of the millimetres for ``16UC1``, or for ``32FC1`` a 16-bit PNG of quantised
inverse depth, ``depth_m = a / (q - b)`` with ``(a, b)`` the two parameters and ``q = 0`` meaning
no reading.
"""

from __future__ import annotations

import struct
from typing import Any

import cv2
import numpy as np

from gaitlab.errors import BagError, InputError

JPEG_QUALITY = 80
"""JPEG quality of compressed colour (size and encoding time: docs/measurements.md)."""
PNG_LEVEL = 1
"""zlib level of compressedDepth PNGs: the fastest; higher levels cost many times the time for
a few per cent less size (docs/measurements.md)."""

COLOR_JPEG_FORMAT = "rgb8; jpeg compressed bgr8"
DEPTH_PNG_FORMAT = "16UC1; compressedDepth png"
_DEPTH_HEADER = struct.Struct("<iff")
_DEPTH_FORMAT_INV_DEPTH = 0  # compressedDepth's first enum value, written by its ROS1 encoder
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8"

COLOR_ENCODINGS = ("rgb8", "bgr8", "mono8", "rgba8", "bgra8")
DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")


# --- encoding ------------------------------------------------------------------------------


def check_color(image: np.ndarray, /, *, what: str = "colour image") -> np.ndarray:
    """Return ``image`` as a C-contiguous uint8 (H, W, 3) array or raise :class:`InputError`."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(
            f"{what} must be uint8 with shape (height, width, 3) RGB, "
            f"got {img.dtype} with shape {img.shape}"
        )
    return np.ascontiguousarray(img)


def check_depth(image: np.ndarray, /, *, what: str = "depth image") -> np.ndarray:
    """Return ``image`` as a C-contiguous uint16 (H, W) array (mm) or raise :class:`InputError`."""
    img = np.asarray(image)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise InputError(
            f"{what} must be uint16 millimetres with shape (height, width), "
            f"got {img.dtype} with shape {img.shape}"
        )
    return np.ascontiguousarray(img)


def encode_jpeg(rgb: np.ndarray, /, *, quality: int = JPEG_QUALITY) -> np.ndarray:
    """JPEG-encode an RGB image (stored as BGR, as ``compressed_image_transport`` does).

    Returns
    -------
    ndarray of uint8, shape (n_bytes,)
    """
    bgr = cv2.cvtColor(check_color(rgb), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV fails only on invalid input, checked above
        raise InputError("JPEG encoding of a colour image failed")
    return buf.reshape(-1)


def encode_png16(depth_mm: np.ndarray, /, *, level: int = PNG_LEVEL) -> np.ndarray:
    """Encode a uint16 depth image as a 16-bit grayscale PNG (lossless).

    Rows are stored unfiltered: on sensor-like depth (noise growing with distance, holes) that is
    both smaller and faster than libpng's adaptive filters (measured: docs/measurements.md),
    and on smooth depth it is the smallest too. Any PNG decoder reads it.
    """
    params = [cv2.IMWRITE_PNG_COMPRESSION, level]
    if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV ≥ 4.10
        params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
    ok, buf = cv2.imencode(".png", check_depth(depth_mm), params)
    if not ok:  # pragma: no cover
        raise InputError("PNG encoding of a depth image failed")
    return buf.reshape(-1)


def encode_compressed_depth(depth_mm: np.ndarray, /, *, level: int = PNG_LEVEL) -> np.ndarray:
    """Encode depth (uint16 mm) in the ``compressedDepth`` format: 12-byte header + PNG."""
    png = encode_png16(depth_mm, level=level)
    header = np.frombuffer(_DEPTH_HEADER.pack(_DEPTH_FORMAT_INV_DEPTH, 0.0, 0.0), dtype=np.uint8)
    return np.concatenate([header, png])


# --- decoding ------------------------------------------------------------------------------


def half_size(shape_hw: tuple[int, ...], /) -> tuple[int, int]:
    """(height, width) of an image decoded at half size (``jpeg_half``): both halved, rounded up."""
    return (shape_hw[0] + 1) // 2, (shape_hw[1] + 1) // 2


def _rows(data: np.ndarray, height: int, step: int, row_bytes: int, where: str) -> np.ndarray:
    buf = np.asarray(data, dtype=np.uint8).reshape(-1)
    if step < row_bytes or buf.size < height * step:
        raise BagError(
            f"{where}: image data of {buf.size} bytes is too short for {height} rows of "
            f"step {step} (needs ≥ {row_bytes} bytes per row)"
        )
    rows = buf[: height * step].reshape(height, step)
    return rows if step == row_bytes else rows[:, :row_bytes]


def decode_image_color(msg: Any, /, *, where: str = "image", gray: bool = False) -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` colour message.

    Parameters
    ----------
    msg : sensor_msgs/msg/Image
        Encodings ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` (→ RGB) or ``mono8`` (→ gray).
    where : str
        Topic (and file) for error messages.
    gray : bool
        Return grayscale (H, W) for every encoding (ITU-R BT.601 luma, as OpenCV's RGB2GRAY).

    Returns
    -------
    ndarray of uint8, shape (H, W, 3) RGB or (H, W) gray
        A read-only view into the message for ``rgb8`` and ``mono8``.
    """
    enc = str(msg.encoding)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1, "8UC1": 1, "rgba8": 4, "bgra8": 4}.get(enc)
    if channels is None:
        raise BagError(
            f"{where}: unknown colour encoding {enc!r} (expected one of "
            f"{', '.join(COLOR_ENCODINGS)})"
        )
    rows = _rows(msg.data, h, step, w * channels, where)
    if channels == 1:
        return rows
    img = rows.reshape(h, w, channels)
    if gray:
        code = {
            "rgb8": cv2.COLOR_RGB2GRAY,
            "bgr8": cv2.COLOR_BGR2GRAY,
            "rgba8": cv2.COLOR_RGBA2GRAY,
            "bgra8": cv2.COLOR_BGRA2GRAY,
        }[enc]
        return cv2.cvtColor(np.ascontiguousarray(img), code)
    if enc == "rgb8":
        return img
    if enc == "bgr8":
        return img[:, :, ::-1]
    if enc == "rgba8":
        return img[:, :, :3]
    return img[:, :, 2::-1]


def _depth_from_metres(depth_m: np.ndarray) -> np.ndarray:
    mm = np.asarray(depth_m, dtype=np.float32) * np.float32(1000.0)
    mm = np.where(np.isfinite(mm) & (mm > 0), mm, 0.0)
    return np.rint(np.minimum(mm, 65535.0)).astype(np.uint16)


def decode_image_depth(msg: Any, /, *, where: str = "image") -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` depth message to uint16 millimetres.

    ``16UC1`` / ``mono16`` are millimetres (a view when little-endian); ``32FC1`` is metres and is
    converted, NaN, infinities and non-positive values becoming 0 (no reading).

    Returns
    -------
    ndarray of uint16, shape (H, W)
    """
    enc = str(msg.encoding)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    big = bool(msg.is_bigendian)
    if enc in ("16UC1", "mono16"):
        rows = _rows(msg.data, h, step, w * 2, where)
        if not rows.flags.c_contiguous:
            rows = np.ascontiguousarray(rows)
        img = rows.view(">u2" if big else "<u2")
        return img.astype(np.uint16) if big else img
    if enc == "32FC1":
        rows = np.ascontiguousarray(_rows(msg.data, h, step, w * 4, where))
        return _depth_from_metres(rows.view(">f4" if big else "<f4"))
    raise BagError(
        f"{where}: unknown depth encoding {enc!r} (expected one of {', '.join(DEPTH_ENCODINGS)})"
    )


def _imdecode(
    data: np.ndarray, where: str, what: str, flag: int = cv2.IMREAD_UNCHANGED
) -> np.ndarray:
    buf = np.asarray(data, dtype=np.uint8).reshape(-1)
    img = cv2.imdecode(buf, flag) if buf.size else None
    if img is None:
        raise BagError(f"{where}: {what} payload of {buf.size} bytes cannot be decoded")
    return img


def decode_compressed_color(
    msg: Any, /, *, where: str = "image", gray: bool = False, jpeg_half: bool = False
) -> np.ndarray:
    """Decode a ``sensor_msgs/CompressedImage`` colour message (JPEG or PNG).

    With ``gray`` the decoder returns luma only (for JPEG it skips the chroma entirely, and no
    colour conversion follows; timing: docs/measurements.md).

    Parameters
    ----------
    msg : sensor_msgs/msg/CompressedImage
    where : str
        Topic (and file) for error messages.
    gray : bool
        Return grayscale (H, W).
    jpeg_half : bool
        With ``gray``, decode a JPEG at half its width and height (rounded up): libjpeg's scaled
        inverse DCT computes the reduced image directly from the coefficients, at less cost than
        the full image (OpenCV's ``IMREAD_REDUCED_GRAYSCALE_2``). Each pixel is close to the mean
        of a 2 × 2 block of the full image (how close: docs/measurements.md). PNG colour is
        always decoded at full size.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3) RGB or (H, W) gray
        (ceil(H / 2), ceil(W / 2)) gray for a JPEG with ``gray`` and ``jpeg_half``.
    """
    fmt = str(msg.format).lower()
    data = np.asarray(msg.data, dtype=np.uint8)
    head = bytes(data[:8])
    if "compresseddepth" in fmt:
        raise BagError(f"{where}: format {msg.format!r} is depth, expected a colour image")
    is_jpeg = "jpeg" in fmt or "jpg" in fmt or (not fmt.strip() and head[:2] == _JPEG_MAGIC)
    is_png = "png" in fmt or (not fmt.strip() and head == _PNG_MAGIC)
    if not (is_jpeg or is_png):
        raise BagError(
            f"{where}: unknown compressed colour format {msg.format!r} (expected jpeg or png)"
        )
    flag = cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_UNCHANGED
    if gray and jpeg_half and is_jpeg:
        flag = cv2.IMREAD_REDUCED_GRAYSCALE_2
    img = _imdecode(data, where, "jpeg" if is_jpeg else "png", flag)
    if img.dtype != np.uint8:
        raise BagError(f"{where}: compressed colour image is {img.dtype}, expected 8-bit")
    if img.ndim == 2:
        return img
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    # compressed_image_transport stores bgr8 for rgb8 and bgr8 sources alike.
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def decode_compressed_depth(msg: Any, /, *, where: str = "image") -> np.ndarray:
    """Decode a ``compressedDepth`` (or plain 16-bit PNG) message to uint16 millimetres.

    Returns
    -------
    ndarray of uint16, shape (H, W)
    """
    fmt = str(msg.format)
    low = fmt.lower()
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if "rvl" in low:
        raise BagError(
            f"{where}: unknown depth format {fmt!r} (RVL is not supported; expected png)"
        )
    if "compresseddepth" in low or bytes(data[12:20]) == _PNG_MAGIC:
        if data.size < _DEPTH_HEADER.size + len(_PNG_MAGIC):
            raise BagError(f"{where}: compressedDepth payload of {data.size} bytes is too short")
        _, a, b = _DEPTH_HEADER.unpack(bytes(data[: _DEPTH_HEADER.size]))
        png = data[_DEPTH_HEADER.size :]
        if bytes(png[:8]) != _PNG_MAGIC:
            raise BagError(
                f"{where}: compressedDepth payload is not a PNG after its 12-byte header "
                f"(format {fmt!r})"
            )
        img = _imdecode(png, where, "compressedDepth png")
        if img.dtype != np.uint16 or img.ndim != 2:
            raise BagError(
                f"{where}: compressedDepth PNG is {img.dtype} {img.shape}, expected 16-bit"
            )
        if low.startswith("32fc1"):
            q = img.astype(np.float32)
            with np.errstate(divide="ignore", invalid="ignore"):
                depth_m = np.where(q > 0, np.float32(a) / (q - np.float32(b)), np.nan)
            return _depth_from_metres(depth_m)
        return img
    if "png" in low or bytes(data[:8]) == _PNG_MAGIC:
        img = _imdecode(data, where, "png")
        if img.dtype != np.uint16 or img.ndim != 2:
            raise BagError(f"{where}: depth PNG is {img.dtype} {img.shape}, expected 16-bit gray")
        return img
    raise BagError(
        f"{where}: unknown compressed depth format {fmt!r} (expected '16UC1; compressedDepth png')"
    )


def decode_color(
    msg: Any, /, *, where: str = "image", gray: bool = False, jpeg_half: bool = False
) -> np.ndarray:
    """Decode any colour message (``Image`` or ``CompressedImage``), see the two decoders.

    ``jpeg_half`` applies to JPEG only (:func:`decode_compressed_color`): raw images always
    come back at full size.
    """
    if hasattr(msg, "encoding"):
        return decode_image_color(msg, where=where, gray=gray)
    return decode_compressed_color(msg, where=where, gray=gray, jpeg_half=jpeg_half)


def decode_depth(msg: Any, /, *, where: str = "image") -> np.ndarray:
    """Decode any depth message (``Image`` or ``CompressedImage``) to uint16 millimetres."""
    if hasattr(msg, "encoding"):
        return decode_image_depth(msg, where=where)
    return decode_compressed_depth(msg, where=where)

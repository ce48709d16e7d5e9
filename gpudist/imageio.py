"""Reading and writing still images: OpenCV's codecs when present, a built-in PNG writer
otherwise; every write goes to a temporary file renamed into place (nothing half-written).

Arrays keep the file's channel order as OpenCV gives it (BGR for colour files); the engine is
channel-agnostic, so a read -> undistort -> write round trip keeps colours.
"""
import functools
import struct
import zlib

import numpy as np

from ._atomic import commit, discard, temp_beside
from ._checks import as_output_path, as_path
from ._optional import optional, require


def read_image(path, grey=False):
    """The image at ``path`` as a numpy array ((h, w) or (h, w, C), its own dtype).

    Raises FileNotFoundError when there is no such file and ValueError when it is not an
    image OpenCV can decode."""
    path = as_path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder; expected an image file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    cv2 = require("cv2", f"{path}: reading images")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"{path}: not an image OpenCV can read")
    return img


def _png_bytes(img):
    """PNG encoding of an (h, w), (h, w, 3) or (h, w, 4) uint8/uint16 array (no filtering)."""
    if img.dtype not in (np.uint8, np.uint16):
        raise TypeError(f"PNG: expected uint8 or uint16 pixels, got {img.dtype}")
    channels = 1 if img.ndim == 2 else img.shape[2]
    colour = {1: 0, 3: 2, 4: 6}.get(channels)
    if colour is None:
        raise ValueError(f"PNG: expected 1, 3 or 4 channels, got {channels}")
    h, w = img.shape[:2]
    depth = 8 * img.dtype.itemsize
    data = img.astype(img.dtype.newbyteorder(">")).reshape(h, -1).view(np.uint8)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), data], axis=1).tobytes()

    def chunk(tag, body):
        return (struct.pack(">I", len(body)) + tag + body
                + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


#: formats that store float samples (the others take uint8, and some uint16)
_FLOAT_FORMATS = (".tif", ".tiff", ".exr", ".hdr", ".pfm")


def write_image(path, img, overwrite=True):
    """Write ``img`` ((h, w) or (h, w, C), C in 1, 3, 4) to ``path`` (format from the
    extension), atomically: a temporary file beside it, moved into place on success (with
    ``overwrite`` False an existing file is never replaced: FileExistsError). A failed write
    (a full disk) raises the OSError of the write, naming the file."""
    path = as_output_path(path)
    img = np.ascontiguousarray(img)
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise ValueError(f"{path}: expected an (h, w) or (h, w, C) image with C in 1, 3, 4, "
                         f"got shape {img.shape}")
    _check_float(path, img.dtype)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: no such folder {path.parent}")
    data = _encode(path, img)
    tmp = temp_beside(path)
    try:
        tmp.write_bytes(data)       # encoded in memory: a write error is the disk's, not the format's
        commit(tmp, path, overwrite)
    finally:
        discard(tmp)
    return path


def check_writable(path, like):
    """Refuse (ValueError, as :func:`write_image` would) a ``path`` whose format cannot hold an
    image of the dtype and channels of ``like``, before any work: a 2 x 2 image of that kind
    is encoded, nothing is written."""
    path = as_output_path(path)
    like = np.asarray(like)
    tiny = np.zeros((2, 2) + like.shape[2:3], dtype=like.dtype)
    if optional("cv2") is not None:
        _check_depth(path, tiny.dtype)
    _check_float(path, tiny.dtype)
    try:
        _encode(path, tiny)
    except ValueError:
        raise ValueError(f"{path}: OpenCV cannot write this format "
                         f"({path.suffix or 'no extension'}) for a {tiny.dtype} image of "
                         f"{tiny.shape[2] if tiny.ndim == 3 else 1} channel(s)") from None


def _check_float(path, dtype):
    if dtype.kind == "f" and path.suffix.lower() not in _FLOAT_FORMATS:
        raise ValueError(f"{path}: {dtype} samples need one of {', '.join(_FLOAT_FORMATS)}; "
                         f"expected uint8/uint16 for {path.suffix or 'no extension'}")


def _check_depth(path, dtype):
    if dtype == np.uint16 and not _keeps_16_bit(path.suffix.lower()):
        raise ValueError(f"{path}: {path.suffix or 'no extension'} holds 8-bit samples (OpenCV "
                         "would saturate this uint16 image); expected .png, .tif or .ppm, or "
                         "a uint8 image")


@functools.lru_cache(maxsize=None)
def _keeps_16_bit(suffix):
    """Whether OpenCV writes uint16 samples as such in this format: a 1 x 1 probe, encoded and
    decoded (.jpg, .bmp, .webp fall back to 8 bits, every sample over 255 made white)."""
    cv2 = optional("cv2")
    log = getattr(getattr(cv2, "utils", None), "logging", None)
    level = log.getLogLevel() if log is not None else None
    try:
        if log is not None:
            log.setLogLevel(log.LOG_LEVEL_SILENT)       # the probe's fallback warning
        ok, buf = cv2.imencode(suffix or ".", np.full((1, 1), 1000, np.uint16))
        if not ok:
            return True         # the encoder refuses the probe: _encode says what it says
        back = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return True
    finally:
        if log is not None:
            log.setLogLevel(level)
    return back is None or back.dtype == np.uint16


def _encode(path, img):
    """The bytes of ``img`` in the format of ``path``'s extension."""
    cv2 = optional("cv2")
    if cv2 is None:
        if path.suffix.lower() != ".png":
            raise ValueError(f"{path}: without OpenCV only .png can be written")
        return _png_bytes(img)
    _check_depth(path, img.dtype)
    try:
        ok, buf = cv2.imencode(path.suffix or ".", img)
    except cv2.error as exc:
        raise ValueError(f"{path}: OpenCV cannot write this format "
                         f"({path.suffix or 'no extension'}) or array ({img.shape} "
                         f"{img.dtype}): {str(exc).strip().splitlines()[-1]}") from None
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot write this format or array "
                         f"({img.shape} {img.dtype})")
    return buf.tobytes()

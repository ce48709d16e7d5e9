"""The lens facts of a photo's EXIF (JPEG APP1 or TIFF): camera make and model, lens model,
focal length; and the lensfun model they name. A small TIFF-structure reader (no dependency).
"""
import struct
from pathlib import Path

#: tag -> field name: IFD0 Make, Model, the Exif IFD pointer; Exif FocalLength, LensMake,
#: LensModel
_TAGS = {0x010F: "make", 0x0110: "model", 0xA433: "lens_make", 0xA434: "lens",
         0x920A: "focal"}
_EXIF_IFD = 0x8769
_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 8, 7: 1, 9: 4, 10: 8}


def _tiff_block(data):
    """The TIFF structure inside a JPEG (APP1 "Exif\\0\\0") or a TIFF file; None if none."""
    if data[:2] in (b"II", b"MM"):
        return data
    if data[:2] != b"\xff\xd8":
        return None
    i = 2
    while i + 4 <= len(data) and data[i] == 0xFF:
        marker, length = data[i + 1], struct.unpack(">H", data[i + 2:i + 4])[0]
        if marker == 0xE1 and data[i + 4:i + 10] == b"Exif\x00\x00":
            return data[i + 10:i + 2 + length]
        if marker == 0xDA:                       # image data: no EXIF before it
            return None
        i += 2 + length
    return None


def _value(tiff, end, typ, count, raw):
    """A tag's value: ASCII text, or the first (unsigned) rational / integer."""
    size = _SIZES.get(typ, 1) * count
    payload = raw if size <= 4 else tiff[struct.unpack(end + "I", raw)[0]:][:size]
    if typ == 2:
        return payload.split(b"\x00")[0].decode("latin-1").strip()
    if typ in (5, 10) and len(payload) >= 8:
        num, den = struct.unpack(end + ("II" if typ == 5 else "ii"), payload[:8])
        return num / den if den else None
    if typ in (3, 4) and len(payload) >= _SIZES[typ]:
        return struct.unpack(end + ("H" if typ == 3 else "I"), payload[:_SIZES[typ]])[0]
    return None


def _read_ifd(tiff, end, offset, found):
    """Fill ``found`` with the _TAGS of the IFD at ``offset``; the Exif IFD's offset or None."""
    if offset + 2 > len(tiff):
        return None
    n = struct.unpack(end + "H", tiff[offset:offset + 2])[0]
    exif = None
    for k in range(n):
        e = offset + 2 + 12 * k
        if e + 12 > len(tiff):
            break
        tag, typ, count = struct.unpack(end + "HHI", tiff[e:e + 8])
        raw = tiff[e + 8:e + 12]
        if tag == _EXIF_IFD:
            exif = struct.unpack(end + "I", raw)[0]
        elif tag in _TAGS:
            found[_TAGS[tag]] = _value(tiff, end, typ, count, raw)
    return exif


def read_exif(path):
    """{"make", "model", "lens_make", "lens", "focal"} of the photo's EXIF (the ones present;
    focal in mm); ValueError when the file holds no EXIF."""
    path = Path(path)
    tiff = _tiff_block(path.read_bytes()[:1 << 20])
    if tiff is None or len(tiff) < 8 or tiff[:2] not in (b"II", b"MM"):
        raise ValueError(f"{path}: expected a JPEG or TIFF with EXIF, found no EXIF")
    end = "<" if tiff[:2] == b"II" else ">"
    found = {}
    exif = _read_ifd(tiff, end, struct.unpack(end + "I", tiff[4:8])[0], found)
    if exif is not None:
        _read_ifd(tiff, end, exif, found)
    return {k: v for k, v in found.items() if v not in (None, "")}


def lookup_exif(path, size):
    """The LensfunModel of the lens and focal length a photo's EXIF names, for (w, h) images
    (:func:`gpudist.profiles.lensfun.lookup`, the camera from Make + Model)."""
    from .lensfun import lookup
    tags = read_exif(path)
    missing = [k for k in ("lens", "focal") if k not in tags]
    if missing:
        raise ValueError(f"{path}: EXIF lacks {', '.join(missing)}; expected LensModel and "
                         "FocalLength (pass --lens and --focal instead)")
    camera = " ".join(tags[k] for k in ("make", "model") if k in tags) or None
    return lookup(tags["lens"], tags["focal"], size, camera=camera)


#: the EXIF facts that tell one camera and lens setting from another
_CAMERA_KEYS = ("make", "model", "lens", "focal")


def camera_mismatch(paths):
    """Why the photos at ``paths`` cannot come from one camera, lens and focal length, as
    their EXIF says (a text naming two of them), or "" when nothing says so: photos without
    EXIF (PNG, stripped JPEG) and facts missing from a photo are not evidence; each fact is
    compared with the first photo that states it. Focal lengths agree within 0.05 mm (EXIF
    rationals)."""
    first = {}                                   # fact -> (path, tags) that first stated it
    for path in paths:
        tags = _camera_tags(path)
        for key, value in tags.items():
            if key not in first:
                first[key] = (path, tags)
                continue
            other, their = first[key]
            seen = their[key]
            differ = abs(value - seen) > 0.05 if key == "focal" else value != seen
            if differ:
                return f"{path}: its EXIF says {_describe(tags)}, {other}'s {_describe(their)}"
    return ""


def _camera_tags(path):
    """The _CAMERA_KEYS facts of ``path``'s EXIF ({} without one); a focal length that is no
    positive number (a tag of another type; 0, written for a manual lens) is left out."""
    try:
        tags = {k: v for k, v in read_exif(path).items() if k in _CAMERA_KEYS}
    except (ValueError, OSError, struct.error):
        return {}
    focal = tags.get("focal")
    if not (isinstance(focal, (int, float)) and focal > 0):
        tags.pop("focal", None)
    return tags


def _describe(tags):
    camera = " ".join(str(tags[k]) for k in ("make", "model", "lens") if k in tags)
    focal = f" at {tags['focal']:g} mm" if "focal" in tags else ""
    return (camera or "no camera") + focal

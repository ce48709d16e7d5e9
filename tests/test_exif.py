"""A photo's EXIF (camera, lens, focal length) read and looked up in lensfun's database."""
import struct

import numpy as np
import pytest

from gpudist.profiles.exif import lookup_exif, read_exif


def _ascii(text):
    return text.encode() + b"\x00"


def exif_jpeg(make, model, lens, focal, big_endian=False):
    """JPEG bytes whose APP1 holds IFD0 (Make, Model, Exif pointer) and the Exif IFD
    (FocalLength rational, LensModel), the TIFF layout of the EXIF standard."""
    e = ">" if big_endian else "<"
    strings0 = [_ascii(make), _ascii(model)]
    ifd0_at = 8
    ifd0_len = 2 + 3 * 12 + 4
    data0_at = ifd0_at + ifd0_len
    exif_at = data0_at + sum(map(len, strings0))
    exif_len = 2 + 2 * 12 + 4
    data1_at = exif_at + exif_len
    lens_b = _ascii(lens)
    entries0 = [struct.pack(e + "HHII", 0x010F, 2, len(strings0[0]), data0_at),
                struct.pack(e + "HHII", 0x0110, 2, len(strings0[1]), data0_at + len(strings0[0])),
                struct.pack(e + "HHII", 0x8769, 4, 1, exif_at)]
    entries1 = [struct.pack(e + "HHII", 0x920A, 5, 1, data1_at),
                struct.pack(e + "HHII", 0xA434, 2, len(lens_b), data1_at + 8)]
    tiff = ((b"MM" if big_endian else b"II") + struct.pack(e + "HI", 42, ifd0_at)
            + struct.pack(e + "H", 3) + b"".join(entries0) + b"\x00" * 4 + b"".join(strings0)
            + struct.pack(e + "H", 2) + b"".join(entries1) + b"\x00" * 4
            + struct.pack(e + "II", int(focal * 10), 10) + lens_b)
    app1 = b"Exif\x00\x00" + tiff
    return b"\xff\xd8" + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + b"\xff\xd9"


@pytest.mark.parametrize("big", [False, True])
def test_read_exif(tmp_path, big):
    path = tmp_path / "photo.jpg"
    path.write_bytes(exif_jpeg("Canon", "Canon EOS 600D", "EF-S18-55mm f/3.5-5.6 IS II",
                               24.0, big))
    assert read_exif(path) == {"make": "Canon", "model": "Canon EOS 600D",
                               "lens": "EF-S18-55mm f/3.5-5.6 IS II", "focal": 24.0}


def test_lookup_exif_and_refusals(tmp_path):
    pytest.importorskip("lensfunpy")
    from gpudist.profiles.lensfun import lookup
    path = tmp_path / "photo.jpg"
    path.write_bytes(exif_jpeg("Canon", "Canon EOS 600D", "Canon EF-S 18-55mm f/3.5-5.6 IS II",
                               24.0))
    want = lookup("Canon EF-S 18-55mm f/3.5-5.6 IS II", 24.0, (1800, 1200),
                  camera="Canon EOS 600D")
    assert lookup_exif(path, (1800, 1200)) == want
    plain = tmp_path / "plain.jpg"
    plain.write_bytes(b"\xff\xd8\xff\xda\x00\x02" + bytes(np.zeros(8, np.uint8)))
    with pytest.raises(ValueError, match="no EXIF"):
        read_exif(plain)


def test_camera_mismatch_names_two_photos_that_differ(tmp_path):
    from gpudist.profiles.exif import camera_mismatch
    lens = "EF-S18-55mm f/3.5-5.6 IS II"
    shots = {"a.jpg": ("Canon", "Canon EOS 600D", lens, 24.0),
             "b.jpg": ("Canon", "Canon EOS 600D", lens, 24.04),      # the same, rounded
             "c.jpg": ("Canon", "Canon EOS 600D", lens, 35.0),       # zoomed
             "d.jpg": ("Canon", "Canon EOS 700D", lens, 24.0)}       # another body
    for name, tags in shots.items():
        (tmp_path / name).write_bytes(exif_jpeg(*tags))
    plain = tmp_path / "plain.png"
    plain.write_bytes(b"\x89PNG\r\n\x1a\n")
    p = {name: tmp_path / name for name in shots}
    assert camera_mismatch([p["a.jpg"], p["b.jpg"], plain]) == ""
    assert camera_mismatch([plain, p["a.jpg"]]) == ""          # no EXIF: no evidence
    why = camera_mismatch([p["a.jpg"], plain, p["c.jpg"]])
    assert why.startswith(f"{p['c.jpg']}: its EXIF says Canon Canon EOS 600D {lens} at 35 mm")
    assert why.endswith(f"{p['a.jpg']}'s Canon Canon EOS 600D {lens} at 24 mm")
    assert "700D" in camera_mismatch([p["a.jpg"], p["d.jpg"]])


def _focal_as_text(jpeg):
    """``jpeg`` (of :func:`exif_jpeg`, little-endian) with its FocalLength entry retyped
    ASCII, 8 characters: a broken writer's tag, read as text."""
    at = jpeg.index(struct.pack("<HH", 0x920A, 5))
    return jpeg[:at] + struct.pack("<HHI", 0x920A, 2, 8) + jpeg[at + 8:]


def test_camera_mismatch_takes_a_focal_length_that_is_no_number_as_missing(tmp_path):
    """A FocalLength tag read as text (a broken writer), or 0 (cameras write it for a
    manual lens: unknown), is no evidence either way: not a TypeError, not a mismatch."""
    from gpudist.profiles.exif import camera_mismatch
    shot = ("Canon", "Canon EOS 600D", "EF-S18-55mm")
    a, b, c = tmp_path / "a.jpg", tmp_path / "b.jpg", tmp_path / "c.jpg"
    a.write_bytes(exif_jpeg(*shot, 24.0))
    b.write_bytes(_focal_as_text(exif_jpeg(*shot, 24.0)))
    c.write_bytes(exif_jpeg(*shot, 0.0))
    assert isinstance(read_exif(b)["focal"], str)
    assert camera_mismatch([a, b]) == camera_mismatch([b, b]) == ""
    assert camera_mismatch([c, a]) == camera_mismatch([a, c]) == ""
    other = tmp_path / "d.jpg"
    other.write_bytes(_focal_as_text(exif_jpeg("Canon", "Canon EOS 700D", "EF-S18-55mm", 24)))
    assert "700D" in camera_mismatch([b, other])


def test_camera_mismatch_compares_each_fact_with_the_first_photo_that_states_it(tmp_path):
    """The first photo names no lens (its EXIF lacks LensModel); the next two name two
    lenses: they disagree, though each agrees with the first."""
    from gpudist.profiles.exif import camera_mismatch
    paths = [tmp_path / f"{k}.jpg" for k in "abc"]
    for path, lens in zip(paths, ("EF-S18-55mm", "EF-S18-55mm", "EF 50mm f/1.8")):
        path.write_bytes(exif_jpeg("Canon", "Canon EOS 600D", lens, 24.0))
    jpeg = paths[0].read_bytes()                # its LensModel retagged LensSerialNumber
    at = jpeg.index(struct.pack("<HH", 0xA434, 2))
    paths[0].write_bytes(jpeg[:at] + struct.pack("<H", 0xA435) + jpeg[at + 2:])
    assert "lens" not in read_exif(paths[0])
    why = camera_mismatch(paths)
    assert why.startswith(f"{paths[2]}: its EXIF says Canon Canon EOS 600D EF 50mm f/1.8 at 24")
    assert why.endswith(f"{paths[1]}'s Canon Canon EOS 600D EF-S18-55mm at 24 mm")

"""A batch whose model comes from a lens (``gpudist undistort IN... -o DIR/ --profile / --lens
/ --exif``): each file gets the model for its own size (and its own EXIF), the row names the
lens, an edited profile makes earlier outputs stale, a photo without EXIF fails alone."""
import json

import numpy as np
import pytest

from gpudist import Undistorter
from gpudist.cli import main
from gpudist.cli_rules import EXIT_BAD_INPUT, EXIT_FILES_FAILED, EXIT_OK
from gpudist.imageio import read_image, write_image
from gpudist.profiles import read_profile
from gpudist.profiles.source import LensSource

from test_exif import exif_jpeg

cv2 = pytest.importorskip("cv2")
pytest.importorskip("av")

LENS, CAMERA = "Canon EF-S 18-55mm f/3.5-5.6 IS II", "Canon EOS 600D"


def _grid(w, h):
    img = np.full((h, w, 3), 200, np.uint8)
    img[:, ::16] = 30
    img[::16] = 30
    return img


def _rows(folder):
    return {r["input"].rsplit("/", 1)[1]: r for r in map(
        json.loads, (folder / "manifest.jsonl").read_text().splitlines())}


def _jpeg_with_exif(path, img, focal):
    """A real JPEG of ``img`` carrying the EXIF (lens, focal, camera) of test_exif."""
    ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 100])
    assert ok
    app1 = exif_jpeg("Canon", CAMERA, LENS, focal)[2:-2]       # its APP1 segment alone
    path.write_bytes(jpg.tobytes()[:2] + app1 + jpg.tobytes()[2:])


def test_profile_batch_rescales_per_size_and_goes_stale_when_edited(shared_data, tmp_path,
                                                                    device):
    prof = tmp_path / "lens.json"
    prof.write_bytes((shared_data / "lens_profiles" / "gyroflow" /
                      "GoPro_HERO10_Black_Linear_16by9.json").read_bytes())
    src = tmp_path / "src"
    src.mkdir()
    sizes = {"small.png": (320, 180), "large.png": (640, 360)}
    for name, (w, h) in sizes.items():
        write_image(src / name, _grid(w, h))
    out = tmp_path / "out"
    assert main(["undistort", str(src), "--profile", str(prof), "-o", f"{out}/", "-q"]) == 0
    rows = _rows(out)
    for name, size in sizes.items():
        want = Undistorter(read_profile(prof, size=size), size, output="crop",
                           device=device)(read_image(src / name))
        assert np.abs(read_image(out / name).astype(int) - want).max() <= 1
        assert rows[name]["status"] == "done"
        assert rows[name]["lens"] == f"profile {prof.resolve()}"
    assert main(["undistort", str(src), "--profile", str(prof), "-o", f"{out}/",
                 "-q"]) == EXIT_OK
    assert {r["status"] for r in _rows(out).values()} == {"skipped"}
    before = LensSource(profile=prof).to_dict()
    prof.write_text(prof.read_text() + "\n")                # same lens, edited file
    assert LensSource(profile=prof).to_dict() != before
    assert main(["undistort", str(src), "--profile", str(prof), "-o", f"{out}/",
                 "-q"]) == EXIT_FILES_FAILED       # outputs made with the old profile remain
    assert all("vouches" in r["error"] for r in _rows(out).values())


def test_exif_batch_takes_each_photos_focal_and_fails_a_photo_without_exif(tmp_path, device):
    pytest.importorskip("lensfunpy")
    from gpudist.profiles.lensfun import lookup
    src = tmp_path / "src"
    src.mkdir()
    img = _grid(360, 240)
    for name, focal in (("wide.jpg", 18.0), ("tele.jpg", 55.0)):
        _jpeg_with_exif(src / name, img, focal)
    cv2.imwrite(str(src / "plain.jpg"), img)
    out = tmp_path / "out"
    assert main(["undistort", str(src), "--exif", "-o", f"{out}/", "-q"]) == EXIT_FILES_FAILED
    rows = _rows(out)
    assert rows["plain.jpg"]["status"] == "failed" and "EXIF" in rows["plain.jpg"]["error"]
    want = {}
    for name, focal in (("wide.jpg", 18.0), ("tele.jpg", 55.0)):
        assert rows[name]["status"] == "done"
        assert rows[name]["lens"] == f"lensfun: {LENS} at {focal:g} mm on Canon {CAMERA}"
        model = lookup(LENS, focal, (360, 240), camera=f"Canon {CAMERA}")
        want[name] = Undistorter(model, (360, 240), output="crop", device=device)(
            read_image(src / name)).astype(int)
    for name, other in (("wide.jpg", "tele.jpg"), ("tele.jpg", "wide.jpg")):
        got = read_image(out / name).astype(int)          # JPEG again: not bit for bit
        assert np.abs(got - want[name]).mean() < 1.0 < np.abs(got - want[other]).mean()
    single = tmp_path / "single.jpg"                   # one photo: the same path
    assert main(["undistort", str(src / "tele.jpg"), "--exif", "-o", str(single), "-q"]) == 0
    np.testing.assert_array_equal(read_image(single), read_image(out / "tele.jpg"))


def test_lens_sources_are_refused_in_words(tmp_path, capsys):
    write_image(tmp_path / "a.png", _grid(64, 48))
    write_image(tmp_path / "b.png", _grid(64, 48))
    model = tmp_path / "m.json"
    model.write_text("{}")
    ins = [str(tmp_path / "a.png"), str(tmp_path / "b.png")]
    for extra, words in ((["--model", str(model), "--exif"], "exactly one of model"),
                         (["--lens", LENS], "focal"),
                         (["--model", str(model), "--focal", "24"], "--focal/--camera")):
        assert main(["undistort", *ins, *extra, "-o", f"{tmp_path}/out/"]) == EXIT_BAD_INPUT
        assert words in capsys.readouterr().err
    assert not (tmp_path / "out").exists()

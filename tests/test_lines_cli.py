"""`gpudist fit IMAGE...` and `gpudist fit VIDEO --frames N`: lines found automatically."""
import json

import numpy as np
import pytest

from gpudist import RadialModel, read_lines
from gpudist.cli import main
from gpudist.lines.synth import render_scene

TRUE = RadialModel((322.0, 236.0), [1.0, 0.0, 8e-7])


@pytest.fixture(scope="module")
def scene_png(tmp_path_factory):
    import cv2
    img = render_scene(TRUE, (640, 480), supersample=3)
    path = tmp_path_factory.mktemp("scene") / "scene.png"
    cv2.imwrite(str(path), np.clip(img, 0, 255).astype(np.uint8))
    return path


def test_fit_image_writes_everything(scene_png, tmp_path, capsys):
    import cv2
    out = {k: tmp_path / n for k, n in (("model", "m.json"), ("und", "u.png"),
                                        ("ov", "o.png"), ("lines", "l.txt"))}
    rc = main(["fit", str(scene_png), "-o", str(out["model"]), "--undistorted", str(out["und"]),
               "--overlay", str(out["ov"]), "--lines-out", str(out["lines"])])
    assert rc == 0
    text = capsys.readouterr().out
    assert "automatic lines" in text and "RMS straightness" in text
    model = RadialModel.load(out["model"])
    r = np.linspace(0, 400, 50)
    shape = model.factor(r) / model.factor(0.0)
    assert np.max(np.abs(shape / TRUE.factor(r) - 1)) < 0.01
    assert cv2.imread(str(out["und"])).shape == (480, 640, 3)
    assert cv2.imread(str(out["ov"])).shape == (480, 640, 3)
    lines = read_lines(out["lines"])
    assert len(lines) >= 10
    # --lines keeps working, on the lines just written
    rc = main(["fit", "--lines", str(out["lines"]), "--size", "640x480", "--optimize-center",
               "-o", str(tmp_path / "m2.json")])
    assert rc == 0
    assert json.loads((tmp_path / "m2.json").read_text())["type"] == "RadialModel"


def test_fit_image_errors(scene_png, tmp_path, capsys):
    m = str(tmp_path / "m.json")
    assert main(["fit", str(scene_png), "--lines", "x.txt", "-o", m]) == 2
    assert "either --lines FILE or an IMAGE" in capsys.readouterr().err
    assert main(["fit", str(scene_png), "--frames", "3", "-o", m]) == 2
    assert "--frames goes with a VIDEO" in capsys.readouterr().err
    assert main(["fit", str(scene_png), "--size", "10x10", "-o", m]) == 2
    assert "does not match" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "none.png"), "-o", m]) == 2
    assert "none.png: no such image file" in capsys.readouterr().err
    junk = tmp_path / "junk.png"
    junk.write_text("not pixels")
    assert main(["fit", str(junk), "-o", m]) == 2
    err = capsys.readouterr().err
    assert "junk.png: not an image OpenCV can read" in err and "video" in err
    assert main(["fit", "--overlay", "o.png", "--lines", "x.txt", "--size", "9x9", "-o", m]) == 2
    assert "positional IMAGE or VIDEO" in capsys.readouterr().err
    flat = tmp_path / "flat.png"
    import cv2
    cv2.imwrite(str(flat), np.full((100, 120), 77, np.uint8))
    assert main(["fit", str(flat), "-o", m]) == 3          # undetermined: nothing written
    assert "UNDETERMINED: found 0 straight lines, at least 4 are needed" in (
        capsys.readouterr().err)
    assert not (tmp_path / "m.json").exists()
    assert main(["fit", str(flat), "-o", m, "--force"]) == 0
    assert "UNDETERMINED" in capsys.readouterr().err and (tmp_path / "m.json").exists()


def test_fit_video_pools_frames(tmp_path, capsys):
    """A short clip of the scene (PyAV encodes it): N frames decoded, lines pooled."""
    av = pytest.importorskip("av")
    img = np.clip(render_scene(TRUE, (320, 240), supersample=2), 0, 255).astype(np.uint8)
    path = tmp_path / "clip.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 320, 240, "yuv420p"
        stream.bit_rate = 4_000_000
        rng = np.random.default_rng(0)
        for i in range(12):
            frame = np.clip(img.astype(int) + rng.integers(-2, 3, img.shape), 0, 255)
            rgb = np.repeat(frame.astype(np.uint8)[..., None], 3, axis=2)
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    # at 320x240 the lens moves the corners by about 4 px, known to about 1 px from three
    # frames of one view: written with --force whatever the verdict
    rc = main(["fit", str(path), "--frames", "3", "-o", str(tmp_path / "m.json"), "--force"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "3 frames (0, " in text and "from 3 image(s)" in text


def test_fit_several_photos_of_one_camera(scene_png, tmp_path, capsys):
    """Photos pooled (the lines of each, one model); another size or a video among them is
    refused and nothing is written."""
    import cv2
    second = tmp_path / "second.png"
    img = cv2.imread(str(scene_png))
    cv2.imwrite(str(second), cv2.flip(img, 1))      # its mirror image: nearly the same lens
    m = tmp_path / "m.json"
    assert main(["fit", str(scene_png), str(second), "-o", str(m)]) == 0
    text = capsys.readouterr().out
    assert "2 photos of one camera" in text and "from 2 image(s)" in text and m.is_file()
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), img[:200, :300])
    m2 = tmp_path / "m2.json"
    assert main(["fit", str(scene_png), str(small), "-o", str(m2)]) == 2
    assert "small.png: expected a photo of the first's size 640x480" in capsys.readouterr().err
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"")
    assert main(["fit", str(scene_png), str(clip), "-o", str(m2)]) == 2
    assert "expected one VIDEO, or photos of one camera" in capsys.readouterr().err
    assert not m2.exists()


def test_fit_refuses_a_photo_given_twice(scene_png, tmp_path, capsys):
    """The same photo twice (one path twice, or a copy) would count its lines twice and shrink
    the standard errors: refused by name, nothing written."""
    copy = tmp_path / "copy.png"
    copy.write_bytes(scene_png.read_bytes())
    m = tmp_path / "m.json"
    for args in ([str(scene_png), str(scene_png)], [str(scene_png), str(copy)]):
        assert main(["fit", *args, "-o", str(m)]) == 2
        assert "the same photo as" in capsys.readouterr().err
    assert not m.exists()


def test_sample_frames_errors_and_spread(tmp_path, shared_data):
    pytest.importorskip("av")
    from gpudist.lines.frames import is_video, sample_frames
    assert is_video("a.MP4") and is_video("b.avi") and not is_video("c.png")
    with pytest.raises(ValueError, match="positive integer"):
        sample_frames("x.mp4", 0)
    with pytest.raises(FileNotFoundError):
        sample_frames(tmp_path / "none.mp4", 2)
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    with pytest.raises(ValueError, match="not a readable video"):
        sample_frames(bad, 2)
    clip = shared_data / "video" / "realshort.mp4"
    if not clip.is_file():
        pytest.skip(f"{clip} absent")
    frames, taken = sample_frames(clip, 4)
    assert len(frames) == 4 and taken[0] == 0 and taken == sorted(set(taken))
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3 and frames[0].dtype == np.uint8


def test_sample_frames_names_a_corrupt_frame(tmp_path):
    """A frame that fails to decode is reported with the file and the frame, not as PyAV's
    bare InvalidDataError."""
    pytest.importorskip("av")
    from helpers import make_corrupt_video
    from gpudist.lines.frames import sample_frames
    from gpudist.video import CorruptVideoError
    bad = make_corrupt_video(tmp_path)
    # decoding is sequential: frame 23 lies past the damage
    with pytest.raises(CorruptVideoError, match=r"bad.mp4: frame \d+ could not be decoded"):
        sample_frames(bad, 2)


@pytest.mark.parametrize("flag", ["--undistorted", "--overlay"])
def test_fit_refuses_an_image_format_it_cannot_write_before_the_fit(scene_png, tmp_path, capsys,
                                                                   flag):
    """An --undistorted or --overlay extension OpenCV cannot write is refused before the fit:
    the model is not left behind by a run that fails (exit 2)."""
    m = tmp_path / "m.json"
    assert main(["fit", str(scene_png), "-o", str(m), flag, str(tmp_path / "out.xyz")]) == 2
    out, err = capsys.readouterr()
    assert "cannot write this format" in err and "automatic lines" not in out
    assert not m.exists() and list(tmp_path.iterdir()) == []


def test_fit_refuses_photos_whose_exif_names_another_focal_length(scene_png, tmp_path, capsys):
    """Photos of one size whose EXIF says they were taken at two focal lengths (a zoom's
    distortion changes with it) are refused by name before the fit; nothing is written."""
    import cv2
    from test_exif import exif_jpeg
    img = cv2.imread(str(scene_png))
    paths = []
    for focal, view in ((18.0, img), (55.0, cv2.flip(img, 1))):
        ok, jpg = cv2.imencode(".jpg", view, [cv2.IMWRITE_JPEG_QUALITY, 95])
        assert ok
        path = tmp_path / f"at_{focal:g}mm.jpg"
        app1 = exif_jpeg("Canon", "Canon EOS 600D", "EF-S18-55mm", focal)[2:-2]
        path.write_bytes(jpg.tobytes()[:2] + app1 + jpg.tobytes()[2:])
        paths.append(str(path))
    m = tmp_path / "m.json"
    assert main(["fit", *paths, "-o", str(m)]) == 2
    err = capsys.readouterr().err
    assert "at_55mm.jpg: its EXIF says Canon Canon EOS 600D EF-S18-55mm at 55 mm" in err
    assert "expected photos of one camera and lens at one focal length" in err
    assert not m.exists()

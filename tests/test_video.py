"""The video pipeline end to end: generated clips (PyAV, with an audio track), the CLI verb,
refusals, interruption, and the real clips of ../shared/data/video (skipped when absent).

Frames are compared with the reference undistortion (gpudist.reference.remap of the decoded
input planes through the engine's plane maps): exactly up to 1 level after a lossless encode
(libx264 crf 0), and above the codec's own loss after a lossy one.
"""
import json
from fractions import Fraction

import numpy as np
import pytest

av = pytest.importorskip("av")

from gpudist import RadialModel, Undistorter, reference as ref, undistort_video  # noqa: E402
from gpudist.cli import main  # noqa: E402
from gpudist.video import CorruptVideoError, PlaneEngine, probe  # noqa: E402
from gpudist.video.formats import layout  # noqa: E402
from helpers import FPS, make_corrupt_video, make_video, planes_of  # noqa: E402

def decode_frames(path):
    with av.open(str(path)) as c:
        return [f for f in c.decode(c.streams.video[0])]


def frame_times(frames):
    return [f.pts * f.time_base for f in frames]


def audio_packets(path):
    with av.open(str(path)) as c:
        if not c.streams.audio:
            return []
        s = c.streams.audio[0]
        return [(float(p.pts * p.time_base), bytes(p)) for p in c.demux(s) if p.size]


def planes(frame, lay):
    """The planes of ``frame`` as (h, w, C) float64 arrays."""
    return [a.astype(np.float64) for a in planes_of(frame, lay)]


def psnr(a, b, peak=255.0):
    mse = np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2)
    return np.inf if mse == 0 else 10 * np.log10(peak ** 2 / mse)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return make_video(tmp_path_factory.mktemp("clip") / "in.mp4")


@pytest.fixture
def model():
    return RadialModel((48.3, 31.6), [1, 0, 6e-5], image_size=(96, 64))


def reference_planes(in_frames, model, fmt, interpolation="linear", fill=0):
    """The reference undistortion of decoded frames through the engine's plane maps."""
    w, h = in_frames[0].width, in_frames[0].height
    eng = PlaneEngine(Undistorter(model, (w, h), interpolation=interpolation, fill=fill), fmt)
    maps = eng.plane_maps()
    lay = layout(fmt)
    out = []
    for f in in_frames:
        ps = planes(f, lay)
        out.append([ref.to_dtype(ref.remap(ps[k], m, interpolation,
                                           fill=np.array(eng.fills[k], float)), np.uint16)
                    .astype(np.float64) for k, (_, m) in enumerate(maps)])
    return out


def test_keeps_frames_timestamps_audio_and_metadata(clip, model, tmp_path):
    dst = tmp_path / "out.mp4"
    s = undistort_video(clip, dst, model)
    ins, outs = decode_frames(clip), decode_frames(dst)
    assert s["frames"] == len(ins) == len(outs) == 24
    assert frame_times(outs) == frame_times(ins)
    assert audio_packets(dst) == audio_packets(clip)               # remuxed byte for byte
    with av.open(str(dst)) as c:
        assert c.streams.audio[0].metadata.get("language") == "fra"
        assert c.streams.video[0].codec_context.name == "h264"
        assert c.streams.video[0].codec_context.pix_fmt == "yuv420p"
    assert s["codec"] == "libx264" and s["path"] == "planes"
    assert s["copied_streams"] == ["#1 audio aac"]
    assert set(s["stages"]) >= {"decode", "undistort", "encode"}
    assert s["input"] == str(clip) and s["output"] == str(dst)


def test_display_rotation_is_carried(model, tmp_path):
    src = tmp_path / "rot.mp4"
    with av.open(str(src), "w") as c:
        v = c.add_stream("libx264", rate=FPS)
        v.width, v.height, v.pix_fmt = 96, 64, "yuv420p"
        v.set_display_rotation(90)
        for i in range(4):
            f = av.VideoFrame(96, 64, "yuv420p")
            f.pts = i
            for p in v.encode(f):
                c.mux(p)
        for p in v.encode(None):
            c.mux(p)
    assert decode_frames(src)[0].rotation == 90
    undistort_video(src, tmp_path / "out.mp4", model)
    assert decode_frames(tmp_path / "out.mp4")[0].rotation == 90


def test_lossless_output_matches_reference(clip, model, tmp_path):
    dst = tmp_path / "lossless.mkv"
    undistort_video(clip, dst, model, crf=0)
    ins, outs = decode_frames(clip), decode_frames(dst)
    refs = reference_planes(ins, model, "yuv420p")
    lay = layout("yuv420p")
    for r, o in zip(refs, outs):
        for rp, op in zip(r, planes(o, lay)):
            d = np.abs(rp - op)
            assert d.max() <= 1 and d.mean() < 0.05


def test_lossy_output_within_codec_loss(clip, model, tmp_path):
    dst = tmp_path / "lossy.mp4"
    undistort_video(clip, dst, model, crf=23, preset="veryfast")
    ins, outs = decode_frames(clip), decode_frames(dst)
    refs = reference_planes(ins, model, "yuv420p")
    lay = layout("yuv420p")
    # the codec's own loss at these settings on this content: encode the reference frames
    again = tmp_path / "again.mp4"
    with av.open(str(again), "w") as c:
        v = c.add_stream("libx264", rate=FPS)
        v.width, v.height, v.pix_fmt = 96, 64, "yuv420p"
        v.options = {"crf": "23", "preset": "veryfast"}
        for i, r in enumerate(refs):
            g = av.VideoFrame(96, 64, "yuv420p")
            for k, p in enumerate(lay.planes):
                pw, ph = p.size(96, 64)
                np.frombuffer(g.planes[k], np.uint8).reshape(ph, -1)[:, :pw] = r[k][..., 0]
            g.pts, g.time_base = i, Fraction(1, FPS)
            for pkt in v.encode(g):
                c.mux(pkt)
        for pkt in v.encode(None):
            c.mux(pkt)
    codec_loss = np.mean([psnr(r[0], planes(b, lay)[0])
                          for r, b in zip(refs, decode_frames(again))])
    ours = np.mean([psnr(r[0], planes(o, lay)[0]) for r, o in zip(refs, outs)])
    assert ours > 30 and ours > codec_loss - 1.5, (ours, codec_loss)
    # chroma too
    assert np.mean([psnr(r[1], planes(o, lay)[1]) for r, o in zip(refs, outs)]) > 30


@pytest.mark.parametrize("pix_fmt,codec,ext", [("yuv444p", "libx264", "mkv"),
                                               ("yuv420p10le", "libx264", "mkv"),
                                               ("nv12", "rawvideo", "nut")])
def test_native_formats_stay_native(pix_fmt, codec, ext, model, tmp_path):
    src = make_video(tmp_path / f"in.{ext}", n=6, pix_fmt=pix_fmt, codec=codec, audio=False)
    dst = tmp_path / f"out.{ext}"
    s = undistort_video(src, dst, model, qp=0)        # qp 0: lossless at any bit depth
    assert s["path"] == "planes" and s["engine_pix_fmt"] == pix_fmt == s["pix_fmt"]
    assert s["codec"] == codec
    ins, outs = decode_frames(src), decode_frames(dst)
    assert len(outs) == 6 and outs[0].format.name == ins[0].format.name == pix_fmt
    refs = reference_planes(ins, model, pix_fmt)
    lay = layout(pix_fmt)
    for r, o in zip(refs, outs):
        for rp, op in zip(r, planes(o, lay)):
            assert np.abs(rp - op).max() <= 1 << lay.lsb_shift


def test_rgb_input_goes_through_planar_rgb(model, tmp_path):
    src = make_video(tmp_path / "rgb.nut", n=5, pix_fmt="rgb24", codec="rawvideo",
                     audio=False)
    dst = tmp_path / "rgb_out.nut"
    s = undistort_video(src, dst, model)
    assert s["path"] == "rgb" and s["engine_pix_fmt"] == "gbrp" and s["frames"] == 5
    assert s["pix_fmt"] == "rgb24" and s["codec"] == "rawvideo"
    ins, outs = decode_frames(src), decode_frames(dst)
    u = Undistorter(model, (96, 64))
    for a, b in zip(ins, outs):
        want = ref.to_dtype(ref.remap(a.to_ndarray(format="rgb24"), u.map, "linear"), np.uint8)
        assert np.abs(want.astype(int) - b.to_ndarray(format="rgb24").astype(int)).max() <= 1


def test_interrupted_run_leaves_nothing(clip, model, tmp_path):
    dst = tmp_path / "never.mp4"

    def interrupt(done):
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        undistort_video(clip, dst, model, callback=interrupt)
    assert not dst.exists()
    assert list(tmp_path.iterdir()) == []                           # no temp file either


def test_encoder_settings_refused_up_front_leave_nothing(clip, model, tmp_path):
    # the encoder is opened before decoding starts: what it refuses is a ValueError naming
    # the encoder and the settings (a negative crf was av's OverflowError, which the CLI did
    # not catch), and no temporary output is left
    model.save(tmp_path / "m.json")
    with pytest.raises(ValueError, match=r"libx264 refused the settings .*no-such-preset"):
        undistort_video(clip, tmp_path / "never.mp4", model, preset="no-such-preset")
    with pytest.raises(ValueError, match=r"libx264 refused the settings .*'crf': '-5'"):
        undistort_video(clip, tmp_path / "never.mp4", model, crf=-5)
    rc = main(["undistort", str(clip), "--model", str(tmp_path / "m.json"), "-o",
               str(tmp_path / "never.mp4"), "--crf", "-5", "-q"])
    assert rc == 2
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_a_dead_consumer_does_not_block_the_producer():
    # the writer thread dies while the queue towards it is full (encoding is the slow
    # stage): putting into that queue must raise its error, not wait for ever
    import queue
    import threading
    from gpudist.video.stages import _put, _Stage

    def fail():
        raise RuntimeError("encoder died")

    dead = _Stage(fail, "dead-writer")
    dead.start()
    dead.join()
    q = queue.Queue(maxsize=1)
    q.put("frame")
    got = []

    def producer():
        try:
            _put(q, "next frame", threading.Event(), [dead])
        except RuntimeError as exc:
            got.append(exc)

    t = threading.Thread(target=producer, daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive() and str(got[0]) == "encoder died"


def test_refusals(clip, model, tmp_path):
    dst = tmp_path / "out.mp4"
    dst.write_bytes(b"keep me")
    with pytest.raises(ValueError, match="exists"):
        undistort_video(clip, dst, model)
    assert dst.read_bytes() == b"keep me"
    with pytest.raises(ValueError, match="the output is the input"):
        undistort_video(clip, clip, model, overwrite=True)
    other = RadialModel((100, 60), [1, 0, 1e-5], image_size=(200, 120))
    with pytest.raises(ValueError, match=r"200x120.*96x64"):
        undistort_video(clip, tmp_path / "o2.mp4", other)
    wrong_aspect = RadialModel((100, 60), [1, 0, 1e-5], image_size=(200, 100))
    with pytest.raises(ValueError, match="aspect ratio"):
        undistort_video(clip, tmp_path / "o3.mp4", wrong_aspect, rescale_model=True)
    bogus = tmp_path / "bogus.mp4"
    bogus.write_text("not a video at all\n" * 10)
    with pytest.raises(ValueError, match="bogus.mp4: not a readable"):
        undistort_video(bogus, tmp_path / "o4.mp4", model)
    with pytest.raises(FileNotFoundError, match="missing.mp4"):
        undistort_video(tmp_path / "missing.mp4", tmp_path / "o5.mp4", model)
    with pytest.raises(ValueError, match="codec"):
        undistort_video(clip, tmp_path / "o6.mp4", model, codec="no-such-codec")
    with pytest.raises(ValueError, match=r"o7.xyz: cannot write this container"):
        undistort_video(clip, tmp_path / "o7.xyz", model)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bogus.mp4", "out.mp4"]


def test_bitrate_is_checked_up_front_and_applied(clip, model, tmp_path):
    # refused before the input is even opened (here it does not exist)
    for bad in ("fast", -5, 0, True, "M"):
        with pytest.raises(ValueError, match="bitrate: expected a positive number"):
            undistort_video(tmp_path / "missing.mp4", tmp_path / "o.mp4", model, bitrate=bad)
    s = undistort_video(clip, tmp_path / "o.mp4", model, bitrate="150k")
    assert s["frames"] == 24
    with av.open(str(tmp_path / "o.mp4")) as c:
        assert 50e3 < c.streams.video[0].bit_rate < 450e3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.mp4"]


def test_rescaled_model_is_accepted(clip, tmp_path):
    big = RadialModel((96.6, 63.2), [1, 0, 1.5e-5], image_size=(192, 128))
    s = undistort_video(clip, tmp_path / "o.mp4", big, rescale_model=True)
    assert s["frames"] == 24


def test_corrupt_frame_is_reported_then_skipped(tmp_path, model):
    bad = make_corrupt_video(tmp_path)
    with pytest.raises(CorruptVideoError, match=r"bad.mp4: (packet|frame) \d+.*last good frame"):
        undistort_video(bad, tmp_path / "o.mp4", model)
    assert not (tmp_path / "o.mp4").exists()
    s = undistort_video(bad, tmp_path / "o.mp4", model, skip_corrupt=True)
    # every input frame is written or reported: none vanishes silently
    assert s["corrupt_frames"] and s["frames"] + len(s["corrupt_frames"]) >= 24
    assert len(decode_frames(tmp_path / "o.mp4")) == s["frames"]


def test_cli_video_and_image(clip, model, tmp_path, capsys):
    mpath = tmp_path / "model.json"
    model.save(mpath)
    dst = tmp_path / "cli.mp4"
    rc = main(["undistort", str(clip), "--model", str(mpath), "-o", str(dst), "--codec",
               "libx264", "--preset", "veryfast", "--crf", "23", "--quiet"])
    assert rc == 0 and len(decode_frames(dst)) == 24
    rc = main(["undistort", str(clip), "--model", str(mpath), "-o", str(dst), "--quiet"])
    assert rc == 2 and "exists" in capsys.readouterr().err
    # images: same verb, decided by probing (a PNG named .bin still is an image)
    cv2 = pytest.importorskip("cv2")
    img = np.random.default_rng(0).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    src_img = tmp_path / "frame.bin"
    ok, enc = cv2.imencode(".png", img)
    src_img.write_bytes(enc.tobytes())
    assert probe(src_img)["kind"] == "image" and probe(clip)["kind"] == "video"
    out_img = tmp_path / "frame_out.png"
    rc = main(["undistort", str(src_img), "--model", str(mpath), "-o", str(out_img), "-q",
               "--interpolation", "cubic", "--fill", "255,0,0"])
    assert rc == 0
    got = cv2.imread(str(out_img), cv2.IMREAD_UNCHANGED)
    want = Undistorter(model, (96, 64), interpolation="cubic", fill=(0, 0, 255),
                       output="crop")(img)          # the CLI frames with crop by default
    np.testing.assert_array_equal(got, want)
    bad_model = tmp_path / "bad.json"
    bad_model.write_text(json.dumps({"type": "NoSuchModel"}))
    rc = main(["undistort", str(clip), "--model", str(bad_model), "-o", str(tmp_path / "x.mp4")])
    assert rc == 2 and "NoSuchModel" in capsys.readouterr().err


def test_fit_output_and_fill_colour(clip, model, tmp_path):
    dst = tmp_path / "fit.mkv"
    s = undistort_video(clip, dst, model, output="fit", fill=(255, 255, 255), crf=0,
                        interpolation="nearest")
    out = decode_frames(dst)[0]
    u = Undistorter(model, (96, 64), output="fit")
    empty = ~np.isfinite(u.map).all(axis=2) | (u.map[..., 0] < -2) | (u.map[..., 0] > 97)
    if empty.any():
        y = planes(out, layout("yuv420p"))[0][..., 0]
        assert np.all(y[empty] == 235)                   # white, BT.601 limited range
    assert s["frames"] == 24


# -- real clips -------------------------------------------------------------------------------
REAL = [("realshort.mp4", None, {}), ("carphone_pristine.mp4", None, {}),
        ("tree.avi", "out.mkv", {"codec": "libx264"})]


@pytest.mark.parametrize("name,out_name,opts", REAL)
def test_real_clips(shared_data, tmp_path, name, out_name, opts):
    src = shared_data / "video" / name
    if not src.is_file():
        pytest.skip(f"{src} absent")
    info = probe(src)
    w, h = info["size"]
    m = RadialModel((w / 2, h / 2), [1, 0, 0.3 / (w * w)], image_size=(w, h))
    dst = tmp_path / (out_name or name)
    s = undistort_video(src, dst, m, **opts)
    ins, outs = decode_frames(src), decode_frames(dst)
    assert len(outs) == len(ins) == s["frames"]
    assert [round(float(t), 3) for t in frame_times(outs)] == \
        [round(float(t), 3) for t in frame_times(ins)]
    assert [t for t, _ in audio_packets(dst)] == [t for t, _ in audio_packets(src)]


@pytest.mark.slow
def test_real_clip_yuv444_with_mp3(shared_data, tmp_path):
    src = shared_data / "video" / "cockatoo.mp4"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    m = RadialModel((640, 360), [1, 0, 3e-7], image_size=(1280, 720))
    dst = tmp_path / "cockatoo.mp4"
    s = undistort_video(src, dst, m)
    assert s["path"] == "planes" and s["engine_pix_fmt"] == "yuv444p"
    assert s["frames"] == len(decode_frames(src))
    assert audio_packets(dst) == audio_packets(src)


def test_image_fill_refused_with_its_name(model, tmp_path):
    cv2 = pytest.importorskip("cv2")
    from gpudist.video import undistort_image
    src = tmp_path / "in.png"
    cv2.imwrite(str(src), np.full((64, 96, 3), 90, np.uint8))
    before = src.read_bytes()
    for bad in ("red", (1, "x", 3), {"r": 1}):
        with pytest.raises(ValueError, match="fill: expected"):
            undistort_image(src, tmp_path / "out.png", model, fill=bad)
    assert src.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["in.png"]

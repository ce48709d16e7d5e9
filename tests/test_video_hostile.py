"""The video pipeline under hostile input and faults: truncated and corrupt files are errors
naming the last good frame (or, with skip_corrupt, counted), signals leave no file, memory
stays flat over long clips, streams keep their order, the default codec suits the container.
Test clips are made here with PyAV (no ffmpeg program needed)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

av = pytest.importorskip("av")

from gpudist import RadialModel  # noqa: E402
from gpudist.cli import main  # noqa: E402
from gpudist.video import undistort_video  # noqa: E402
from gpudist.video.planes import PlaneEngine  # noqa: E402
from helpers import make_video  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def make_clip(path, n=30, w=64, h=48, faststart=True, audio_first=False):
    """An n-frame libx264 clip (moov first with ``faststart``: a cut keeps the frame table);
    with ``audio_first`` an AAC track is stream #0 and the video #1."""
    opts = {"movflags": "+faststart"} if faststart else {}
    return make_video(path, w=w, h=h, n=n, audio=audio_first, options=opts,
                      audio_first=audio_first, crf=20)


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return make_clip(tmp_path_factory.mktemp("clips") / "fast.mp4")


@pytest.fixture
def model():
    return RadialModel((32, 24), [1, 0, 1e-5])


def cut(src, folder, fraction):
    data = src.read_bytes()
    out = folder / f"cut{int(fraction * 100)}.mp4"
    out.write_bytes(data[:int(len(data) * fraction)])
    return out


@pytest.mark.parametrize("fraction", [0.1, 0.33, 0.6, 0.95])
def test_truncated_video_is_an_error_naming_the_last_good_frame(full, model, tmp_path,
                                                                 fraction):
    src = cut(full, tmp_path, fraction)
    dst = tmp_path / "o.mp4"
    with pytest.raises(ValueError) as exc:
        undistort_video(src, dst, model)
    msg = str(exc.value)
    assert src.name in msg and "NoneType" not in msg
    assert any(s in msg for s in ("last good frame", "truncated or corrupt", "not a readable"))
    assert sorted(p.name for p in tmp_path.iterdir()) == [src.name]


def test_truncated_video_with_skip_corrupt_counts_what_is_missing(full, model, tmp_path):
    src = cut(full, tmp_path, 0.6)
    s = undistort_video(src, tmp_path / "o.mp4", model, skip_corrupt=True)
    with av.open(str(tmp_path / "o.mp4")) as c:
        assert sum(1 for _ in c.decode(c.streams.video[0])) == s["frames"] < 30
    # a packet that cannot be decoded is one frame; frame-threaded decoding reports the same
    # loss as frames dropped after the last good one (how many depends on its threads)
    missing = sum(int(label.split()[0]) for label in s["corrupt_frames"]
                  if "frame(s)" in label)
    missing += sum(1 for label in s["corrupt_frames"] if label.endswith("not decodable"))
    assert s["frames"] + missing == 30                # every frame written or counted
    # labels name distinct places, never the same frame number over and over
    assert len(set(s["corrupt_frames"])) == len(s["corrupt_frames"])


def test_cli_truncated_video_message_names_the_flag(full, model, tmp_path, capsys):
    src = cut(full, tmp_path, 0.6)
    model.save(tmp_path / "m.json")
    rc = main(["undistort", str(src), "-m", str(tmp_path / "m.json"), "-o",
               str(tmp_path / "o.mp4"), "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and "--skip-corrupt" in err and "skip_corrupt" not in err
    rc = main(["undistort", str(src), "-m", str(tmp_path / "m.json"), "-o",
               str(tmp_path / "o.mp4"), "--skip-corrupt"])
    captured = capsys.readouterr()
    assert rc == 0 and "skipped corrupt frames" in captured.err


def test_audio_encoder_for_video_is_named_as_such(full, model, tmp_path):
    with pytest.raises(ValueError, match="expected a video encoder.*'aac', an audio encoder"):
        undistort_video(full, tmp_path / "o.mp4", model, codec="aac")
    with pytest.raises(ValueError, match=r"\.mp4 file cannot hold 'cinepak'"):
        undistort_video(full, tmp_path / "o.mp4", model, codec="cinepak")


def test_an_audio_or_image_container_is_named_and_nothing_is_left(full, model, tmp_path):
    for name in ("o.wav", "o.png"):
        with pytest.raises(ValueError, match=rf"{name}: this container cannot hold libx264 "
                           r"video .*expected a container that can \(\.mp4"):
            undistort_video(full, tmp_path / name, model)
    assert list(tmp_path.iterdir()) == []


def test_stream_order_is_kept(tmp_path, model):
    src = make_clip(tmp_path / "a.mp4", n=12, audio_first=True)
    with av.open(str(src)) as c:
        assert [s.type for s in c.streams] == ["audio", "video"]
    undistort_video(src, tmp_path / "o.mp4", model)
    with av.open(str(tmp_path / "o.mp4")) as c:
        assert [s.type for s in c.streams] == ["audio", "video"]


def test_cinepak_avi_to_mp4_picks_a_codec_mp4_holds(shared_data, tmp_path):
    src = shared_data / "video" / "tree.avi"
    s = undistort_video(src, tmp_path / "t.mp4", RadialModel((160, 120), [1, 0, 1e-6]))
    assert s["codec"] == "libx264"
    # the AVI header claims 444 frames and holds 68: said, not hidden
    assert s["container_frames"] == 444 and s["frames"] == 68
    assert any("fewer than its container claimed (444)" in w for w in s["warnings"])


def test_profile_events_are_folded_memory_stays_flat(tmp_path, model, monkeypatch):
    src = make_clip(tmp_path / "long.mp4", n=2000, w=32, h=24, faststart=False)
    engines, pending, rss = [], [], []
    real_init = PlaneEngine.__init__

    def init(self, *a, **k):
        real_init(self, *a, **k)
        engines.append(self)
    monkeypatch.setattr(PlaneEngine, "__init__", init)

    def watch(done):
        pending.append(len(engines[0]._pending_profile))
        if done in (400, 1990):
            with open("/proc/self/statm") as f:
                rss.append(int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE"))
    s = undistort_video(src, tmp_path / "o.mp4", RadialModel((16, 12), [1, 0, 1e-4]),
                        callback=watch, preset="ultrafast", profile=True)
    assert s["frames"] == 2000
    assert max(pending) <= 4                     # totals, not one record per frame
    assert rss[1] - rss[0] < 30e6
    assert s["stages"]["undistort"] > 0


SCRIPT = """
import sys
from gpudist.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("signals", [("SIGINT", "SIGINT"), ("SIGHUP",), ("SIGTERM", "SIGINT")])
def test_signals_leave_no_file(shared_data, tmp_path, signals):
    src = shared_data / "video" / "bikes.mp4"
    RadialModel((320, 136), [1, 0, 1e-6]).save(tmp_path / "m.json")
    dst = tmp_path / "o.mp4"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, "undistort", str(src), "-m",
                             str(tmp_path / "m.json"), "-o", str(dst), "-q"], env=env,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not any(".gpudist-" in p.name
                                             for p in tmp_path.iterdir()):
        time.sleep(0.02)
    for i, name in enumerate(signals):
        if i:
            time.sleep(0.05)
        proc.send_signal(getattr(signal, name))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_very_slow_encoders_are_warned_about():
    from gpudist.video.encoder import _encoder_warnings
    assert any("cinepak" in w for w in _encoder_warnings("cinepak", {}))
    assert any("placebo" in w for w in _encoder_warnings("libx264", {"preset": "placebo"}))
    assert _encoder_warnings("libx264", {"preset": "veryfast"}) == []


def test_a_timecode_track_is_reported_as_the_output_holds_it(tmp_path):
    """MOV and MP4 muxers write the timecode track again from the video's tag (kept): it is
    reported among the copied streams there, and as dropped where the output has none."""
    av = pytest.importorskip("av")
    src = tmp_path / "tc.mov"
    with av.open(str(src), "w") as c:
        v = c.add_stream("libx264", rate=25)
        v.width, v.height, v.pix_fmt = 64, 48, "yuv420p"
        v.metadata["timecode"] = "01:00:00:00"
        for i in range(5):
            frame = av.VideoFrame(64, 48, "yuv420p")
            frame.pts = i
            for packet in v.encode(frame):
                c.mux(packet)
        for packet in v.encode():
            c.mux(packet)
    with av.open(str(src)) as c:
        assert [s.type for s in c.streams] == ["video", "data"]   # the muxer's tmcd track
    model = RadialModel((31.5, 23.5), [1, 0, 1e-5])
    for ext, has_track in ((".mov", True), (".mp4", True), (".mkv", False)):
        s = undistort_video(src, tmp_path / f"o{ext}", model)
        with av.open(str(tmp_path / f"o{ext}")) as c:
            assert ("data" in [st.type for st in c.streams]) is has_track
        label = "#1 data timecode 01:00:00:00 (written again from the video's tag)"
        assert (s["copied_streams"], s["dropped_streams"]) == (
            ([label], []) if has_track else ([], ["#1 data"]))

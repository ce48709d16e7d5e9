"""The video job's parts: the thread budget, the probe's result passed down, device profiling
on request, output frames reused, the summary's thread counts and undistort share."""
import numpy as np
import pytest

av = pytest.importorskip("av")

from gpudist import RadialModel, undistort_video  # noqa: E402
from gpudist.video import probe  # noqa: E402
from gpudist.video.threads import ThreadBudget  # noqa: E402
from helpers import make_video  # noqa: E402


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return make_video(tmp_path_factory.mktemp("clip") / "in.mp4", n=12)


@pytest.fixture
def model():
    return RadialModel((48.3, 31.6), [1, 0, 6e-5], image_size=(96, 64))


def test_budget_gives_the_encoder_x264s_share_the_device_a_core_each_the_decoder_half():
    assert ThreadBudget.for_cores(1) == ThreadBudget(1, 1, 1, 1)
    assert ThreadBudget.for_cores(2) == ThreadBudget(2, 1, 2, 3)
    assert ThreadBudget.for_cores(3) == ThreadBudget(3, 1, 3, 4)
    assert ThreadBudget.for_cores(16) == ThreadBudget(16, 8, 16, 24)
    assert ThreadBudget.for_cores().cores >= 1
    with pytest.raises(ValueError, match="positive integer, got 0"):
        ThreadBudget.for_cores(0)


def test_budget_asks_pocl_only_when_the_environment_does_not_say(monkeypatch):
    monkeypatch.setenv("POCL_MAX_PTHREAD_COUNT", "7")
    assert ThreadBudget.for_cores(2).claim_device_threads() == "7"
    monkeypatch.delenv("POCL_MAX_PTHREAD_COUNT")
    assert ThreadBudget.for_cores(2).claim_device_threads() == "2"


def test_summary_names_threads_and_the_undistort_share(clip, model, tmp_path):
    s = undistort_video(clip, tmp_path / "o.mp4", model, threads=ThreadBudget(2, 1, 1, 3))
    assert {k: s["threads"][k] for k in ("cores", "decoder", "encoder")} == \
        {"cores": 2, "decoder": 1, "encoder": 3}
    assert s["threads"]["device"] is None or s["threads"]["device"] >= 1
    assert 0 < s["undistort_share"] < 1
    assert s["undistort_share"] == pytest.approx(s["stages"]["undistort"] / s["seconds"])
    assert not any(k.startswith("device_") for k in s["stages"])     # profiling is opt-in
    s = undistort_video(clip, tmp_path / "p.mp4", model, threads=1, profile=True)
    assert s["threads"]["encoder"] == 1 and s["stages"]["device_kernel"] > 0
    with pytest.raises(TypeError, match="threads: expected a ThreadBudget"):
        undistort_video(clip, tmp_path / "q.mp4", model, threads="two")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.mp4", "p.mp4"]


def test_probe_result_reads_as_fields_and_keys(clip):
    info = probe(clip)
    assert info.kind == info["kind"] == "video" and info["size"] == (96, 64)
    with pytest.raises(KeyError):
        info["nothing"]


def test_a_file_is_probed_once(clip, model, tmp_path, monkeypatch):
    import importlib
    from gpudist import files
    from gpudist.video import pipeline
    probing = importlib.import_module("gpudist.video.probe")   # the module, not the function
    calls = []

    def counting(path):
        calls.append(path)
        return real(path)
    real = probing.probe
    monkeypatch.setattr(probing, "probe", counting)
    monkeypatch.setattr(pipeline, "probe", counting)
    s = files.undistort_file(clip, tmp_path / "o.mp4", model)
    assert s["kind"] == "video" and s["frames"] == 12 and len(calls) == 1


def test_output_frames_are_reused_not_reallocated(clip, model, tmp_path, monkeypatch):
    from types import SimpleNamespace
    from gpudist.video import planes
    made = []

    def counting(*size_and_format):
        made.append(size_and_format)
        return av.VideoFrame(*size_and_format)
    monkeypatch.setattr(planes, "require", lambda *a: SimpleNamespace(VideoFrame=counting))
    s = undistort_video(clip, tmp_path / "o.mp4", model, preset="ultrafast")
    assert s["frames"] == 12
    assert 0 < len(made) < 12          # frames in flight are new, the rest come back
    with av.open(str(tmp_path / "o.mp4")) as c:
        first = next(c.decode(video=0)).to_ndarray(format="gray")
    assert np.ptp(first) > 0

"""Many files into one folder (gpudist.batch, ``gpudist undistort IN... -o DIR/``): outputs
equal to the single-file path, one map per (model, size), the manifest, resume, exit status,
collisions and the output rules. Dask runs are in test_batch_dask.py."""
import importlib.util
import json
import shutil
import sys

import numpy as np
import pytest

from gpudist.batch import undistort_files, worker
from gpudist.cli import main
from gpudist.cli_rules import EXIT_BAD_INPUT, EXIT_FILES_FAILED, EXIT_OK
from gpudist.imageio import read_image, write_image
from gpudist.models import RadialModel
from gpudist.video import undistort_file

from helpers import make_video


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """src/: three 64x48 and two 80x60 rendered photos (grey, RGB, 16-bit) and a 24-frame
    clip; a model.json beside it."""
    root = tmp_path_factory.mktemp("batch")
    src = root / "src"
    src.mkdir()
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:48, 0:64]
    write_image(src / "a.png", ((xx // 4 + yy // 4) % 2 * 200 + 20).astype(np.uint8))
    write_image(src / "b.png", rng.integers(0, 256, (48, 64, 3), dtype=np.uint8))
    write_image(src / "c.tif", rng.integers(0, 65536, (48, 64), dtype=np.uint16))
    write_image(src / "d.png", rng.integers(0, 256, (60, 80, 3), dtype=np.uint8))
    write_image(src / "e.jpg", rng.integers(0, 256, (60, 80, 3), dtype=np.uint8))
    make_video(src / "clip.mp4", w=64, h=48, n=24, audio=False)
    (src / "notes.txt").write_text("not a photo: folders give images and videos only")
    RadialModel((32, 24), [1.0, 0.0, 4e-5]).save(root / "model.json")
    return root


def _rows(folder):
    return [json.loads(line) for line in (folder / "manifest.jsonl").read_text().splitlines()]


def test_folder_matches_single_file_path_with_one_map_per_size(rendered, tmp_path):
    built = worker.CACHE.built
    rows = undistort_files([rendered / "src"], tmp_path / "out", rendered / "model.json",
                           interpolation="cubic")
    assert [r["status"] for r in rows] == ["done"] * 6
    assert [r["input"].rsplit("/", 1)[1] for r in rows] == [
        "a.png", "b.png", "c.tif", "clip.mp4", "d.png", "e.jpg"]
    assert worker.CACHE.built - built == 2              # 64x48 (photos and clip) and 80x60
    assert {r["frames"] for r in rows if r["kind"] == "image"} == {1}
    assert [r["frames"] for r in rows if r["kind"] == "video"] == [24]
    for name in ("a.png", "b.png", "c.tif", "d.png"):           # lossless: bit for bit
        undistort_file(rendered / "src" / name, tmp_path / name, rendered / "model.json",
                       interpolation="cubic")
        np.testing.assert_array_equal(read_image(tmp_path / "out" / name),
                                      read_image(tmp_path / name))
    assert _rows(tmp_path / "out") == rows
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        ["a.png", "b.png", "c.tif", "clip.mp4", "d.png", "e.jpg", "manifest.jsonl"])


def test_a_batch_lists_its_output_folder_twice_whatever_its_size(rendered, tmp_path,
                                                                   monkeypatch):
    """Stale temporary files of a dead run are swept once before the files and once after
    them, not once per file (a listing per file is quadratic over a large folder)."""
    import os
    import subprocess
    from gpudist import _atomic
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = out / f".a.gpudist-{dead}-1.png"
    stale.write_bytes(b"partial")
    listed, listdir = [], os.listdir
    monkeypatch.setattr(_atomic.os, "listdir", lambda p: listed.append(p) or listdir(p))
    files = [rendered / "src" / n for n in ("a.png", "b.png", "c.tif", "d.png", "e.jpg")]
    rows = undistort_files(files, out, rendered / "model.json")
    assert [r["status"] for r in rows] == ["done"] * 5
    assert [str(p) for p in listed] == [str(out)] * 2 and not stale.exists()


def test_cli_resumes_counts_skipped_and_reports_a_corrupt_file(rendered, tmp_path, capsys):
    src = tmp_path / "src"
    shutil.copytree(rendered / "src", src)
    (src / "bad.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    shutil.copyfile(rendered / "src" / "clip.mp4", src / "cut.mp4")
    with open(src / "cut.mp4", "r+b") as f:
        f.truncate(1500)                                    # the header and nothing more
    out, model = tmp_path / "out", str(rendered / "model.json")
    rc = main(["undistort", str(src / "*.png"), str(src / "bad.jpg"), str(src / "cut.mp4"),
               str(src / "clip.mp4"), "-m", model, "-o", f"{out}/", "-q"])
    assert rc == EXIT_FILES_FAILED
    rows = {r["input"].rsplit("/", 1)[1]: r for r in _rows(out)}
    assert [rows[n]["status"] for n in ("a.png", "b.png", "d.png", "clip.mp4")] == ["done"] * 4
    for name in ("bad.jpg", "cut.mp4"):
        assert rows[name]["status"] == "failed" and rows[name]["frames"] == 0
        assert rows[name]["error"].startswith("ValueError: ") and name in rows[name]["error"]
        assert not (out / name).exists()
    assert "2 of 6 files failed" in capsys.readouterr().err
    (src / "bad.jpg").unlink()
    shutil.copyfile(rendered / "src" / "e.jpg", src / "bad.jpg")     # mended
    before = (out / "a.png").stat().st_mtime_ns
    rc = main(["undistort", str(src / "*.png"), str(src / "bad.jpg"), "-m", model,
               "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == EXIT_OK and (out / "a.png").stat().st_mtime_ns == before
    assert f"{src / 'a.png'}: skipped" in text and f"{src / 'bad.jpg'} -> {out / 'bad.jpg'}" \
        in text
    assert "4 files: 1 done, 3 skipped, 0 failed" in text
    rows = {r["input"].rsplit("/", 1)[1]: r for r in _rows(out)}
    assert len(rows) == 6 and rows["bad.jpg"]["status"] == "done"     # one row per input
    assert rows["cut.mp4"]["status"] == "failed"


def test_only_a_vouched_output_is_skipped(rendered, tmp_path):
    src, out, model = rendered / "src", tmp_path / "out", rendered / "model.json"
    files = [src / "a.png", src / "b.png", src / "d.png"]
    undistort_files(files, out, model)
    with open(out / "manifest.jsonl", "a") as f:
        f.write('{"input": "torn')                            # a killed writer's last line
    (out / "b.png").write_bytes(b"someone else's file")        # not what the row vouches for
    rows = undistort_files(files, out, model)
    assert [r["status"] for r in rows] == ["skipped", "failed", "skipped"]
    assert "exists" in rows[1]["error"] and "overwrite=True" in rows[1]["error"]
    assert (out / "b.png").read_bytes() == b"someone else's file"
    rows = undistort_files(files, out, model, interpolation="nearest")   # other settings
    assert [r["status"] for r in rows] == ["failed"] * 3
    rows = undistort_files(files, out, model, overwrite=True, interpolation="nearest")
    assert [r["status"] for r in rows] == ["done"] * 3
    assert read_image(out / "b.png").shape == (48, 64, 3)
    assert [r["status"] for r in undistort_files(files, out, model,
                                                 interpolation="nearest")] == ["skipped"] * 3


def test_an_interrupted_batch_resumes(rendered, tmp_path):
    src, out, model = rendered / "src", tmp_path / "out", rendered / "model.json"

    def interrupt(done):
        if done == 5:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        undistort_files([src], out, model, callback=interrupt, threads=2)
    rows = {r["input"].rsplit("/", 1)[1]: r for r in _rows(out)}
    assert "clip.mp4" not in rows and all(r["status"] == "done" for r in rows.values())
    left = sorted(p.name for p in out.iterdir())
    assert left == sorted(list(rows) + ["manifest.jsonl"])     # nothing half-written
    again = undistort_files([src], out, model)
    assert {r["input"].rsplit("/", 1)[1]: r["status"] for r in again} == {
        n: ("skipped" if n in rows else "done") for n in
        ("a.png", "b.png", "c.tif", "clip.mp4", "d.png", "e.jpg")}


def test_inputs_are_never_written_and_names_do_not_collide(rendered, tmp_path, capsys):
    src, model = rendered / "src", str(rendered / "model.json")
    other = tmp_path / "other"
    other.mkdir()
    shutil.copyfile(src / "a.png", other / "a.png")
    rc = main(["undistort", str(src / "a.png"), str(other / "a.png"), "-m", model,
               "-o", str(tmp_path / "out")])
    assert rc == EXIT_BAD_INPUT and "would both be written as" in capsys.readouterr().err
    rc = main(["undistort", str(src / "a.png"), str(src / "b.png"), "-m", model,
               "-o", str(other)])                    # other/a.png exists (not an input)
    assert rc == EXIT_FILES_FAILED and (other / "b.png").is_file()
    assert (other / "a.png").read_bytes() == (src / "a.png").read_bytes()
    assert "pass --overwrite" in capsys.readouterr().out
    rc = main(["undistort", str(src / "a.png"), str(src / "b.png"), "-m", model, "-o",
               str(src), "--overwrite"])
    assert rc == EXIT_BAD_INPUT and "is the input" in capsys.readouterr().err
    assert not (src / "manifest.jsonl").exists()
    rc = main(["undistort", str(src / "a.png"), str(src / "b.png"), "-m", model,
               "-o", str(src / "a.png")])
    assert rc == EXIT_BAD_INPUT and "is a file; expected a folder" in capsys.readouterr().err
    rc = main(["undistort", str(tmp_path / "none*.png"), "-m", model, "-o", f"{tmp_path}/o/"])
    assert rc == EXIT_BAD_INPUT and "matching this pattern" in capsys.readouterr().err


def test_one_input_into_a_folder(rendered, tmp_path, capsys):
    rc = main(["undistort", str(rendered / "src" / "d.png"), "-m",
               str(rendered / "model.json"), "-o", f"{tmp_path}/", "-q"])
    assert rc == EXIT_OK and capsys.readouterr().out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.png", "manifest.jsonl"]
    rc = main(["undistort", str(rendered / "src" / "d.png"), "-m",
               str(rendered / "model.json"), "-o", str(tmp_path / "e.png"), "--jobs", "2"])
    assert rc == EXIT_BAD_INPUT and "--jobs goes with several inputs" in capsys.readouterr().err


@pytest.mark.slow
def test_process_pool_without_dask(rendered, tmp_path, capsys):
    rc = main(["undistort", str(rendered / "src"), "-m", str(rendered / "model.json"),
               "-o", str(tmp_path / "out"), "--jobs", "2", "--cluster", "processes", "-q"])
    assert rc == EXIT_OK
    rows = _rows(tmp_path / "out")
    assert [r["status"] for r in rows] == ["done"] * 6
    assert len({r["worker"] for r in rows}) == 2                 # both processes took files


def test_jobs_default_to_a_local_cluster_or_processes_without_dask(monkeypatch):
    from gpudist.batch import default_cluster, open_client
    assert default_cluster(1) is None
    has_dask = importlib.util.find_spec("distributed") is not None
    assert default_cluster(2) == ("local" if has_dask else "processes")
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert default_cluster(2) == "processes"
    with pytest.raises(ValueError, match="expected a scheduler or a cluster, got both"):
        with open_client(2, scheduler="tcp://h:8786", cluster="local"):
            pass
    with pytest.raises(ValueError, match="cluster: expected one of local, processes"):
        with open_client(2, cluster="slurm"):
            pass


class _Handshake:
    """Stands in for distributed's Client where its handshake assertion fails the first
    ``fails`` connections (the race CONNECT_TRIES names cannot be provoked on purpose)."""

    def __init__(self, fails, error=AssertionError):
        self.fails, self.error, self.calls = fails, error, 0

    def Client(self, address):
        self.calls += 1
        if self.calls <= self.fails:
            raise self.error()
        return ("client", address)


def test_connecting_to_a_scheduler_is_retried_only_on_the_handshake_assertion():
    from gpudist.batch import schedule
    ok = _Handshake(fails=schedule.CONNECT_TRIES - 1)
    assert schedule._connect(ok, "tcp://x:1") == ("client", "tcp://x:1")
    assert ok.calls == schedule.CONNECT_TRIES
    with pytest.raises(AssertionError):
        schedule._connect(_Handshake(fails=schedule.CONNECT_TRIES), "tcp://x:1")
    refused = _Handshake(fails=1, error=OSError)
    with pytest.raises(OSError):
        schedule._connect(refused, "tcp://x:1")
    assert refused.calls == 1

"""The CLI's one set of output rules, held for every verb: an input is never written (not
through a symlink, ``..`` or a hard link), an existing file is replaced only with
``--overwrite``, two outputs never share a path, the final move never replaces a file that
appeared meanwhile, and temporary files of killed runs are recognised and removed."""
import hashlib
import os
import shutil

import numpy as np
import pytest

from gpudist import RadialModel
from gpudist._atomic import commit, sweep_stale, temp_beside, write_text
from gpudist.cli import build_parser, main
from gpudist.cli_rules import EXIT_BAD_INPUT, Outputs

cv2 = pytest.importorskip("cv2")


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def snapshot(folder):
    return {p.name: digest(p) for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def photos(shared_data, tmp_path):
    """Six chessboard photos copied into tmp_path/d (the inputs of the calibrate cases)."""
    d = tmp_path / "d"
    d.mkdir()
    for i in range(1, 7):
        shutil.copy(shared_data / "chessboard_opencv" / f"left0{i}.jpg", d)
    return d


def test_undistort_dir_on_the_inputs_folder_writes_no_input(photos, tmp_path, capsys):
    before = snapshot(photos)
    rc = main(["calibrate", *map(str, sorted(photos.iterdir())), "--board", "9x6", "-o",
               str(tmp_path / "cam.json"), "--undistort-dir", str(photos)])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT and "inputs are never written" in err
    assert snapshot(photos) == before and not (tmp_path / "cam.json").exists()
    # through ../ and through a symlink to the folder: the same refusal
    (tmp_path / "link").symlink_to(photos)
    for out_dir in (photos / ".." / "d", tmp_path / "link"):
        rc = main(["calibrate", *map(str, sorted(photos.iterdir())), "--board", "9x6", "-o",
                   str(tmp_path / "cam.json"), "--undistort-dir", str(out_dir), "--overwrite"])
        assert rc == EXIT_BAD_INPUT and "inputs are never written" in capsys.readouterr().err
    assert snapshot(photos) == before


def test_undistort_dir_refuses_two_inputs_of_one_name(photos, tmp_path, capsys):
    b = tmp_path / "b"
    b.mkdir()
    for i in (1, 2, 3):
        shutil.copy(photos / f"left0{i}.jpg", b)
    images = [str(photos / f"left0{i}.jpg") for i in (1, 2, 3)] + \
        [str(b / f"left0{i}.jpg") for i in (1, 2, 3)]
    rc = main(["calibrate", *images, "--board", "9x6", "-o", str(tmp_path / "cam.json"),
               "--undistort-dir", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT and "would both be written as" in err and "left01.jpg" in err
    assert not (tmp_path / "out").exists()


def test_undistort_dir_counts_what_it_wrote(photos, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["calibrate", *map(str, sorted(photos.iterdir())), "--board", "9x6", "-o",
               str(tmp_path / "cam.json"), "--undistort-dir", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert f"{len(list(out.iterdir()))} undistorted images written" in text
    assert len(list(out.iterdir())) == 6


@pytest.mark.parametrize("case", ["output_is_input", "existing_output", "overwrite_input"])
def test_calibrate_output_rules(photos, tmp_path, capsys, case):
    images = list(map(str, sorted(photos.iterdir())))
    existing = tmp_path / "cam.json"
    existing.write_text("keep me")
    argv = {"output_is_input": ["-o", images[0]],
            "existing_output": ["-o", str(existing)],
            "overwrite_input": ["-o", images[0], "--overwrite"]}[case]
    before = snapshot(tmp_path)
    rc = main(["calibrate", *images, "--board", "9x6", *argv])
    err = capsys.readouterr().err
    assert rc == EXIT_BAD_INPUT
    assert ("exists" in err) if case == "existing_output" else ("is the input" in err)
    assert snapshot(tmp_path) == before


def test_fit_never_replaces_its_lines_file_or_photo(shared_data, tmp_path, capsys):
    lines = tmp_path / "L.txt"
    shutil.copy(shared_data / "lines_ipol130" / "building_lines_a.txt", lines)
    photo = tmp_path / "photo.png"
    cv2.imwrite(str(photo), np.full((712, 1072), 128, np.uint8))
    before = snapshot(tmp_path)
    cases = [["--lines", str(lines), "--size", "1072x712", "-o", str(lines)],
             ["--lines", str(lines), "-o", str(tmp_path / "m.json"), "--image", str(photo),
              "--undistorted", str(photo)],
             [str(photo), "-o", str(tmp_path / "m.json"), "--undistorted", str(photo)],
             ["--lines", str(lines), "--size", "1072x712", "-o", str(lines), "--overwrite"],
             ["--lines", str(lines), "--size", "1072x712", "-o", str(tmp_path / "m.json"),
              "--image", str(photo), "--undistorted", str(tmp_path / "m.json")]]
    for argv in cases:
        assert main(["fit", *argv]) == EXIT_BAD_INPUT, argv
        err = capsys.readouterr().err
        assert "is the input" in err or "is also the output" in err, err
    assert snapshot(tmp_path) == before


def test_fit_existing_output_needs_overwrite(shared_data, tmp_path, capsys):
    lines = shared_data / "lines_ipol130" / "building_lines_a.txt"
    out = tmp_path / "m.json"
    out.write_text("keep me")
    argv = ["fit", "--lines", str(lines), "--size", "1072x712", "-o", str(out)]
    assert main(argv) == EXIT_BAD_INPUT
    assert "--overwrite" in capsys.readouterr().err and out.read_text() == "keep me"
    assert main(argv + ["--overwrite"]) in (0, 3)
    assert RadialModel.load(out).image_size == (1072, 712)


def test_hard_link_to_an_input_is_the_input(tmp_path):
    src = tmp_path / "in.png"
    src.write_bytes(b"x")
    os.link(src, tmp_path / "same.png")
    with pytest.raises(ValueError, match="is the input"):
        Outputs([src], overwrite=True).claim(tmp_path / "same.png", "-o")


def test_every_writing_verb_has_one_o_and_overwrite():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "verb")
    for verb in ("undistort", "fit", "calibrate"):
        opts = {s for a in sub.choices[verb]._actions for s in a.option_strings}
        assert {"-o", "--overwrite"} <= opts, verb
        assert "exit status: 0" in sub.choices[verb].format_help()
    assert "--framing" in sub.choices["undistort"].format_help()
    assert "3 the result is undetermined" in " ".join(parser.format_help().split())
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0


def test_final_move_never_replaces_a_file_that_appeared(tmp_path):
    dst = tmp_path / "out.json"
    tmp = temp_beside(dst)
    tmp.write_text("mine")
    dst.write_text("the other run's")                      # appeared during the write
    with pytest.raises(FileExistsError, match="appeared while this run was writing"):
        commit(tmp, dst, overwrite=False)
    assert dst.read_text() == "the other run's" and not tmp.exists()
    write_text(dst, "replaced on request", overwrite=True)
    assert dst.read_text() == "replaced on request"


def test_two_writers_of_one_new_output_one_wins(tmp_path):
    import threading
    dst = tmp_path / "race.txt"
    results, barrier = [], threading.Barrier(2)

    def run(text):
        tmp = temp_beside(dst).with_name(f".race.gpudist-{os.getpid()}-{text}.txt")
        tmp.write_text(text)
        barrier.wait()
        try:
            commit(tmp, dst, overwrite=False)
            results.append(("won", text))
        except FileExistsError:
            results.append(("refused", text))

    threads = [threading.Thread(target=run, args=(t,)) for t in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(r[0] for r in results) == ["refused", "won"]
    assert dst.read_text() == next(t for r, t in results if r == "won")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["race.txt"]


def test_stale_temporary_files_of_dead_runs_are_removed(tmp_path):
    import subprocess
    import sys
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = tmp_path / f".out.gpudist-{dead}-140000.mp4"
    mine = temp_beside(tmp_path / "out.mp4")
    other = tmp_path / f".other.gpudist-{dead}-1.mp4"
    for p in (stale, mine, other):
        p.write_bytes(b"partial")
    assert sweep_stale(tmp_path / "out.mp4") == [stale]
    assert mine.exists() and other.exists() and not stale.exists()
    mine.unlink()


def test_png_write_failure_is_the_disk_not_the_format(tmp_path, monkeypatch):
    import errno
    from pathlib import Path

    from gpudist.imageio import write_image

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))
    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(OSError, match="No space left") as exc:
        write_image(tmp_path / "o.png", np.zeros((8, 8), np.uint8))
    assert "format" not in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_empty_or_folder_output_paths_are_refused(tmp_path):
    model = RadialModel((4, 4), [1, 0, 1e-3])
    for bad, err in (("", ValueError), (None, TypeError), (tmp_path, ValueError)):
        with pytest.raises(err, match="path"):
            model.save(bad)


def test_output_framing_flag_is_a_deprecated_alias_of_framing(tmp_path, capsys, monkeypatch):
    import gpudist.files as files
    seen = {}

    def fake(src, dst, model, **opts):
        seen.update(opts)
        return {"kind": "image", "output": str(dst), "size": (2, 2), "dtype": "uint8",
                "seconds": 0.0}
    monkeypatch.setattr(files, "undistort_file", fake)
    (tmp_path / "in.png").write_bytes(b"")
    rc = main(["undistort", str(tmp_path / "in.png"), "-m", "m.json", "-o",
               str(tmp_path / "o.png"), "--output", "fit", "-q"])
    assert rc == 0 and seen["output"] == "fit"
    assert "--output is deprecated; use --framing" in capsys.readouterr().err
    rc = main(["undistort", str(tmp_path / "in.png"), "-m", "m.json", "-o",
               str(tmp_path / "o.png"), "--framing", "crop", "-q"])
    assert rc == 0 and seen["output"] == "crop" and capsys.readouterr().err == ""

"""The gpudist command's exit: the status of :func:`gpudist.cli.main` reaches the shell with
stdout and stderr complete, the interpreter's teardown skipped only when nothing is left to
finish (no thread but daemons, no child process)."""
import os
import subprocess
import sys
import threading

import pytest

from gpudist import cli


class _Ended(Exception):
    pass


def test_the_status_and_the_output_reach_the_shell(tmp_path):
    run = subprocess.run([sys.executable, "-m", "gpudist", "undistort", str(tmp_path / "no.mp4"),
                          "--model", str(tmp_path / "m.json"), "-o", str(tmp_path / "o.mp4")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == cli.EXIT_BAD_INPUT
    assert "no.mp4: no such file" in run.stderr
    run = subprocess.run([sys.executable, "-m", "gpudist", "--version"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.startswith("gpudist ")


def test_the_short_exit_flushes_and_passes_the_status(monkeypatch, capsys):
    ended = []

    def fake_exit(status):
        ended.append(status)
        raise _Ended
    monkeypatch.setattr(os, "_exit", fake_exit)
    monkeypatch.setattr(cli, "_nothing_left", lambda: True)   # whatever else this test run holds
    print("last words", end="")                  # unflushed: the short exit flushes it
    with pytest.raises(_Ended):
        cli.end_process(3)
    assert ended == [3] and capsys.readouterr().out == "last words"


def test_a_thread_still_running_gets_the_normal_exit(monkeypatch):
    monkeypatch.setattr(os, "_exit", lambda status: pytest.fail("teardown skipped"))
    release = threading.Event()
    worker = threading.Thread(target=release.wait)          # not a daemon: exit joins it
    worker.start()
    try:
        assert not cli._nothing_left()
        with pytest.raises(SystemExit) as ended:
            cli.end_process(4)
        assert ended.value.code == 4
    finally:
        release.set()
        worker.join()

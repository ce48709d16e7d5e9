"""A batch of real photos and clips on a two-worker Dask LocalCluster, one worker killed in the
middle of a clip: no partial output is left, the scheduler runs the clip again on a live
worker, every file ends done in the manifest but a corrupt one, whose error comes back in its
row; then the command line on the same cluster by its address (--scheduler)."""
import functools
import json
import os
import signal
import time

import pytest

distributed = pytest.importorskip("distributed")

from gpudist.batch import open_client, undistort_files  # noqa: E402
from gpudist.batch.worker import dask_task  # noqa: E402
from gpudist.cli import main  # noqa: E402
from gpudist.cli_rules import EXIT_OK  # noqa: E402
from gpudist.models import RadialModel  # noqa: E402
from gpudist.video import probe  # noqa: E402

PHOTOS = ("left01.jpg", "left02.jpg", "right01.jpg")
CLIPS = ("realshort.mp4", "carphone_pristine.mp4")


def kill_first_attempt(marker, done):
    """The frame callback of a clip: at its 10th frame, the first clip there (it makes
    ``marker``) writes its process id and task key into it and kills its own worker."""
    if done != 10:
        return
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    from distributed.worker import thread_state          # the key of this thread's task
    os.write(fd, f"{os.getpid()} {thread_state.key}".encode())
    os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)


def _retry_after_lost_row(client, src, out, model):
    """A task run again after its worker wrote the output and was lost before its row came
    back (the output is newer than the batch's plan): the retry redoes it; an output older
    than the plan is someone else's and is refused."""
    out.mkdir()
    dst = out / src.name
    statuses = []
    for planned_ns in (time.time_ns(), None):
        dst.write_bytes(b"an earlier attempt's output")
        planned_ns = planned_ns or time.time_ns() + 10**9
        row = client.submit(dask_task, str(src), str(dst), model, {"overwrite": False, "sweep": False},
                            "retry", planned_ns, pure=False).result()
        statuses.append(row["status"])
    assert dst.read_bytes() == b"an earlier attempt's output"      # the refused one is kept
    return statuses


@pytest.mark.slow
def test_worker_killed_mid_clip_is_retried_without_partial_output(shared_data, tmp_path):
    (tmp_path / "bad.jpg").write_bytes(b"\xff\xd8\xff not a photo")
    files = [shared_data / "chessboard_opencv" / n for n in PHOTOS] + [
        shared_data / "video" / n for n in CLIPS] + [tmp_path / "bad.jpg"]
    model = RadialModel((160, 120), [1.0, 0.0, 1e-6])
    marker = tmp_path / "killed"
    out = tmp_path / "out"
    with open_client(jobs=2, cluster="local") as client:
        assert len(client.scheduler_info()["workers"]) == 2
        rows = undistort_files(files, out, model, client=client,
                               callback=functools.partial(kill_first_attempt, str(marker)))
        model.save(tmp_path / "model.json")
        client.wait_for_workers(2, timeout=60)      # the killed worker restarted
        rc = main(["undistort", str(files[0]), str(files[1]), "-m", str(tmp_path / "model.json"),
                   "-o", str(tmp_path / "cli"), "--scheduler", client.scheduler.address, "-q"])
        assert rc == EXIT_OK and sorted(p.name for p in (tmp_path / "cli").iterdir()) == \
            sorted([PHOTOS[0], PHOTOS[1], "manifest.jsonl"])
        retried = _retry_after_lost_row(client, files[0], tmp_path / "retry", model)
    assert retried == ["done", "failed"]
    pid, key = marker.read_text().split()           # the kill happened, in a worker process
    assert pid != str(os.getpid())
    lost = rows[int(key.rsplit("-", 1)[1])]         # the file it was on, by its task index
    assert lost["kind"] == "video" and not lost["worker"].endswith(f":{pid}")
    assert [r["status"] for r in rows] == ["done"] * 5 + ["failed"], [r["error"] for r in rows]
    assert rows[5]["error"].startswith("ValueError: ") and "bad.jpg" in rows[5]["error"]
    by_name = {os.path.basename(r["input"]): r for r in rows}
    for name in CLIPS:                  # both clips reach frame 10: the first one there died
        assert probe(out / name)["frames"] == by_name[name]["frames"]
        assert by_name[name]["frames"] == probe(shared_data / "video" / name)["frames"]
    assert sorted(p.name for p in out.iterdir()) == sorted(PHOTOS + CLIPS + ("manifest.jsonl",))
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert [json.loads(line)["status"] for line in lines] == ["done"] * 5 + ["failed"]

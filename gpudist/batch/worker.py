"""What runs per file, in this process or in a worker: the single-file undistortion with one
Undistorter per (model, size, settings) kept by the process, returning the file's manifest row
(an error becomes a failed row; only the loss of the process itself escapes)."""
import json
import numbers
import os
import socket
import threading
import time
from collections import OrderedDict

from ..undistort import Undistorter
from . import single
from .manifest import DONE, FAILED, make_row, stamp

#: Undistorters a process keeps (each holds its map on the device, 8-16 bytes a pixel)
CACHE_SIZE = 4
#: Dask event topic of the frame counts of files in flight: (input, frames so far)
FRAMES_TOPIC = "gpudist-batch-frames"


def _plain(value):
    tolist = getattr(value, "tolist", None)
    return tolist() if tolist is not None else repr(value)


class MapCache:
    """Called as the Undistorter class is; builds one Undistorter per distinct arguments (the
    model by its content, so a model rescaled per file is the same model) and returns it
    again afterwards, the least recently used dropped beyond ``size``."""

    def __init__(self, size=CACHE_SIZE):
        self.size = size
        self.built = 0
        self._kept = OrderedDict()
        self._lock = threading.Lock()

    def __call__(self, model, size, **kwargs):
        desc = model.to_dict() if hasattr(model, "to_dict") else id(model)
        if isinstance(kwargs.get("fill"), numbers.Real):     # 0 and (0.0,) fill alike
            kwargs["fill"] = (float(kwargs["fill"]),)
        key = json.dumps([type(model).__name__, desc, list(size), sorted(kwargs.items())],
                         default=_plain)
        with self._lock:                  # built under the lock: two threads build it once
            u = self._kept.get(key)
            if u is not None:
                self._kept.move_to_end(key)
                return u
            u = Undistorter(model, size, **kwargs)
            self._kept[key] = u
            self.built += 1
            while len(self._kept) > self.size:
                self._kept.popitem(last=False)
        return u


#: this process's cache (kept between files, and between tasks of a Dask worker)
CACHE = MapCache()


def _frame_hook(callback, report):
    """The per-frame callback of the video path: ``callback`` (the caller's) and ``report``
    (the progress: frames so far)."""
    if callback is None and report is None:
        return None

    def hook(done):
        if report is not None:
            report(done)
        if callback is not None:
            callback(done)
    return hook


def run_file(src, dst, model, options, report=None):
    """Undistort ``src`` into ``dst`` (:func:`gpudist.batch.single.undistort_file` with
    ``options``); returns its manifest row (done, or failed with the error). ``report`` is
    called with a video's frames done so far (an exception from it aborts the file)."""
    t0 = time.perf_counter()
    opts = dict(options, progress=False)
    opts["callback"] = _frame_hook(opts.pop("callback", None), report)
    where = {"worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        s = single.undistort_file(src, dst, model, undistorters=CACHE, **opts)
    except Exception as exc:  # noqa: BLE001 -- any error of one file is its row, not the batch's
        return make_row(src, dst, FAILED, error=f"{type(exc).__name__}: {exc}",
                        seconds=time.perf_counter() - t0, **where)
    row = make_row(src, dst, DONE, kind=s["kind"], frames=s["frames"],
                   seconds=time.perf_counter() - t0, warnings=list(s.get("warnings", ())),
                   **where, **({"lens": s["lens"]} if "lens" in s else {}))
    return stamp(row, dst)


class _Events:
    """``report`` for a Dask task: the frames so far sent as worker events, at most every
    ``every`` seconds (the client's progress bar subscribes to them)."""

    def __init__(self, src, every=0.5):
        from distributed import get_worker
        self.worker, self.src, self.every, self.last = get_worker(), str(src), every, 0.0

    def __call__(self, done):
        now = time.monotonic()
        if now - self.last >= self.every:
            self.last = now
            self.worker.log_event(FRAMES_TOPIC, (self.src, done))


def written_since(dst, planned_ns):
    """Whether ``dst`` exists and was written at or after ``planned_ns`` (``time.time_ns()``
    when its batch found the path free and planned the file): by an earlier attempt of the
    same task, whose worker was lost after the output's atomic rename but before its row came
    back. That output is complete; the retry replaces it instead of failing on it."""
    try:
        return planned_ns is not None and os.stat(dst).st_mtime_ns >= planned_ns
    except OSError:
        return False


def dask_task(src, dst, model, options, label, planned_ns=None):
    """:func:`run_file` on a Dask worker, its progress sent as events named by ``label``; an
    output an earlier attempt wrote after ``planned_ns`` (:func:`written_since`) is redone."""
    if written_since(dst, planned_ns):
        options = dict(options, overwrite=True)
    return run_file(src, dst, model, options, report=_Events(label))

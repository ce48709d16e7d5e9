"""The stages of the video pipeline and their plumbing: worker threads that record their
error, queues that give up when a stage dies, the reader's tally of what it met (corrupt and
missing frames), frame conversion and retiming; and :func:`undistort_frames`, the same overlap
for a stream of numpy frames (:meth:`gpudist.Undistorter.frames`).
"""
import queue
import threading
from fractions import Fraction

from ..errors import CorruptVideoError

_END = object()


class _Stop(Exception):
    pass


class _Stage(threading.Thread):
    """A worker thread that records its exception instead of dying silently."""

    def __init__(self, target, name):
        super().__init__(name=name, daemon=True)
        self._target_fn = target
        self.error = None

    def run(self):
        try:
            self._target_fn()
        except _Stop:
            pass
        except BaseException as exc:  # noqa: BLE001 -- re-raised in the calling thread
            self.error = exc


def _raise_failed(workers):
    """Re-raise the error of the first worker that died of one."""
    for w in workers:
        if w.error is not None:
            raise w.error


def _put(q, item, stop, workers=()):
    """Put ``item`` into ``q``, waiting while it is full; raises _Stop once ``stop`` is set
    and the error of a dead worker (the one that should drain ``q``: waiting on it would
    never end)."""
    while not stop.is_set():
        try:
            q.put(item, timeout=0.1)
            return
        except queue.Full:
            _raise_failed(workers)
    raise _Stop


def _get(q, stop, workers=()):
    """Take an item from ``q``, waiting while it is empty; raises as :func:`_put`."""
    while True:
        try:
            return q.get(timeout=0.1)
        except queue.Empty:
            _raise_failed(workers)
            if stop.is_set():
                raise _Stop


class _Tally:
    """What the reader met: video packets, frames decoded, the last good frame, corrupt
    ones; refuses (CorruptVideoError) or, with ``skip_corrupt``, lists them (``corrupt``)."""

    #: containers whose frame count is exact (a sample table): fewer packets = truncated
    EXACT = ("mov", "mp4", "matroska")

    def __init__(self, src, container_frames, fmt, skip_corrupt):
        self.src, self.container, self.fmt = src, int(container_frames or 0), fmt
        self.skip = skip_corrupt
        self.packets = self.data_packets = self.decoded = self.undecoded = 0
        self.last_pts = None
        self.corrupt, self.warnings = [], []

    def packet(self, packet):
        if packet.size or packet.pts is not None:     # not the decoder's flush
            self.packets += 1
        if packet.size and not packet.is_discard:     # edit lists: decoded, then dropped
            self.data_packets += 1

    def decoded_frame(self, frame):
        self.decoded += 1
        self.last_pts = frame.pts

    def last_good(self):
        if not self.decoded:
            return "no frame decoded before it"
        return f"the last good frame is frame {self.decoded - 1} (pts {self.last_pts})"

    def _bad(self, what, label):
        if not self.skip:
            raise CorruptVideoError(f"{self.src}: {what}; {self.last_good()} (skip_corrupt=True "
                                    "goes on and reports them)")
        self.corrupt.append(label)

    def undecodable(self, packet, exc):
        self.undecoded += 1
        where = f"packet {max(self.packets - 1, 0)} (pts {packet.pts})"
        self._bad(f"{where} could not be decoded ({exc})", f"{where}: not decodable")

    def concealed(self, frame):
        where = f"frame {self.decoded} (pts {frame.pts})"
        self._bad(f"{where} is corrupt (the decoder concealed damage)",
                  f"{where}: concealed, kept")

    def finish(self):
        """The counts compared once the input ends (nothing silently short)."""
        if self.container > self.packets:
            claim = (f"the container lists {self.container} frames, the file holds "
                     f"{self.packets}")
            if any(k in self.fmt for k in self.EXACT):
                self._bad(f"{claim} (it is truncated)", f"{self.container - self.packets} "
                          f"frame(s) after frame {self.decoded - 1}: missing (truncated)")
            else:
                self.warnings.append(f"{self.src}: the clip held {self.decoded} frames, fewer "
                                     f"than its container claimed ({self.container})")
        lost = self.data_packets - self.decoded - self.undecoded
        if lost > 0:
            self._bad(f"{lost} of {self.data_packets} frames were dropped by the decoder "
                      "(corrupt data)", f"{lost} frame(s) after frame {self.decoded - 1}: "
                      "dropped by the decoder")


def _to_engine(frame, fmt):
    """A decoded frame of a non-native format in the engine's planar RGB format (the RGB
    path), keeping its timestamps."""
    out = frame.reformat(format=fmt)
    out.pts = frame.pts
    if frame.time_base is not None:
        out.time_base = frame.time_base
    return out


def _retime(frame, enc_tb, state):
    """Express the frame's pts in the encoder's time base; a missing pts continues from the
    previous one; pts stay strictly increasing."""
    if frame.pts is not None and frame.time_base is not None:
        pts = int(round(frame.pts * Fraction(frame.time_base) / enc_tb))
    else:
        pts = None
    last = state["last_pts"]
    if pts is None:
        pts = 0 if last is None else last + 1
    elif last is not None and pts <= last:
        pts = last + 1
    state["last_pts"] = pts
    frame.pts = pts
    frame.time_base = enc_tb



class _Failure:
    def __init__(self, exc):
        self.exc = exc


def undistort_frames(undistorter, frames, depth=2):
    """Generator: ``undistorter(frame)`` for every frame of the iterable ``frames``, in order.

    Reading the next frame (e.g. decoding) and its device work (upload, kernel, download)
    run in a worker thread, ``depth`` frames ahead of the consumer (double buffering at 2);
    every result is a fresh array, so it may be kept. An exception raised by the iterable or
    the engine is re-raised here, at the frame where it happened; closing the generator early
    stops the worker.

    Parameters
    ----------
    undistorter : Undistorter
    frames : iterable of (h, w[, C]) arrays
        As :meth:`Undistorter.__call__` takes them.
    depth : int
        Results computed ahead of the consumer (>= 1).

    Yields
    ------
    (h, w[, C]) arrays of the input's dtype.
    """
    if not (isinstance(depth, int) and depth >= 1):
        raise ValueError(f"depth: expected a positive integer, got {depth!r}")
    results = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item):
        while not stop.is_set():
            try:
                results.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work():
        try:
            for frame in frames:
                if stop.is_set():
                    return
                if not put(undistorter(frame)):
                    return
            put(_END)
        except BaseException as exc:  # noqa: BLE001 -- re-raised in the consumer
            put(_Failure(exc))

    worker = threading.Thread(target=work, name="gpudist-frames", daemon=True)
    worker.start()
    try:
        while True:
            item = results.get()
            if item is _END:
                return
            if isinstance(item, _Failure):
                raise item.exc
            yield item
    finally:
        stop.set()
        worker.join(5)

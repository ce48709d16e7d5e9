"""The stages of the video pipeline, each a class: :class:`Reader` (a thread: demux, decode,
count), :class:`DeviceStage` (the calling thread: frames through the PlaneEngine, double
buffered), :class:`Writer` (a thread: encode, mux, copy audio and subtitles), wired by
:func:`run_stages`; their plumbing (threads that record their error, queues that give up when
a stage dies), and :func:`undistort_frames`, the same overlap for a stream of numpy frames
(:meth:`gpudist.Undistorter.frames`).
"""
import queue
import threading
import time
from collections import deque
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



class Reader(_Stage):
    """Demuxes and decodes the input (a thread): puts ("frame", frame) in the engine's pixel
    format and ("packet", packet) for the copied streams into ``q``, in the file's order,
    then the end; ``tally`` counts what it met (and refuses corrupt input)."""

    def __init__(self, av, inp, copy, eng_fmt, tally, q, stop, on_frame=None):
        super().__init__(self._read, "gpudist-decode")
        self.av, self.inp, self.vin = av, inp, inp.streams.video[0]
        self.streams = [self.vin] + [s for s in inp.streams if s.index in copy]
        self.native = eng_fmt == self.vin.codec_context.pix_fmt
        self.eng_fmt, self.tally, self.q, self.stop = eng_fmt, tally, q, stop
        self.on_frame = on_frame
        self.seconds = 0.0                       # busy time, waits on ``q`` excluded

    def _read(self):
        t0 = time.perf_counter()
        for packet in self.inp.demux(self.streams):
            if self.stop.is_set():
                raise _Stop
            if packet.stream.index != self.vin.index:
                if packet.dts is not None:
                    t0 = self._hand(("packet", packet), t0)
                continue
            for frame in self._decode(packet):
                t0 = self._hand(("frame", frame), t0)
        self.seconds += time.perf_counter() - t0
        self.tally.finish()
        _put(self.q, _END, self.stop)

    def _hand(self, item, t0):
        self.seconds += time.perf_counter() - t0
        _put(self.q, item, self.stop)
        return time.perf_counter()

    def _decode(self, packet):
        self.tally.packet(packet)
        try:
            frames = packet.decode()
        except self.av.error.FFmpegError as exc:
            self.tally.undecodable(packet, exc)
            return
        for f in frames:
            if f.is_corrupt:
                self.tally.concealed(f)
            if not self.native:
                f = _to_engine(f, self.eng_fmt)
            self.tally.decoded_frame(f)
            if self.on_frame is not None:
                self.on_frame()
            yield f


class DeviceStage:
    """The calling thread's stage: frames from ``q_in`` submitted to ``engine`` (a
    PlaneEngine), at most ``slots`` in flight (double buffering on the engine's events),
    finished frames put into ``q_out`` in order with the packets that came between them.

    Output frames come back from the writer through ``pool`` and are reused (no fresh 3 MB
    allocation per 1080p frame); ``make_writable`` copies one an encoder still holds.
    ``seconds``: time spent submitting and waiting on the device (the undistort stage).
    """

    def __init__(self, engine, q_in, q_out, stop, workers, pool, slots, callback=None):
        self.engine, self.q_in, self.q_out, self.stop = engine, q_in, q_out, stop
        self.workers, self.pool, self.slots, self.callback = workers, pool, slots, callback
        self.pending = deque()                   # ("packet", pkt) or ("frame", Pending)
        self.inflight = self.done = 0
        self.seconds = 0.0

    def run(self):
        while True:
            item = _get(self.q_in, self.stop, self.workers)
            if item is _END:
                break
            if item[0] == "packet":
                self.pending.append(item)
            else:
                t0 = time.perf_counter()
                self.pending.append(("frame", self.engine.submit(item[1], self._out_frame())))
                self.seconds += time.perf_counter() - t0
                self.inflight += 1
            self._emit(self.slots - 1)
            if self.engine.profile:
                self.engine.fold_profile()       # totals only: memory stays flat
            _raise_failed(self.workers)
        self._emit(-1)
        _put(self.q_out, _END, self.stop, self.workers)

    def _out_frame(self):
        try:
            frame = self.pool.get_nowait()
        except queue.Empty:
            return None                          # the engine makes a new one
        frame.make_writable()
        return frame

    def _emit(self, max_inflight):
        """Hand on the head of ``pending`` while it is a packet or more than
        ``max_inflight`` frames are in flight (waiting for the oldest)."""
        while self.pending:
            kind, head = self.pending[0]
            if kind == "packet":
                _put(self.q_out, ("packet", head), self.stop, self.workers)
                self.pending.popleft()
                continue
            if self.inflight <= max_inflight:
                return
            rotation = getattr(head.frame, "rotation", 0) or 0
            t0 = time.perf_counter()
            out = head.wait()
            self.seconds += time.perf_counter() - t0
            self.pending.popleft()
            self.inflight -= 1
            _put(self.q_out, ("frame", out, rotation), self.stop, self.workers)
            self.done += 1
            if self.callback is not None:
                self.callback(self.done)


class Writer(_Stage):
    """Encodes and muxes (a thread): frames from ``q`` into ``output``'s video stream,
    packets of the copied streams remuxed unchanged (held until the first frame is encoded,
    so the video leads); frames go back to ``pool`` once encoded."""

    def __init__(self, output, q, stop, pool):
        super().__init__(self._write, "gpudist-encode")
        self.output, self.q, self.stop, self.pool = output, q, stop, pool
        self.held, self.started, self.last_pts = [], False, None
        self.seconds = 0.0                       # busy time, waits on ``q`` excluded

    def _write(self):
        while True:
            item = _get(self.q, self.stop)
            t0 = time.perf_counter()
            if item is _END:
                break
            if item[0] == "packet":
                if self.started:
                    self._copy(item[1])
                else:
                    self.held.append(item[1])
            else:
                self._encode(item[1], item[2])
            self.seconds += time.perf_counter() - t0
        t0 = time.perf_counter()
        self._mux(self.output.video.encode(None))
        self._release_held()
        self.seconds += time.perf_counter() - t0

    def _encode(self, frame, rotation):
        vout = self.output.video
        if not self.started and rotation:        # the input's display rotation, degrees
            try:
                vout.set_display_rotation(rotation)
            except Exception:  # noqa: BLE001 -- older PyAV: metadata only
                vout.metadata["rotate"] = str(int(-rotation) % 360)
        self.last_pts = _retime(frame, self.output.time_base, self.last_pts)
        self._mux(vout.encode(frame))
        self.pool.put(frame)
        if not self.started:
            self.started = True
            self._release_held()

    def _mux(self, packets):
        for pkt in packets:
            self.output.container.mux(pkt)

    def _copy(self, packet):
        packet.stream = self.output.copies[packet.stream.index]
        self.output.container.mux(packet)

    def _release_held(self):
        for p in self.held:
            self._copy(p)
        self.held = []


def run_stages(reader_args, engine, output, slots, callback=None, on_frame=None):
    """Run the three stages to the end of the input: the reader and writer threads, the device
    stage in this thread. ``reader_args``: (av, inp, eng_fmt, tally). Returns (reader,
    device stage, writer) for their counts and times; on any error (a stage's, the callback's,
    KeyboardInterrupt) the threads are stopped and joined, and the error raised."""
    av, inp, eng_fmt, tally = reader_args
    depth = max(4, 2 * slots)
    q_in, q_out, pool = queue.Queue(maxsize=depth), queue.Queue(maxsize=depth), queue.Queue()
    stop = threading.Event()
    reader = Reader(av, inp, output.copies, eng_fmt, tally, q_in, stop, on_frame)
    writer = Writer(output, q_out, stop, pool)
    workers = [reader, writer]
    device = DeviceStage(engine, q_in, q_out, stop, workers, pool, slots, callback)
    try:
        for w in workers:
            w.start()
        device.run()
        for w in workers:
            while w.is_alive():
                w.join(0.1)
        _raise_failed(workers)
    except BaseException:
        stop.set()
        for w in workers:
            if w.is_alive():
                w.join(5)
        raise
    return reader, device, writer



def _to_engine(frame, fmt):
    """A decoded frame of a non-native format in the engine's planar RGB format (the RGB
    path), keeping its timestamps."""
    out = frame.reformat(format=fmt)
    out.pts = frame.pts
    if frame.time_base is not None:
        out.time_base = frame.time_base
    return out


def _retime(frame, enc_tb, last):
    """Express the frame's pts in the encoder's time base; a missing pts continues from the
    previous one (``last``, None at the start); pts stay strictly increasing. Returns the
    new pts."""
    if frame.pts is not None and frame.time_base is not None:
        pts = int(round(frame.pts * Fraction(frame.time_base) / enc_tb))
    else:
        pts = None
    if pts is None:
        pts = 0 if last is None else last + 1
    elif last is not None and pts <= last:
        pts = last + 1
    frame.pts = pts
    frame.time_base = enc_tb
    return pts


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
    if isinstance(depth, bool) or not (isinstance(depth, int) and depth >= 1):
        raise ValueError(f"depth: expected a positive integer, got {depth!r}")
    results = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def work():
        for frame in frames:
            _put(results, undistorter(frame), stop)
        _put(results, _END, stop)

    worker = _Stage(work, "gpudist-frames")
    worker.start()
    try:
        while True:
            item = _get(results, stop, [worker])
            if item is _END:
                return
            yield item
    finally:
        stop.set()
        worker.join(5)

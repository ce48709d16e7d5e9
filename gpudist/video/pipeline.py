"""The decode -> device -> encode pipeline of ``gpudist undistort`` for videos (PyAV).

Three stages overlap: a reader thread demuxes and decodes, the calling thread feeds the device
(PlaneEngine: upload, resample, download, double-buffered with OpenCL events), a writer thread
encodes and muxes. Audio and subtitle packets are remuxed unchanged, in order. The output is
written to a temporary file beside the destination and renamed only when complete.
"""
import queue
import threading
import time
from collections import deque
from fractions import Fraction
from pathlib import Path

from .._atomic import commit, discard, temp_beside
from .._checks import choice
from .._optional import require
from ..errors import CorruptVideoError  # noqa: F401 -- its old home (tests import it here)
from ..files import _as_model, _check_paths, check_model_size
from ..framing import OUTPUT_MODES
from ..undistort import INTERPOLATIONS, Undistorter
from .encoder import (_CRF_CODECS, _clean_tags, _encoder_time_base, _encoder_warnings,
                      _parse_bitrate, _pick_encoder, _pick_pix_fmt)
from .formats import LAYOUTS, SITINGS, rgb_fallback
from .planes import PlaneEngine
from .probe import _import_av, probe
from .stages import _END, _get, _put, _raise_failed, _retime, _Stage, _Stop, _Tally, _to_engine



def undistort_video(src, dst, model, *, codec=None, preset=None, crf=None, bitrate=None,
                    pix_fmt=None, interpolation="linear", fill=0, output="same",
                    overwrite=False, rescale_model=False, skip_corrupt=False, progress=False,
                    chroma_siting=None, device=None, slots=2, callback=None,
                    **encoder_options):
    """Undistort every frame of the video ``src`` into ``dst`` and return a summary.

    >>> s = undistort_video("in.mp4", "out.mp4", RadialModel((960, 540), [1, 0, 2e-8]),
    ...                     preset="veryfast", crf=23)                # doctest: +SKIP
    >>> s["frames"], s["fps"]                                        # doctest: +SKIP

    Parameters
    ----------
    src, dst : path
        Input video (any container/codec FFmpeg reads) and output path (its extension picks
        the container). ``dst`` is written to a temporary file and renamed when complete.
    model : model or path
        A distortion model (RadialModel, ...) or the path of its JSON file.
    codec : str or None
        Encoder; None: the input's family (h264 -> libx264, hevc -> libx265, ...).
    preset, crf : str, int or None
        x264-style settings (default veryfast / 23 for libx264 when no bitrate is given).
    bitrate : int or str or None
        Target bit rate (bits/s, "4M" accepted); None: crf for x264-like encoders, the
        input's bit rate otherwise.
    pix_fmt : str or None
        Output pixel format; None: the input's when the encoder takes it.
    interpolation, fill, output
        As :class:`~gpudist.Undistorter`; ``fill`` is an RGB colour (or grey level) 0..255,
        converted to each format's YUV.
    overwrite, rescale_model, skip_corrupt : bool
        Replace an existing ``dst``; rescale a model made for another frame size of the same
        aspect ratio; go on past corrupt frames (they are reported in the summary).
    progress : bool
        Show a tqdm progress bar (frames, fps, ETA).
    chroma_siting : {"left", "center", "topleft"} or None
        Override the format's chroma siting (docs/conventions.md).
    slots : int
        Frames in flight on the device (double buffering: 2).
    callback : callable or None
        Called with the number of frames done after each frame; an exception raised from it
        aborts the run (nothing is left at ``dst``).
    **encoder_options : str
        Further encoder options (FFmpeg AVOptions, e.g. ``tune="film"``).

    Returns
    -------
    dict: ``frames``, ``seconds`` (wall), ``fps``, ``stages`` (seconds per stage: decode,
    undistort (device: upload + kernels + download), encode), ``stage_fps``, ``codec``,
    ``pix_fmt``, ``path`` ("planes" or "rgb"), ``copied_streams``, ``dropped_streams``,
    ``corrupt_frames`` (with ``skip_corrupt``: one label per place, "frame 7 (pts 3584):
    concealed, kept", "packet 12 (pts 6144): not decodable", "3 frame(s) after frame 20:
    missing (truncated)"), ``container_frames`` (the count the container states, 0 when
    unknown), ``warnings`` (a clip shorter than its container says, a very slow encoder),
    ``input``, ``output``.

    Raises
    ------
    FileNotFoundError, ValueError (existing output, model size, unreadable input, a stream the
    container cannot hold), CorruptVideoError (a ValueError naming file and frame: a corrupt
    frame, frames the decoder dropped, a file shorter than its frame table), FileExistsError
    (``overwrite`` False and a file appeared at ``dst`` during the run: it is not replaced).
    """
    av = _import_av()
    t_start = time.perf_counter()
    choice(interpolation, "interpolation", INTERPOLATIONS)
    choice(output, "output", OUTPUT_MODES)
    if chroma_siting is not None:
        choice(chroma_siting, "chroma_siting", SITINGS)
    bit_rate = None if bitrate is None else _parse_bitrate(bitrate)   # refused up front
    src, dst = _check_paths(src, dst, overwrite)
    info = probe(src)
    model = check_model_size(_as_model(model), info["size"], rescale_model, src)
    try:
        inp = av.open(str(src))
    except av.error.FFmpegError as exc:
        raise ValueError(f"{src}: not a readable video ({exc})") from None
    tmp = temp_beside(dst)
    out = None
    pbar = None
    stop = threading.Event()
    workers = []
    try:
        vin = inp.streams.video[0]
        vin.thread_type = "AUTO"
        icc = vin.codec_context
        w, h = icc.width, icc.height
        in_fmt = icc.pix_fmt
        native = in_fmt in LAYOUTS
        if native:
            eng_fmt = in_fmt
        else:
            desc = av.VideoFormat(in_fmt)
            bits = max((c.bits for c in desc.components), default=8)
            alpha = any(getattr(c, "is_alpha", False) for c in desc.components)
            eng_fmt = rgb_fallback(bits, alpha)
        u = Undistorter(model, (w, h), interpolation=interpolation, fill=fill, output=output,
                        device=device)
        engine = PlaneEngine(u, eng_fmt, chroma_siting=chroma_siting,
                             colorspace=icc.colorspace, color_range=icc.color_range,
                             slots=slots, profile=True)      # folded into totals per frame
        encoder = _pick_encoder(av, icc.name, codec, dst)
        out_fmt = _pick_pix_fmt(av, encoder, pix_fmt, in_fmt)

        try:
            out = av.open(str(tmp), "w")
        except ValueError as exc:
            raise ValueError(f"{dst}: cannot write this container ({exc}); expected an "
                             f"extension FFmpeg knows (.mp4, .mkv, .mov, .avi, .webm, ...), "
                             f"got {dst.suffix or 'none'!r}") from None
        out.metadata.update(_clean_tags(inp.metadata))
        copied, dropped, omap = [], [], {}
        rate = vin.average_rate or vin.guessed_rate or vin.base_rate or Fraction(25)
        for s in inp.streams:                  # in the input's order: #0 stays #0
            if s is vin:
                vout = out.add_stream(encoder, rate=rate)
                continue
            if s.type in ("audio", "subtitle"):
                try:
                    o = out.add_stream_from_template(s)
                except Exception as exc:  # noqa: BLE001 -- a container that cannot hold it
                    raise ValueError(f"{dst}: cannot carry {s.type} stream #{s.index} "
                                     f"({s.codec_context.name}) in this container ({exc}); "
                                     "expected a container that can (e.g. .mkv)") from None
                o.metadata.update(_clean_tags(s.metadata))
                omap[s.index] = o
                copied.append(f"#{s.index} {s.type} {s.codec_context.name}")
            else:
                dropped.append(f"#{s.index} {s.type}")
        vout.width, vout.height = u.out_size
        vout.pix_fmt = out_fmt
        enc_tb = _encoder_time_base(vin.time_base or 1 / Fraction(rate))
        vout.codec_context.time_base = enc_tb
        vout.time_base = enc_tb
        occ = vout.codec_context
        # FFmpeg's command-line default (frame + slice threads; libx264 then uses its frame
        # threads, as `ffmpeg -c:v libx264` does), not PyAV's slice-only default
        occ.thread_type = "AUTO"
        occ.thread_count = 0
        for attr in ("colorspace", "color_range", "color_primaries", "color_trc"):
            try:
                setattr(occ, attr, getattr(icc, attr))
            except (AttributeError, ValueError, TypeError):
                pass
        if icc.sample_aspect_ratio:
            occ.sample_aspect_ratio = icc.sample_aspect_ratio
        opts = {k: str(v) for k, v in encoder_options.items()}
        defaults = _CRF_CODECS.get(encoder)
        if defaults is not None:
            if preset is not None or defaults[0] is not None:
                opts.setdefault("preset", str(preset if preset is not None else defaults[0]))
            if crf is not None or (bitrate is None and defaults[1] is not None
                                   and "qp" not in opts):
                opts.setdefault("crf", str(crf if crf is not None else defaults[1]))
        else:
            if preset is not None:
                opts["preset"] = str(preset)
            if crf is not None:
                opts["crf"] = str(crf)
        if bit_rate is not None:
            occ.bit_rate = bit_rate
        elif defaults is None and vin.bit_rate:
            occ.bit_rate = int(vin.bit_rate)
        occ.options = opts
        warnings = _encoder_warnings(encoder, opts)
        try:
            # opened here, not at the first frame in the writer thread: settings the encoder
            # refuses (--crf -5, a preset it lacks) end the run before anything is decoded
            occ.open()
        except av.error.FFmpegError as exc:
            raise ValueError(f"{dst}: {encoder} refused the settings {opts} ({exc}); expected "
                             f"values it takes (e.g. libx264: crf 0..51, preset "
                             f"ultrafast..placebo)") from None
        vout.metadata.update(_clean_tags(vin.metadata))

        n_total = info["frames"]
        if not n_total and vin.duration and vin.time_base:
            n_total = int(round(float(vin.duration * vin.time_base * rate)))
        stats = {"decode": 0.0, "encode": 0.0}
        q_in = queue.Queue(maxsize=max(4, 2 * slots))
        q_out = queue.Queue(maxsize=max(4, 2 * slots))

        tally = _Tally(src, info["frames"], info["format"], skip_corrupt)
        corrupt = tally.corrupt

        def reader():
            t0 = time.perf_counter()
            streams = [vin] + [s for s in inp.streams if s.index in omap]
            for packet in inp.demux(streams):
                if stop.is_set():
                    raise _Stop
                if packet.stream.index != vin.index:
                    if packet.dts is not None:
                        stats["decode"] += time.perf_counter() - t0
                        _put(q_in, ("packet", packet), stop)
                        t0 = time.perf_counter()
                    continue
                tally.packet(packet)
                try:
                    frames = packet.decode()
                except av.error.FFmpegError as exc:
                    tally.undecodable(packet, exc)
                    continue
                for f in frames:
                    if f.is_corrupt:
                        tally.concealed(f)
                    if not native:
                        f = _to_engine(f, eng_fmt)
                    tally.decoded_frame(f)
                    if pbar is not None:
                        pbar.update(1)
                    stats["decode"] += time.perf_counter() - t0
                    _put(q_in, ("frame", f), stop)
                    t0 = time.perf_counter()
            stats["decode"] += time.perf_counter() - t0
            tally.finish()
            _put(q_in, _END, stop)

        def writer():
            state = {"open": False, "held": [], "last_pts": None}
            while True:
                item = _get(q_out, stop)
                t0 = time.perf_counter()
                if item is _END:
                    break
                kind, payload = item[:2]
                if kind == "packet":
                    if not state["open"]:
                        state["held"].append(payload)
                        continue
                    payload.stream = omap[payload.stream.index]
                    out.mux(payload)
                    stats["encode"] += time.perf_counter() - t0
                    continue
                frame = payload
                if not state["open"]:
                    rot = item[2]                # the input's display rotation, degrees
                    if rot:
                        try:
                            vout.set_display_rotation(rot)
                        except Exception:  # noqa: BLE001 -- older PyAV: metadata only
                            vout.metadata["rotate"] = str(int(-rot) % 360)
                _retime(frame, enc_tb, state)
                for pkt in vout.encode(frame):
                    out.mux(pkt)
                if not state["open"]:
                    state["open"] = True
                    for p in state["held"]:
                        p.stream = omap[p.stream.index]
                        out.mux(p)
                    state["held"] = []
                stats["encode"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            for pkt in vout.encode(None):
                out.mux(pkt)
            for p in state["held"]:
                p.stream = omap[p.stream.index]
                out.mux(p)
            stats["encode"] += time.perf_counter() - t0

        if progress:                             # counts the frames decoded
            tqdm = require("tqdm", "the progress bar").tqdm
            pbar = tqdm(total=n_total or None, unit="frame", desc=Path(src).name,
                        dynamic_ncols=True)
        workers = [_Stage(reader, "gpudist-decode"), _Stage(writer, "gpudist-encode")]
        for t in workers:
            t.start()

        pending = deque()           # ["packet", pkt] or ["frame", Pending]
        done = 0
        inflight = 0

        def emit(max_inflight):
            nonlocal done, inflight
            while pending:
                head = pending[0]
                if head[0] == "packet":
                    _put(q_out, tuple(head), stop, workers)
                    pending.popleft()
                    continue
                if inflight <= max_inflight:
                    return
                pend = head[1]
                rotation = getattr(pend.frame, "rotation", 0) or 0
                ofr = pend.wait()
                pending.popleft()
                inflight -= 1
                _put(q_out, ("frame", ofr, rotation), stop, workers)
                done += 1
                if callback is not None:
                    callback(done)

        while True:
            item = _get(q_in, stop, workers)
            if item is _END:
                break
            kind, payload = item
            if kind == "packet":
                pending.append(["packet", payload])
            else:
                pending.append(["frame", engine.submit(payload)])
                inflight += 1
            emit(slots - 1)
            engine.fold_profile()                # totals only: memory stays flat
            _raise_failed(workers)
        emit(-1)
        _put(q_out, _END, stop, workers)
        for wk in workers:
            while wk.is_alive():
                wk.join(0.1)
        _raise_failed(workers)
        out.close()
        out = None
        inp.close()
        if done == 0:
            raise ValueError(f"{src}: decoded no frame; expected a video with frames")
        commit(tmp, dst, overwrite)
    except BaseException:
        stop.set()
        for wk in workers:
            wk.join(5)
        if out is not None:
            try:
                out.close()
            except Exception:  # noqa: BLE001 -- the original error matters
                pass
        try:
            inp.close()
        except Exception:  # noqa: BLE001
            pass
        discard(tmp)
        raise
    finally:
        if pbar is not None:
            pbar.close()
    seconds = time.perf_counter() - t_start
    dev = engine.stage_seconds()
    stages = {"decode": stats["decode"], "undistort": sum(dev.values()),
              "encode": stats["encode"]}
    stages.update({f"device_{k}": v for k, v in dev.items()})
    return {"input": str(src), "output": str(dst), "frames": done, "seconds": seconds,
            "fps": done / seconds if seconds > 0 else float("inf"),
            "stages": stages,
            "stage_fps": {k: (done / v if v > 0 else float("inf")) for k, v in stages.items()},
            "codec": encoder, "pix_fmt": out_fmt, "engine_pix_fmt": eng_fmt,
            "path": "planes" if native else "rgb", "size": tuple(u.out_size),
            "copied_streams": copied, "dropped_streams": dropped, "corrupt_frames": corrupt,
            "container_frames": tally.container, "warnings": warnings + tally.warnings}



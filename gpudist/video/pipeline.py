"""The decode -> device -> encode pipeline of ``gpudist undistort`` for videos (PyAV).

:func:`undistort_video` checks its arguments, probes the input (:mod:`.probe`), opens the
device engine (:class:`~gpudist.video.planes.PlaneEngine`) and the output (:mod:`.output`,
:mod:`.encoder`), and runs the three overlapping stages of :mod:`.stages` under a thread
budget (:mod:`.threads`). The output is written to a temporary file beside the destination
and renamed only when complete.
"""
import time
from pathlib import Path

from .._atomic import commit, discard, temp_beside
from .._checks import choice
from .._optional import require
from ..errors import CorruptVideoError  # noqa: F401 -- its old home (tests import it here)
from ..files import as_model, check_model_size, check_paths
from ..framing import OUTPUT_MODES
from ..undistort import INTERPOLATIONS, Undistorter
from .encoder import _parse_bitrate, choose_encoder, frame_rate
from .formats import LAYOUTS, SITINGS, rgb_fallback
from .output import open_output
from .planes import PlaneEngine
from .probe import _import_av, probe
from .stages import _Tally, run_stages
from .threads import ThreadBudget


def undistort_video(src, dst, model, *, codec=None, preset=None, crf=None, bitrate=None,
                    pix_fmt=None, interpolation="linear", fill=0, output="same",
                    overwrite=False, rescale_model=False, skip_corrupt=False, progress=False,
                    chroma_siting=None, device=None, slots=2, callback=None, threads=None,
                    profile=False, info=None, undistorters=None, sweep=True,
                    **encoder_options):
    """Undistort every frame of the video ``src`` into ``dst`` and return a summary, e.g.
    ``undistort_video("in.mp4", "out.mp4", "model.json", preset="veryfast", crf=23)``.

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
    threads : ThreadBudget, int or None
        Threads of the decoder, the device's workers and the encoder; an int: the budget for
        that many cores; None: for the cores this process may use
        (:meth:`~gpudist.video.threads.ThreadBudget.for_cores`). The device's share is asked
        of PoCL through ``POCL_MAX_PTHREAD_COUNT`` when the environment does not set it and
        no OpenCL platform is initialised yet.
    profile : bool
        Time the device commands (OpenCL profiling events): ``stages`` then holds
        ``device_upload``, ``device_kernel`` and ``device_download``.
    info : MediaInfo or None
        What :func:`~gpudist.video.probe.probe` found in ``src``, when the caller has it
        (the file is not probed again).
    undistorters : callable or None
        Called as :class:`~gpudist.Undistorter` is, it returns the one to use (a cache of
        maps, as the batch keeps); None: a new one.
    sweep : bool
        Remove stale temporary files beside ``dst`` first (a batch sweeps its folder once
        instead: :func:`gpudist.files.check_paths`).
    **encoder_options : str
        Further encoder options (FFmpeg AVOptions, e.g. ``tune="film"``).

    Returns
    -------
    dict: ``frames``, ``seconds`` (wall), ``fps``, ``stages`` (busy seconds per stage:
    decode, undistort (submitting to and waiting on the device), encode), ``stage_fps``,
    ``undistort_share`` (the undistort stage's seconds over the wall time), ``threads``
    (cores, decoder, device, encoder: the thread counts in force), ``codec``,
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
    budget = _budget(threads)
    src, dst = check_paths(src, dst, overwrite, sweep)
    info = probe(src) if info is None else info
    model = check_model_size(as_model(model), info.size, rescale_model, src)
    budget.claim_device_threads()
    inp = _open_input(av, src, budget.decoder)
    tmp = temp_beside(dst)
    out = pbar = None
    try:
        vin = inp.streams.video[0]
        engine, dev = _plane_engine(av, vin.codec_context, model, dict(
            interpolation=interpolation, fill=fill, output=output, device=device),
            chroma_siting, slots, profile, undistorters or Undistorter)
        enc = choose_encoder(av, vin.codec_context.name, vin.codec_context.pix_fmt,
                             vin.bit_rate, dst, codec=codec, preset=preset, crf=crf,
                             bit_rate=bit_rate, pix_fmt=pix_fmt, extra=encoder_options)
        out = open_output(av, inp, tmp, dst, enc, engine.out_size, budget.encoder)
        tally = _Tally(src, info.frames, info.format, skip_corrupt)
        pbar = _progress_bar(src, info, vin) if progress else None
        stages = run_stages((av, inp, engine.pix_fmt, tally), engine, out, slots, callback,
                            None if pbar is None else pbar.update)
        out.close()
        out = None
        inp.close()
        if stages[1].done == 0:
            raise ValueError(f"{src}: decoded no frame; expected a video with frames")
        commit(tmp, dst, overwrite)
    except BaseException:
        _close_quietly(out, inp)
        discard(tmp)
        raise
    finally:
        if pbar is not None:
            pbar.close()
    return _summary(src, dst, time.perf_counter() - t_start, stages, engine, enc,
                    _threads(budget, dev), tally, info.pix_fmt)


def _budget(threads):
    """``threads`` as a ThreadBudget (None: for the usable cores; an int: for that many)."""
    if threads is None or isinstance(threads, ThreadBudget):
        return ThreadBudget.for_cores() if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, int):
        raise TypeError(f"threads: expected a ThreadBudget, a number of cores or None, got "
                        f"{type(threads).__name__}")
    return ThreadBudget.for_cores(threads)


def _open_input(av, src, decoder_threads):
    """The input container, its video decoder set to ``decoder_threads`` threads."""
    try:
        inp = av.open(str(src))
    except av.error.FFmpegError as exc:
        raise ValueError(f"{src}: not a readable video ({exc})") from None
    vin = inp.streams.video[0]
    vin.thread_type = "AUTO"                 # frame and slice threads, within the budget
    vin.codec_context.thread_count = int(decoder_threads)
    return inp


def _plane_engine(av, icc, model, undistorter_options, chroma_siting, slots, profile,
                  undistorters):
    """The PlaneEngine for the input's frames (its own pixel format when the engine holds it
    natively, else planar RGB of the same depth: the RGB path) and the OpenCL device."""
    w, h = icc.width, icc.height
    eng_fmt = icc.pix_fmt
    if eng_fmt not in LAYOUTS:
        desc = av.VideoFormat(eng_fmt)
        bits = max((c.bits for c in desc.components), default=8)
        alpha = any(getattr(c, "is_alpha", False) for c in desc.components)
        eng_fmt = rgb_fallback(bits, alpha)
    u = undistorters(model, (w, h), **undistorter_options)
    return PlaneEngine(u, eng_fmt, chroma_siting=chroma_siting, colorspace=icc.colorspace,
                       color_range=icc.color_range, slots=slots, profile=profile), u.device


def _progress_bar(src, info, vin):
    """A tqdm bar over the frames decoded (total: the container's count, else from the
    duration)."""
    tqdm = require("tqdm", "the progress bar").tqdm
    total = info.frames
    if not total and vin.duration and vin.time_base:
        total = int(round(float(vin.duration * vin.time_base * frame_rate(vin))))
    return tqdm(total=total or None, unit="frame", desc=Path(src).name, dynamic_ncols=True)


def _close_quietly(out, inp):
    for c in (out, inp):
        if c is not None:
            try:
                c.close()
            except Exception:  # noqa: BLE001 -- the original error matters
                pass


def _threads(budget, device):
    """The thread counts in force: the budget's, and PoCL's workers (its compute units) on a
    CPU device (None on a GPU)."""
    cpu = bool(device.type & 2)              # CL_DEVICE_TYPE_CPU
    return {"cores": budget.cores, "decoder": budget.decoder,
            "device": device.max_compute_units if cpu else None, "encoder": budget.encoder}


def _summary(src, dst, seconds, stages, engine, enc, threads, tally, in_fmt):
    """The summary dict of :func:`undistort_video`."""
    reader, device, writer = stages
    done = device.done
    times = {"decode": reader.seconds, "undistort": device.seconds, "encode": writer.seconds}
    if engine.profile:
        times.update({f"device_{k}": v for k, v in engine.stage_seconds().items()})
    return {"input": str(src), "output": str(dst), "frames": done, "seconds": seconds,
            "fps": done / seconds if seconds > 0 else float("inf"),
            "stages": times,
            "stage_fps": {k: (done / v if v > 0 else float("inf")) for k, v in times.items()},
            "undistort_share": device.seconds / seconds if seconds > 0 else 0.0,
            "threads": threads,
            "codec": enc.name, "pix_fmt": enc.pix_fmt, "engine_pix_fmt": engine.pix_fmt,
            "path": "planes" if engine.pix_fmt == in_fmt else "rgb",
            "size": tuple(engine.out_size), "copied_streams": writer.output.copied,
            "dropped_streams": writer.output.dropped, "corrupt_frames": tally.corrupt,
            "container_frames": tally.container,
            "warnings": list(enc.warnings) + tally.warnings}

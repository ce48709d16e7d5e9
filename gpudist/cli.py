"""``gpudist <verb>``: a thin command line over the library (parse, call, print)."""
import argparse
import os
import sys
from pathlib import Path

from . import __version__
from .cli_rules import (EXIT_BAD_INPUT, EXIT_FILES_FAILED, EXIT_HELP, EXIT_INTERRUPTED, EXIT_OK,
                        EXIT_UNDETERMINED, Outputs, interruptible, translate)
from .errors import GpudistError

_OVERWRITE_HELP = "replace existing output files (an input is never written)"


def _cmd_devices(args):
    from .cl.device import check_device, choose_device, list_devices
    devices = list_devices()
    if not devices:
        print("no OpenCL device found")
        return 1
    try:
        chosen = choose_device()
    except GpudistError as exc:      # a GPUDIST_DEVICE that matches nothing: list, then fail
        chosen = None
        print(f"gpudist devices: error: {exc}", file=sys.stderr)
    for d in devices:
        mark = "*" if chosen is not None and d.spec == chosen.spec else " "
        print(f"{mark} {d.describe()}")
    if chosen is None:
        return 2
    print(f"gpudist uses [{chosen.spec}] (override with GPUDIST_DEVICE=P:D or a name)")
    if args.check:
        failure = check_device(chosen)
        if failure:
            print(f"gpudist devices: [{chosen.spec}] cannot run gpudist's kernels: {failure}",
                  file=sys.stderr)
            return 1
        print(f"[{chosen.spec}] built and ran a float64 test kernel")
    return 0


def _fill_arg(text):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a grey level or R,G,B, got {text!r}") \
            from None
    if len(vals) not in (1, 3, 4):
        raise argparse.ArgumentTypeError(f"expected 1, 3 or 4 values, got {text!r}")
    return vals[0] if len(vals) == 1 else tuple(vals)


def _add_undistort(sub):
    p = sub.add_parser("undistort", help="undistort images and videos (every frame, every "
                       "stream kept)", description="Undistort INPUT (an image or a video, "
                       "decided by probing the file) through MODEL into OUTPUT. Videos keep "
                       "every frame with its timestamp; audio and subtitles are copied. "
                       "Several INPUTs (files, folders, glob patterns) go into the folder "
                       "-o DIR/, each as DIR/<its name>, with DIR/manifest.jsonl; a second run "
                       "skips the files already done.")
    p.add_argument("input", metavar="INPUT", nargs="+")
    p.add_argument("--model", "-m", metavar="MODEL.json",
                   help="a model saved as JSON (RadialModel, CameraModel, FisheyeModel, "
                   "LensfunModel)")
    _add_lens_options(p)
    p.add_argument("-o", "--output-file", dest="dst", required=True, metavar="OUTPUT")
    p.add_argument("--codec", help="encoder (default: the input's family, h264 -> libx264)")
    p.add_argument("--preset", help="encoder preset (libx264 default: veryfast)")
    p.add_argument("--crf", type=int, help="constant rate factor (libx264 default: 23)")
    p.add_argument("--bitrate", help="target bit rate, e.g. 4M (instead of --crf)")
    p.add_argument("--pix-fmt", dest="pix_fmt", help="output pixel format (default: the input's)")
    p.add_argument("--interpolation", default="linear", choices=("nearest", "linear", "cubic"))
    p.add_argument("--fill", type=_fill_arg, default=0.0, metavar="V|R,G,B",
                   help="colour of pixels without source (RGB, 0..255; default black)")
    p.add_argument("--framing", default="crop", choices=("crop", "fit", "same"),
                   help="output grid: the largest with a source for every pixel (default), "
                   "all of the source, or the input's own grid (OpenCV's undistort)")
    p.add_argument("--output", dest="old_framing", choices=("same", "fit", "crop"),
                   help=argparse.SUPPRESS)           # deprecated name of --framing
    p.add_argument("--chroma-siting", dest="chroma_siting",
                   choices=("left", "center", "topleft"),
                   help="override the format's chroma siting (docs/conventions.md)")
    p.add_argument("--rescale-model", action="store_true",
                   help="accept a model made for another frame size of the same aspect ratio")
    p.add_argument("--skip-corrupt", action="store_true",
                   help="go on past corrupt frames (they are reported)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    _add_batch_options(p)
    p.set_defaults(func=_cmd_undistort)
    return p


def _add_lens_options(p):
    """Where undistort's model comes from when not --model: a lens file or lensfun."""
    p.add_argument("--profile", metavar="FILE", help="a lens profile: Gyroflow JSON, OpenCV "
                   "YAML/XML, lensfun XML, COLMAP cameras.txt or our model JSON (rescaled to "
                   "the input's size)")
    p.add_argument("--lens", metavar="TEXT", help="a lens of lensfun's database, matched as "
                   "lensfun's search does (see `gpudist lenses`)")
    p.add_argument("--focal", type=float, metavar="MM", help="focal length the lens was at")
    p.add_argument("--camera", metavar="TEXT", help="the camera body (its mount and crop "
                   "factor), e.g. \"Canon EOS 600D\"")
    p.add_argument("--exif", action="store_true", help="each photo's lens, focal length and "
                   "camera from its EXIF, looked up in lensfun's database (--lens, --focal, "
                   "--camera override what EXIF says); a photo whose EXIF lacks them fails")


def _add_batch_options(p):
    """Several inputs into -o DIR/ (gpudist.batch): how many at once, and where."""
    g = p.add_argument_group("several inputs (-o DIR/)")
    g.add_argument("--jobs", "-j", type=int, metavar="N", help="files at once (default 1: "
                   "in this process; more: a Dask LocalCluster of N workers when Dask is "
                   "installed, else N processes)")
    g.add_argument("--threads", type=int, metavar="T",
                   help="files at once in this process or in each Dask worker (default 2: "
                   "one is read and encoded while the device resamples another)")
    g.add_argument("--cluster", choices=("local", "processes"),
                   help="run --jobs workers in a Dask LocalCluster or in plain processes")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster (e.g. tcp://host:8786); paths must "
                   "be valid on its workers")


def _is_batch(args):
    """Several inputs, a folder or pattern, or -o DIR/: the batch path; the batch options
    are refused for one input into one file (today's path, unchanged)."""
    from glob import has_magic
    src = Path(args.input[0])
    batch = (len(args.input) > 1 or src.is_dir() or (not src.exists() and has_magic(str(src)))
             or args.dst.endswith(("/", "\\")) or Path(args.dst).is_dir())
    for flag, value in (("--jobs", args.jobs), ("--threads", args.threads),
                        ("--cluster", args.cluster), ("--scheduler", args.scheduler)):
        if value is not None and not batch:
            raise ValueError(f"{flag} goes with several inputs (or a folder) and -o DIR/; got "
                             f"one input and the file -o {args.dst}")
    return batch


def _lens_source(args):
    """The LensSource of --profile / --lens / --exif, or None with --model alone."""
    lensy = [f for f, v in (("--profile", args.profile), ("--lens", args.lens),
                            ("--exif", args.exif)) if v]
    if args.model is not None and not lensy:
        if args.focal is not None or args.camera is not None:
            raise ValueError("--focal/--camera: expected with --lens, --exif or a lensfun "
                             "XML --profile, got them with --model")
        return None
    if args.model is not None or not lensy:
        raise ValueError(f"expected exactly one of model, profile, lens (--model, --profile, "
                         f"--lens or --exif); got {', '.join(['--model'] * bool(args.model) + lensy) or 'none'}")
    from .profiles.source import LensSource
    return LensSource(profile=args.profile, lens=args.lens, focal=args.focal,
                      camera=args.camera, exif=args.exif)


def _undistort_model(args):
    """--model's path, or the LensSource of --profile / --lens / --exif (resolved for the
    input's size by undistort_file)."""
    source = _lens_source(args)
    return args.model if source is None else source


def _cmd_lenses(args):
    from .profiles.lensfun import find_lenses, focal_table
    found = find_lenses(args.text, camera=args.camera)
    for e in found[:args.limit]:
        kinds = sorted({k for k, _, _ in e.distortion}) or ["no distortion calibration"]
        focals = ", ".join(f"{f:g}" for f in focal_table(e))
        print(f"{e.maker}: {e.model} (crop {e.crop_factor:g}; {'/'.join(kinds)}"
              f"{f' at {focals} mm' if focals else ''})")
    if not found:
        print(f"no lens of lensfun's database matches {args.text!r}")
        return 1
    return 0


def _add_lenses(sub):
    p = sub.add_parser("lenses", help="list lenses of lensfun's database matching TEXT",
                       description="List lenses of lensfun's database (lensfunpy) matching "
                       "TEXT, with their calibrated focal lengths.")
    p.add_argument("text", metavar="TEXT")
    p.add_argument("--camera", metavar="TEXT", help="only lenses for this camera's mount")
    p.add_argument("--limit", type=int, default=20, help="at most this many (default 20)")
    p.set_defaults(func=_cmd_lenses)
    return p


def _cmd_undistort(args):
    from . import files
    if args.old_framing is not None:
        print("gpudist undistort: warning: --output is deprecated; use --framing",
              file=sys.stderr)
        args.framing = args.old_framing
    if _is_batch(args):
        return _cmd_undistort_batch(args)
    args.input = args.input[0]
    inputs = [p for p in (args.input, args.model, args.profile) if p is not None]
    dst = Outputs(inputs, args.overwrite).claim(args.dst, "-o")
    model = _undistort_model(args)
    opts = dict(interpolation=args.interpolation, fill=args.fill, output=args.framing,
                overwrite=args.overwrite, rescale_model=args.rescale_model)
    video_opts = dict(codec=args.codec, preset=args.preset, crf=args.crf,
                      bitrate=args.bitrate, pix_fmt=args.pix_fmt,
                      skip_corrupt=args.skip_corrupt, progress=not args.quiet,
                      chroma_siting=args.chroma_siting)
    try:
        s = files.undistort_file(args.input, dst, model, **opts, **video_opts)
    except KeyboardInterrupt:
        print("gpudist undistort: interrupted; nothing written to the output",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    for warning in s.get("warnings", ()):
        print(f"gpudist undistort: warning: {translate(warning)}", file=sys.stderr)
    if not args.quiet:
        _print_undistort_summary(s)
    return EXIT_OK


def _print_undistort_summary(s):
    if "lens" in s:
        print(f"{s['input']}: {s['lens']}")
    if s["kind"] == "image":
        print(f"{s['output']}: {s['size'][0]}x{s['size'][1]} {s['dtype']}, "
              f"{s['seconds']:.2f} s")
        return
    st, th = s["stage_fps"], s["threads"]
    device = "" if th["device"] is None else f", device {th['device']}"
    print(f"{s['output']}: {s['frames']} frames in {s['seconds']:.2f} s "
          f"({s['fps']:.1f} fps; decode {st['decode']:.0f}, undistort "
          f"{st['undistort']:.0f}, encode {st['encode']:.0f} fps; undistort "
          f"{100 * s['undistort_share']:.0f}% of the wall time; threads: decoder "
          f"{th['decoder']}{device}, encoder {th['encoder']}), {s['codec']} "
          f"{s['pix_fmt']}; copied: {', '.join(s['copied_streams']) or 'none'}")
    if s["corrupt_frames"]:
        print(f"skipped corrupt frames: {', '.join(s['corrupt_frames'])}", file=sys.stderr)


def _cmd_undistort_batch(args):
    """``gpudist undistort IN... -o DIR/``: gpudist.batch, one line per file and a total."""
    import time

    from . import batch
    model = _undistort_model(args)
    for flag, value in (("--jobs", args.jobs), ("--threads", args.threads)):
        if value is not None and value < 1:
            raise ValueError(f"{flag}: expected a number >= 1, got {value}")
    jobs = args.jobs or ((os.cpu_count() or 1) if args.cluster else 1)
    threads = args.threads or 2
    opts = dict(interpolation=args.interpolation, fill=args.fill, output=args.framing,
                rescale_model=args.rescale_model, codec=args.codec, preset=args.preset,
                crf=args.crf, bitrate=args.bitrate, pix_fmt=args.pix_fmt,
                skip_corrupt=args.skip_corrupt, chroma_siting=args.chroma_siting)
    t0 = time.perf_counter()
    try:
        with batch.open_client(jobs, args.scheduler, args.cluster, threads) as client:
            rows = batch.undistort_files(args.input, args.dst, model, client=client,
                                         overwrite=args.overwrite, progress=not args.quiet,
                                         threads=threads,
                                         on_row=None if args.quiet else _batch_row_line,
                                         **opts)
    except KeyboardInterrupt:
        print("gpudist undistort: interrupted; the files finished are complete and listed in "
              "manifest.jsonl (a second run resumes)", file=sys.stderr)
        return EXIT_INTERRUPTED
    failed = [r for r in rows if r["status"] == batch.FAILED]
    if not args.quiet:
        _print_batch_total(rows, time.perf_counter() - t0, Path(args.dst) / batch.MANIFEST)
    if failed:
        print(f"gpudist undistort: {len(failed)} of {len(rows)} files failed (see "
              f"{Path(args.dst) / batch.MANIFEST})", file=sys.stderr)
        return EXIT_FILES_FAILED
    return EXIT_OK


def _batch_row_line(row):
    if row["status"] == "failed":
        return f"{row['input']}: FAILED: {translate(row['error'])}"
    if row["status"] == "skipped":
        return f"{row['input']}: skipped ({row['output']} is complete)"
    warned = "".join(f"; warning: {translate(w)}" for w in row.get("warnings", ()))
    lens = f" ({row['lens']})" if row.get("lens") else ""
    return (f"{row['input']} -> {row['output']}: {row['kind']}, {row['frames']} frame(s), "
            f"{row['seconds']:.2f} s{lens}{warned}")


def _print_batch_total(rows, seconds, manifest):
    count = {k: sum(r["status"] == k for r in rows) for k in ("done", "skipped", "failed")}
    frames = sum(r["frames"] for r in rows if r["status"] == "done")
    print(f"{len(rows)} files: {count['done']} done, {count['skipped']} skipped, "
          f"{count['failed']} failed; {frames} frames in {seconds:.2f} s "
          f"({count['done'] / max(seconds, 1e-9):.2f} files/s); manifest {manifest}")


def _number_arg(accept, expected):
    """An argparse type: a float for which ``accept`` holds, else an error saying
    ``expected``."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if not accept(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    return parse


_positive_arg = _number_arg(lambda v: 0 < v < float("inf"), "a finite number > 0")
_unit_arg = _number_arg(lambda v: 0 <= v <= 1, "a number in [0, 1]")
_finite_arg = _number_arg(lambda v: abs(v) < float("inf"), "a finite number")


def _size_arg(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH (e.g. 1072x712), got {text!r}") from None
    return w, h


def _add_fit(sub):
    p = sub.add_parser("fit", help="estimate a radial model from points on straight lines",
                       description="Estimate the radial distortion model from points on "
                       "straight lines (the seed's algebraic method, then least-squares "
                       "refinement); print the report and write the model as JSON. When the "
                       "data do not determine the model it says UNDETERMINED, writes nothing "
                       "(unless --force) and exits with status 3.")
    p.add_argument("source", nargs="*", metavar="IMAGE|VIDEO",
                   help="fit from the pixels alone: edges and straight lines are found "
                   "automatically in this photo, in several photos of one camera (their "
                   "lines pooled; one size, and one camera, lens and focal length where their EXIF "
                   "says), or in --frames frames of this video")
    p.add_argument("--lines", metavar="FILE",
                   help="line points in the primitives format (number of lines; per line "
                   "its point count, then x y pairs)")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="VIDEO: pool the lines of N frames spread over the clip (default 5)")
    p.add_argument("--overlay", metavar="OVERLAY.png",
                   help="IMAGE/VIDEO: write the edges and each detected line in its own "
                   "colour over the (first) frame")
    p.add_argument("--lines-out", metavar="LINES.txt",
                   help="IMAGE/VIDEO: write the detected lines (of every photo or frame) "
                   "in the primitives format")
    p.add_argument("--size", type=_size_arg, metavar="WxH",
                   help="image size (default: the size of --image; with a positional "
                   "IMAGE or VIDEO, checked against its frames)")
    p.add_argument("--center", type=_finite_arg, nargs=2, metavar=("X", "Y"),
                   help="distortion centre, pixels (default: the image centre)")
    p.add_argument("--optimize-center", action="store_true",
                   help="estimate the centre too (coarse search, then refinement)")
    p.add_argument("--kind", default="polynomial", choices=("polynomial", "division"))
    p.add_argument("--params", type=int, nargs="+", default=None, metavar="J",
                   help="powers of the free coefficients k_J (default: 2 4 with --lines; "
                   "with an IMAGE, k2 alone or k2 and k4, chosen on held-out lines)")
    p.add_argument("--force", action="store_true",
                   help="write the model even when the data do not determine it (the "
                   "report says UNDETERMINED; without --force nothing is written and the "
                   "exit status is 3)")
    p.add_argument("--loss", default="linear",
                   choices=("linear", "huber", "soft_l1", "cauchy", "arctan"),
                   help="refinement loss (robust ones have a 1 px inlier scale)")
    p.add_argument("--no-zoom", dest="zoom", action="store_false",
                   help="do not apply the zoom factor s_min")
    p.add_argument("-o", "--output-file", "--output", dest="model_out", required=True,
                   metavar="MODEL.json")
    p.add_argument("--image", metavar="IMG", help="an image to undistort with the model")
    p.add_argument("--undistorted", metavar="OUT.png",
                   help="where to write the undistorted --image; with a positional IMAGE, "
                   "that photo (the first) undistorted")
    p.add_argument("--framing", default="crop", choices=("crop", "fit", "same"),
                   help="undistorted images: the largest output with a source for every pixel "
                   "(default), all of the source, or the input's grid")
    p.set_defaults(func=_cmd_fit)
    return p


def _fit_image_size(args):
    """(w, h) from --size and/or --image (read once; returned with the image or None)."""
    if args.image is not None:
        from .imageio import read_image
        image = read_image(args.image)
        h, w = image.shape[:2]
        if args.size is not None and tuple(args.size) != (w, h):
            raise ValueError(f"--size {args.size[0]}x{args.size[1]} does not match --image "
                             f"({w}x{h})")
        return (w, h), image
    if args.size is None:
        raise ValueError("expected --size WxH (or --image to take the size from)")
    return tuple(args.size), None


def _cmd_fit(args):
    from .fit import fit_lines, read_lines
    if getattr(args, "source", None):
        return _cmd_fit_pixels(args)
    for flag, value in (("--frames", args.frames), ("--overlay", args.overlay),
                        ("--lines-out", args.lines_out)):
        if value is not None:
            raise ValueError(f"{flag} goes with a positional IMAGE or VIDEO, got none")
    if args.lines is None:
        raise ValueError("expected --lines FILE (the points on straight lines) or an IMAGE or "
                         "VIDEO to find them in")
    if (args.image is None) != (args.undistorted is None):
        raise ValueError("--image and --undistorted go together: expected both or neither")
    outs = _fit_outputs(args, [args.lines, args.image])
    size, image = _fit_image_size(args)
    if image is not None:
        image = _fit_dtype(image)
        _check_image_outputs(outs, image)
    res = fit_lines(read_lines(args.lines), image_size=size, center=args.center,
                    optimize_center=args.optimize_center, kind=args.kind,
                    params=tuple(args.params or (2, 4)), zoom=args.zoom, loss=args.loss)
    print(res.report())
    if _undetermined(res, args):
        return EXIT_UNDETERMINED
    res.model.save(outs["-o"], overwrite=args.overwrite)
    print(f"wrote {outs['-o']}")
    if image is not None:
        from .imageio import write_image
        from .undistort import Undistorter
        und = Undistorter(res.model, size, output=args.framing)(image)
        print(f"wrote {write_image(outs['--undistorted'], und, overwrite=args.overwrite)}")
    return EXIT_OK


def _undetermined(res, args):
    """True (and says so) when ``res`` is not determined and --force was not given."""
    if res.determined:
        return False
    if args.force:
        print(f"UNDETERMINED ({res.message}): the model is written anyway (--force)",
              file=sys.stderr)
        return False
    print(f"UNDETERMINED: {res.message}; no model written (--force writes it anyway)",
          file=sys.stderr)
    return True


def _fit_outputs(args, inputs):
    """The checked output paths of ``fit`` by flag (those given)."""
    rules = Outputs(inputs, args.overwrite)
    flags = (("-o", args.model_out), ("--undistorted", args.undistorted),
             ("--overlay", getattr(args, "overlay", None)),
             ("--lines-out", getattr(args, "lines_out", None)))
    return {flag: rules.claim(path, flag) for flag, path in flags if path is not None}


def _cmd_fit_pixels(args):
    """``gpudist fit IMAGE...|VIDEO``: lines found automatically (gpudist.lines), then the
    fit."""
    from .autofit import fit_image
    from .lines.frames import is_video, sample_frames
    if args.lines is not None:
        raise ValueError("expected either --lines FILE or an IMAGE/VIDEO, got both")
    if args.image is not None:
        raise ValueError("--image goes with --lines; with a positional IMAGE, --undistorted "
                         "writes that image undistorted")
    sources = args.source
    outs = _fit_outputs(args, sources)
    videos = [src for src in sources if is_video(src)]
    if videos and len(sources) > 1:
        raise ValueError(f"expected one VIDEO, or photos of one camera, got {len(sources)} "
                         f"inputs with the video {videos[0]!r}")
    if videos:
        from .video.probe import probe
        src = sources[0]
        frames, taken = sample_frames(src, 5 if args.frames is None else args.frames,
                                      total=probe(src).frames)
        print(f"{src}: {len(frames)} frames ({', '.join(map(str, taken))})")
    else:
        if args.frames is not None:
            raise ValueError(f"--frames goes with a VIDEO, got the image {sources[0]!r}")
        frames = [_photo(src) for src in sources]
        _same_size(frames, sources)
        _one_camera(sources)
        _distinct(frames, sources)
        if len(frames) > 1:
            print(f"{len(frames)} photos of one camera: their lines are pooled")
    h, w = frames[0].shape[:2]
    if args.size is not None and tuple(args.size) != (w, h):
        raise ValueError(f"--size {args.size[0]}x{args.size[1]} does not match {sources[0]} "
                         f"({w}x{h})")
    _check_image_outputs(outs, frames[0])
    res = fit_image(frames, kind=args.kind, center=args.center,
                    optimize_center=args.optimize_center or args.center is None,
                    params=None if args.params is None else tuple(args.params),
                    zoom=args.zoom, loss=args.loss)
    print(res.report())
    if _undetermined(res.fit, args):
        return EXIT_UNDETERMINED
    _write_fit_pixels_outputs(args, outs, res, frames)
    return EXIT_OK


def _check_image_outputs(outs, first):
    """Refuse, before the fit, an --undistorted (of ``first``'s kind) or --overlay (BGR uint8)
    path whose format cannot hold it: else the model would be written and the run fail."""
    import numpy as np

    from .imageio import check_writable
    if "--undistorted" in outs:
        check_writable(outs["--undistorted"], first)
    if "--overlay" in outs:
        check_writable(outs["--overlay"], np.zeros((1, 1, 3), np.uint8))


def _fit_dtype(image):
    """``image`` in a dtype the engine takes (uint8, uint16, float32; others as float32)."""
    import numpy as np
    return image if image.dtype in (np.uint8, np.uint16, np.float32) else \
        image.astype(np.float32)


def _photo(src):
    """The photo at ``src`` in a dtype the fit takes (:func:`_fit_dtype`)."""
    from .imageio import read_image
    from .lines.frames import VIDEO_SUFFIXES
    try:
        image = read_image(src)
    except ValueError as exc:
        raise ValueError(f"{exc} (nor is its extension a video's: "
                         f"{', '.join(VIDEO_SUFFIXES)})") from exc
    return _fit_dtype(image)


def _same_size(frames, sources):
    """Refuse photos of another size than the first (one camera, one frame size)."""
    h, w = frames[0].shape[:2]
    for img, src in zip(frames[1:], sources[1:]):
        if img.shape[:2] != (h, w):
            raise ValueError(f"{src}: expected a photo of the first's size {w}x{h} (one "
                             f"camera), got {img.shape[1]}x{img.shape[0]}")


def _one_camera(sources):
    """Refuse photos whose EXIF names another camera, lens or focal length than another's:
    the distortion differs between them (a zoom lens's with its focal length)."""
    from .profiles.exif import camera_mismatch
    why = camera_mismatch(sources)
    if why:
        raise ValueError(f"{why}; expected photos of one camera and lens at one focal "
                         "length (the distortion changes with each)")


def _distinct(frames, sources):
    """Refuse a photo given twice (the same path, or another file of the same pixels): its
    lines would count twice, shrinking the standard errors as if it were new evidence."""
    import hashlib
    seen = {}
    for img, src in zip(frames, sources):
        key = (img.shape, img.dtype.str, hashlib.blake2b(img.tobytes(), digest_size=16).digest())
        if key in seen:
            raise ValueError(f"{src}: the same photo as {seen[key]}; expected distinct photos "
                             "(a repeated photo's lines would count twice)")
        seen[key] = src


def _write_fit_pixels_outputs(args, outs, res, frames):
    from .fit import write_lines
    from .imageio import write_image
    from .lines import write_overlay
    res.model.save(outs["-o"], overwrite=args.overwrite)
    print(f"wrote {outs['-o']}")
    if "--lines-out" in outs:
        write_lines(outs["--lines-out"], res.all_lines(), overwrite=args.overwrite)
        print(f"wrote {outs['--lines-out']}")
    if "--overlay" in outs:
        write_overlay(outs["--overlay"], frames[0], res.detections[0],
                      overwrite=args.overwrite)
        print(f"wrote {outs['--overlay']}")
    if "--undistorted" in outs:
        from .undistort import Undistorter
        h, w = frames[0].shape[:2]
        und = Undistorter(res.model, (w, h), output=args.framing)(frames[0])
        write_image(outs["--undistorted"], und, overwrite=args.overwrite)
        print(f"wrote {outs['--undistorted']}")


def _add_calibrate(sub):
    p = sub.add_parser("calibrate", help="calibrate a camera from chessboard images",
                       description="Detect the chessboard in IMAGES, calibrate the pinhole + "
                       "Brown-Conrady camera (Zhang's method, then the reprojection error "
                       "minimised), print the report and write the camera as JSON.")
    p.add_argument("images", nargs="+", metavar="IMAGES")
    p.add_argument("--board", required=True, metavar="COLSxROWS",
                   help="inner corners per row x per column, e.g. 9x6")
    p.add_argument("--square", type=_positive_arg, default=1.0,
                   help="side of a square (the unit of the translations; default 1)")
    p.add_argument("--markers", metavar="CI,CJ,...",
                   help="squares of the board with a marker dot (OpenCV's radon "
                   "checkerboard), as column,row pairs counted from the board's first square "
                   "(0, 0), e.g. 5,4,5,5,6,5: views showing part of the board are used too")
    p.add_argument("--distortion", default="k1k2p1p2k3",
                   choices=("k1k2", "k1k2p1p2", "k1k2p1p2k3"))
    p.add_argument("--estimate-skew", action="store_true", help="estimate the skew (Zhang)")
    p.add_argument("--fix-principal-point", action="store_true",
                   help="hold the principal point at the image centre")
    p.add_argument("--fix-aspect-ratio", action="store_true", help="hold fx = fy")
    p.add_argument("--fit-on", default="auto", choices=("auto", "device", "host"),
                   help="where the corner fit's per-pixel sums run: the OpenCL device when it "
                   "has float64 (auto, the default), the device, or the host (numpy)")
    p.add_argument("-o", "--output-file", dest="dst", required=True, metavar="camera.json")
    p.add_argument("--undistort-dir", metavar="DIR",
                   help="also write the undistorted images into DIR")
    p.add_argument("--alpha", type=_unit_arg, metavar="A",
                   help="undistorted images: new camera matrix with OpenCV's alpha (0: only "
                   "valid pixels, 1: all source pixels); default: --framing")
    p.add_argument("--framing", default="crop", choices=("crop", "fit", "same"),
                   help="undistorted images: the largest output with a source for every pixel "
                   "(default), all of the source, or the input's grid")
    p.add_argument("--report", metavar="DIR",
                   help="also write a report into DIR: per-view rms, residual vectors, "
                   "coverage of the frame, projection uncertainty, corners on each view "
                   "(PNG) and report.json")
    p.set_defaults(func=_cmd_calibrate)
    return p


def _cmd_calibrate(args):
    from .calib import calibrate_images, parse_board, parse_markers, undistort_images
    rules = Outputs(args.images, args.overwrite)
    dst = rules.claim(args.dst, "-o")
    pattern = parse_board(args.board)
    und = {}
    if args.undistort_dir:
        targets = rules.claim_folder(args.undistort_dir, args.images, "--undistort-dir")
        und = {str(Path(i)): t for i, t in zip(args.images, targets)}
    if args.report:
        from .calib.report import report_files
        for name in report_files(args.images):
            rules.claim(Path(args.report) / name, "--report", folder_made_later=True)
    markers = None if args.markers is None else parse_markers(args.markers)
    res = calibrate_images(args.images, pattern, args.square, markers=markers,
                           fit_on=args.fit_on, distortion=args.distortion, fix_skew=not args.estimate_skew,
                           fix_principal_point=args.fix_principal_point,
                           fix_aspect_ratio=args.fix_aspect_ratio)
    print(res.report())
    res.camera.save(dst, overwrite=args.overwrite)
    print(f"camera written to {dst}")
    if args.report:
        from .calib.report import write_report
        done = write_report(res, args.report, images=res.names, overwrite=args.overwrite)
        print(f"report ({len(done)} files) written to {args.report}")
    if args.undistort_dir:
        done = undistort_images(res.camera, res.names, args.undistort_dir, alpha=args.alpha,
                                overwrite=args.overwrite, output=args.framing,
                                targets=[und[str(Path(n))] for n in res.names])
        print(f"{len(set(done))} undistorted images written to {args.undistort_dir}")
    return EXIT_OK


def build_parser():
    parser = argparse.ArgumentParser(prog="gpudist", description=__doc__, epilog=EXIT_HELP)
    parser.add_argument("--version", action="version", version=f"gpudist {__version__}")
    sub = parser.add_subparsers(dest="verb", required=True)
    p = sub.add_parser("devices", help="list the OpenCL devices and the one gpudist uses",
                       epilog=EXIT_HELP)
    p.add_argument("--check", action="store_true",
                   help="also build and run a float64 test kernel on it; exit status 1 when "
                   "that fails (make runs this after installing)")
    p.set_defaults(func=_cmd_devices)
    for add in (_add_undistort, _add_calibrate, _add_fit):
        p = add(sub)
        p.epilog = EXIT_HELP
        p.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    p = _add_lenses(sub)
    p.epilog = EXIT_HELP
    return parser


def main(argv=None):
    """Run ``gpudist`` with ``argv``; returns the exit status (:data:`EXIT_HELP`)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    with interruptible():
        try:
            return args.func(args) or EXIT_OK
        except (ValueError, TypeError, OSError, GpudistError, ImportError) as exc:
            print(f"gpudist {args.verb}: error: {translate(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print(f"gpudist {args.verb}: interrupted; nothing written", file=sys.stderr)
            return EXIT_INTERRUPTED


def console(argv=None):
    """The ``gpudist`` command (and ``python -m gpudist``): :func:`main`, then the exit."""
    end_process(main(argv))


def end_process(status):
    """Exit with ``status``, skipping the interpreter's teardown when nothing is left to
    finish: no thread but daemons, no child process, stdout and stderr flushed. Releasing
    PoCL, LLVM and the codecs' memory at exit takes 60-100 ms of a video run (a time the
    user waits for, FFmpeg's own exit does not); every output is complete and closed by
    then. Otherwise, and when a flush fails, the normal exit (``sys.exit``)."""
    if not _nothing_left():
        sys.exit(status)
    try:
        if "logging" in sys.modules:
            sys.modules["logging"].shutdown()       # flush its handlers, as atexit would
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):                   # a closed pipe: the normal way out
        sys.exit(status)
    os._exit(status)


def _nothing_left():
    """True when no thread but daemons runs besides this one and no child process is left
    (what the normal exit would wait for)."""
    import threading
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and not t.daemon]
    mp = sys.modules.get("multiprocessing")
    return not others and not (mp is not None and mp.active_children())


if __name__ == "__main__":
    console()

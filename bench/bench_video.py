"""Video undistortion end to end (1080p H.264, 300 frames): `gpudist undistort` against
`ffmpeg -vf lenscorrection=...:i=bilinear` with the same encoder and settings (libx264
veryfast crf 23), FFmpeg's decode + encode and decode alone, and an OpenCV pipeline
(VideoCapture + remap with a cached fixed-point map + VideoWriter); then the undistort stage
alone (upload + kernels + download of yuv420p frames) in frames per second, against cv2.remap
of the same three planes, and the per-stage profile of our pipeline. Each end-to-end run's
CPU seconds (all threads and subprocesses) are printed beside its wall time: on a shared
machine they move less with the other loads than the wall times do.

Targets (issue 14): gpudist end to end at most 1.25x FFmpeg's decode + encode alone and at
most 0.65x FFmpeg lenscorrection. Ours runs under its thread budget
(gpudist.video.threads.ThreadBudget, printed); FFmpeg under its own choice of threads. With
GPUDIST_DEVICE naming a GPU the same script measures the GPU path.

Needs the ffmpeg binary (apt-get install -y ffmpeg). Usage:
    python bench/bench_video.py [--frames 300] [--repeats 5] [--size 1920x1080] [--clip F]
"""
import argparse
import compileall
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from timing import environment, interleaved, medians, report, write_json

ROOT = Path(__file__).resolve().parents[1]
POCL = "POCL_MAX_PTHREAD_COUNT"


def run(cmd):
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stage-repeats", type=int, default=7)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--k1", type=float, default=-0.08,
                    help="FFmpeg lenscorrection k1 (ours: the first-order equivalent model)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a checkout of gpudist (e.g. /work/main) whose CLI runs beside ours, "
                    "for before/after figures in one run")
    ap.add_argument("--clip", type=Path, default=None,
                    help="an H.264 clip to use instead of the generated one (e.g. "
                    "../shared/data/video/cockatoo.mp4); its first --frames frames")
    return ap.parse_args()


def byte_compile():
    """Byte-compile the package the CLI runs import, in place (``__pycache__``, ignored by
    git), as pip does when it installs one: a checkout run under PYTHONDONTWRITEBYTECODE would
    compile every gpudist module again in each CLI process (0.1-0.2 s). A ``--baseline``
    checkout is left as it is (nothing is written into it)."""
    run([sys.executable, "-m", "compileall", "-q", str(ROOT / "gpudist")])


def make_clip(args, ffmpeg, tmp, av):
    """The input: the generated testsrc2 clip, or the first frames of ``--clip``; returns
    (path, w, h) and sets ``args.frames`` to the frames it holds."""
    src = tmp / "in.mp4"
    if args.clip is None:
        # the test clip: testsrc2, H.264 yuv420p, the same settings as every encoder below
        w, h = (int(v) for v in args.size.split("x"))
        run([ffmpeg, "-y", "-loglevel", "error", "-f", "lavfi", "-i",
             f"testsrc2=size={w}x{h}:rate=30", "-frames:v", str(args.frames), "-c:v",
             "libx264", "-preset", "veryfast", "-crf", "23", "-pix_fmt", "yuv420p", str(src)])
    else:                                # its first frames, video only, as they are
        run([ffmpeg, "-y", "-loglevel", "error", "-i", str(args.clip), "-map", "0:v:0",
             "-frames:v", str(args.frames), "-c", "copy", str(src)])
        with av.open(str(src)) as c:
            vs = c.streams.video[0]
            w, h = vs.codec_context.width, vs.codec_context.height
            args.frames = sum(1 for _ in c.demux(vs) if _.size)
    return src, w, h


def lens_model(gpudist, args, w, h):
    """Our model equivalent to FFmpeg's lenscorrection with ``--k1``."""
    # FFmpeg's lenscorrection: source radius = r (1 + k1 (r / r0)^2), r0 = half diagonal,
    # r the output radius. Ours, to first order the same: undistorted radius
    # = rho (1 - k1 rho^2 / r0^2) (RadialModel polynomial, L = 1 + k_2 rho^2).
    r0 = np.hypot(w, h) / 2
    model = gpudist.RadialModel(((w - 1) / 2, (h - 1) / 2), [1.0, 0.0, -args.k1 / r0 ** 2],
                                image_size=(w, h))
    return model


def workloads(args, ffmpeg, tmp, src, model, mpath, w, h, m16, m16f):
    """The end-to-end runs (name -> callable), and the list our API run's summaries go to."""
    import cv2
    from gpudist.video import undistort_video
    enc = ["-c:v", "libx264", "-preset", "veryfast", "-crf", "23"]
    outs = {k: tmp / f"{k}.mp4" for k in ("ff_lens", "ff_enc", "ours_cli", "ours_api", "cv")}

    def ff_lens():
        run([ffmpeg, "-y", "-loglevel", "error", "-i", str(src), "-vf",
             f"lenscorrection=k1={args.k1}:k2=0:i=bilinear", *enc, str(outs["ff_lens"])])

    def ff_enc():
        run([ffmpeg, "-y", "-loglevel", "error", "-i", str(src), *enc, str(outs["ff_enc"])])

    def ff_dec():
        run([ffmpeg, "-y", "-loglevel", "error", "-i", str(src), "-f", "null", "-"])

    def ours_cli():
        run([sys.executable, "-m", "gpudist", "undistort", str(src), "--model", str(mpath),
             "-o", str(outs["ours_cli"]), "--codec", "libx264", "--preset", "veryfast",
             "--crf", "23", "--overwrite", "--quiet"])

    def baseline_cli():
        env = dict(os.environ, PYTHONPATH=str(args.baseline.resolve()))
        env.pop(POCL, None)                      # the baseline under its own choice
        subprocess.run([sys.executable, "-m", "gpudist", "undistort", str(src), "--model",
                        str(mpath), "-o", str(tmp / "baseline.mp4"), "--codec", "libx264",
                        "--preset", "veryfast", "--crf", "23", "--overwrite", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)

    summaries = []

    def ours_api():
        summaries.append(undistort_video(src, outs["ours_api"], model, codec="libx264",
                                         preset="veryfast", crf=23, overwrite=True,
                                         profile=True))

    def opencv():
        cap = cv2.VideoCapture(str(src))
        wr = cv2.VideoWriter(str(outs["cv"]), cv2.VideoWriter_fourcc(*"mp4v"), 30, (w, h))
        buf = None
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            buf = cv2.remap(frame, m16, m16f, cv2.INTER_LINEAR, dst=buf,
                            borderMode=cv2.BORDER_CONSTANT)
            wr.write(buf)
        cap.release()
        wr.release()

    # in each round the runs a target compares follow one another (floor, CLI, lenscorrection,
    # API; backwards every second round): the paired ratios compare like with like
    runs = {"ffmpeg decode + x264 (no filter)": ff_enc, "gpudist undistort (CLI)": ours_cli,
            "ffmpeg lenscorrection bilinear + x264": ff_lens,
            "gpudist.undistort_video (API)": ours_api, "ffmpeg decode only": ff_dec,
            "OpenCV capture+remap+VideoWriter(mp4v)": opencv}
    if args.baseline is not None:
        runs[f"baseline CLI ({args.baseline})"] = baseline_cli
    return runs, outs, summaries


def check_outputs(av, ref, args, src, outs, m):
    """Correctness before any number: every run keeps every frame; ours matches the
    reference (PSNR of the first frame's luma)."""
    n_in = sum(1 for _ in av.open(str(src)).decode(video=0))
    for k in ("ours_api", "ff_lens", "cv"):
        n = sum(1 for _ in av.open(str(outs[k])).decode(video=0))
        assert n == n_in == args.frames, (k, n, n_in)
    with av.open(str(src)) as c:
        f_in = next(c.decode(video=0))
    with av.open(str(outs["ours_api"])) as c:
        f_out = next(c.decode(video=0))
    y_in = f_in.to_ndarray(format="gray").astype(np.float64)
    y_ref = ref.to_dtype(ref.remap(y_in, m.astype(np.float64), "linear", 16), np.uint8)
    y_out = f_out.to_ndarray(format="gray").astype(np.float64)
    with av.open(str(outs["ff_lens"])) as c:
        y_ff = next(c.decode(video=0)).to_ndarray(format="gray").astype(np.float64)

    def psnr(a, b):
        return 10 * np.log10(255 ** 2 / np.mean((a - b) ** 2))

    quality = {"ours_vs_reference_psnr_db": psnr(y_out, y_ref),
               "ffmpeg_lenscorrection_vs_our_reference_psnr_db": psnr(y_ff, y_ref)}
    assert quality["ours_vs_reference_psnr_db"] > 30, quality
    print(f"quality (first frame, luma): {json.dumps(quality)}")
    return quality


def _cpu_seconds():
    """User + system CPU seconds of this process and of the subprocesses it waited for."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), \
        resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def with_cpu(runs):
    """``runs`` wrapped to record each call's CPU seconds (all threads, subprocesses
    included: a figure that the other loads of a shared machine inflate less than the wall
    time) and the 1-minute load average after it; returns (wrapped runs, {name: [s]},
    {name: [load]})."""
    cpu, load = {name: [] for name in runs}, {name: [] for name in runs}

    def wrap(name, fn):
        def call():
            t0 = _cpu_seconds()
            fn()
            cpu[name].append(_cpu_seconds() - t0)
            load[name].append(os.getloadavg()[0])
        return call

    return {name: wrap(name, fn) for name, fn in runs.items()}, cpu, load


def cpu_report(cpu, load, floor_key):
    """Print the median CPU seconds of each run and its ratio to the floor's."""
    med = medians(cpu)
    print("\nCPU seconds (user + sys, median; load average after the runs):")
    for name, v in med.items():
        print(f"  {name:<40s} {v:8.2f} s  {v / med[floor_key]:5.2f}x the floor's  "
              f"(load {min(load[name]):.1f}-{max(load[name]):.1f})")
    return med


def paired_ratios(times):
    """Each target ratio taken within each round (the runs of a round follow one another,
    so a machine whose speed drifts between rounds cancels), the median over the rounds."""
    floor = times["ffmpeg decode + x264 (no filter)"]
    lens = times["ffmpeg lenscorrection bilinear + x264"]
    out = {}
    for name, key in (("cli", "gpudist undistort (CLI)"),
                      ("api", "gpudist.undistort_video (API)")):
        out[f"ours_{name}_over_ffmpeg_decode_encode"] = statistics.median(
            a / b for a, b in zip(times[key], floor))
        out[f"ours_{name}_over_ffmpeg_lenscorrection"] = statistics.median(
            a / b for a, b in zip(times[key], lens))
    return out


def end_to_end(args, runs, summaries, budget, w, h):
    """The interleaved end-to-end runs: medians, ratios against the targets, CPU seconds,
    our stages and thread counts."""
    summaries.clear()
    timed, cpu, load = with_cpu(runs)
    # the previous run's output is flushed to disk first (no run pays for another's writes),
    # and every second round runs backwards (the floor is first in one, last in the next)
    times = interleaved(timed, repeats=args.repeats, warmup=0, before=os.sync, alternate=True)
    med = medians(times)
    report(f"end to end, {w}x{h} H.264, {args.frames} frames (median of {args.repeats}), ms",
           med, baseline="ffmpeg lenscorrection bilinear + x264")
    floor, lens = med["ffmpeg decode + x264 (no filter)"], \
        med["ffmpeg lenscorrection bilinear + x264"]
    ratios = {}
    for name, key in (("cli", "gpudist undistort (CLI)"),
                      ("api", "gpudist.undistort_video (API)")):
        ratios[f"ours_{name}_over_ffmpeg_decode_encode"] = med[key] / floor
        ratios[f"ours_{name}_over_ffmpeg_lenscorrection"] = med[key] / lens
    if args.baseline is not None:
        ratios["baseline_cli_over_ffmpeg_decode_encode"] = \
            med[f"baseline CLI ({args.baseline})"] / floor
        ratios["baseline_cli_over_ffmpeg_lenscorrection"] = \
            med[f"baseline CLI ({args.baseline})"] / lens
    ratios["ours_api_over_opencv"] = med["gpudist.undistort_video (API)"] / \
        med["OpenCV capture+remap+VideoWriter(mp4v)"]
    print("time ratios (<1: gpudist faster):",
          json.dumps({k: round(v, 3) for k, v in ratios.items()}))
    paired = paired_ratios(times)
    for name in ("cli", "api"):
        a = ratios[f"ours_{name}_over_ffmpeg_decode_encode"]
        b = ratios[f"ours_{name}_over_ffmpeg_lenscorrection"]
        pa = paired[f"ours_{name}_over_ffmpeg_decode_encode"]
        pb = paired[f"ours_{name}_over_ffmpeg_lenscorrection"]
        print(f"targets ({name}): {a:.2f}x decode+encode (<= 1.25: "
              f"{'met' if a <= 1.25 else 'not met'}), {b:.2f}x lenscorrection (<= 0.65: "
              f"{'met' if b <= 0.65 else 'not met'}); paired within each round: {pa:.2f}x "
              f"({'met' if pa <= 1.25 else 'not met'}), {pb:.2f}x "
              f"({'met' if pb <= 0.65 else 'not met'})")
    stage_profile = {k: float(np.median([s["stages"][k] for s in summaries]))
                     for k in summaries[0]["stages"]}
    share = float(np.median([s["undistort_share"] for s in summaries]))
    print("our stages (thread-busy seconds, median):",
          json.dumps({k: round(v, 3) for k, v in stage_profile.items()}),
          f"undistort {100 * share:.0f}% of the wall time")
    threads = summaries[0]["threads"]
    print(f"threads: gpudist {json.dumps(threads)} (budget for {budget.cores} cores, "
          f"{POCL}={os.environ.get(POCL)}); ffmpeg: its own choice (no -threads)")

    cpu_med = cpu_report(cpu, load, "ffmpeg decode + x264 (no filter)")
    return {"end_to_end_ms": med, "end_to_end_all_ms": times, "ratios": ratios,
            "paired_ratios": paired,
            "cpu_seconds": cpu_med, "cpu_seconds_all": cpu, "load_average": load,
            "our_stage_seconds": stage_profile, "undistort_share": share, "threads": threads}


def stage_alone(args, av, u, src, w, h, m16, m16f):
    """The undistort stage alone: decoded yuv420p frames already in memory, ours against
    cv2.remap of the same three planes."""
    import cv2
    from gpudist.video import PlaneEngine
    with av.open(str(src)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        frames = [f.reformat(format="yuv420p") if f.format.name != "yuv420p" else f
                  for _, f in zip(range(60), c.decode(s))]
    eng = PlaneEngine(u, "yuv420p", slots=2, profile=True)
    out_frames = [av.VideoFrame(w, h, "yuv420p") for _ in range(2)]

    def stage_ours():
        inflight = []
        for i, f in enumerate(frames):
            inflight.append(eng.submit(f, out_frames[i % 2]))
            if len(inflight) == 2:
                inflight.pop(0).wait()
        for p in inflight:
            p.wait()
        eng.finish()

    planes_in = [np.frombuffer(f.planes[0], np.uint8).reshape(h, -1)[:, :w] for f in frames]
    uv_in = [[np.frombuffer(f.planes[k], np.uint8).reshape(h // 2, -1)[:, :w // 2]
              for k in (1, 2)] for f in frames]
    cmap = [pm for p, pm in eng.plane_maps() if p.shift_x][0]
    cmx = np.where(np.isfinite(cmap[..., 0]), cmap[..., 0], -10).astype(np.float32)
    cmy = np.where(np.isfinite(cmap[..., 1]), cmap[..., 1], -10).astype(np.float32)
    c16, c16f = cv2.convertMaps(cmx, cmy, cv2.CV_16SC2)
    yb = np.empty((h, w), np.uint8)
    cb = np.empty((h // 2, w // 2), np.uint8)

    def stage_cv():
        for y, (pu, pv) in zip(planes_in, uv_in):
            cv2.remap(y, m16, m16f, cv2.INTER_LINEAR, dst=yb, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=16)
            cv2.remap(pu, c16, c16f, cv2.INTER_LINEAR, dst=cb, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=128)
            cv2.remap(pv, c16, c16f, cv2.INTER_LINEAR, dst=cb, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=128)

    stage_ours()
    eng.stage_seconds()
    eng._stage_ns = {k: 0 for k in eng._stage_ns}
    st = interleaved({"gpudist PlaneEngine yuv420p": stage_ours,
                      "cv2.remap Y+U+V (cached 16-bit map)": stage_cv},
                     repeats=args.stage_repeats, warmup=1)
    stage_med = medians(st)
    n = len(frames)
    dev = eng.stage_seconds()
    runs = args.stage_repeats + 1
    stage_fps = {k: n / (v / 1e3) for k, v in stage_med.items()}
    device_ms = {k: v / (runs * n) * 1e3 for k, v in dev.items()}
    report(f"undistort stage alone, {w}x{h} yuv420p, {n} frames, ms", stage_med,
           baseline="cv2.remap Y+U+V (cached 16-bit map)")
    print("stage fps:", json.dumps({k: round(v, 1) for k, v in stage_fps.items()}),
          "(target >= 300)")
    print("device ms per frame:", json.dumps({k: round(v, 3) for k, v in device_ms.items()}))

    return {"stage_alone_ms": stage_med, "stage_fps": stage_fps,
            "device_ms_per_frame": device_ms}


def main():
    args = parse_args()
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        sys.exit("bench_video needs the ffmpeg binary: apt-get install -y ffmpeg")
    # the thread budget, claimed before this process initialises OpenCL (PoCL reads it then)
    from gpudist.video.threads import ThreadBudget
    budget = ThreadBudget.for_cores()
    budget.claim_device_threads()
    import av
    import cv2
    import gpudist
    from gpudist import reference as ref

    tmp = Path(tempfile.mkdtemp(prefix="gpudist-bench-video-"))
    byte_compile()
    src, w, h = make_clip(args, ffmpeg, tmp, av)
    model = lens_model(gpudist, args, w, h)
    mpath = tmp / "model.json"
    model.save(mpath)
    u = gpudist.Undistorter(model, (w, h))
    m = u.map
    mapx = np.where(np.isfinite(m[..., 0]), m[..., 0], -10).astype(np.float32)
    mapy = np.where(np.isfinite(m[..., 1]), m[..., 1], -10).astype(np.float32)
    m16, m16f = cv2.convertMaps(mapx, mapy, cv2.CV_16SC2)
    # the CLI starts from byte-compiled modules, as an installed package does (where
    # PYTHONDONTWRITEBYTECODE is set, an edited checkout would compile them in every run)
    compileall.compile_dir(str(Path(gpudist.__file__).parent), quiet=1)
    runs, outs, summaries = workloads(args, ffmpeg, tmp, src, model, mpath, w, h, m16, m16f)
    # warm-up, and the outputs the check reads (the CLI's run also fills the on-disk caches
    # of compiled programs, PoCL's and gpudist's, as any earlier run on the machine would)
    for name in ("gpudist.undistort_video (API)", "gpudist undistort (CLI)",
                 "ffmpeg lenscorrection bilinear + x264",
                 "OpenCV capture+remap+VideoWriter(mp4v)"):
        runs[name]()
    quality = check_outputs(av, ref, args, src, outs, m)
    payload = {"env": environment(u.device_info), "size": [w, h], "frames": args.frames,
               "k1": args.k1, "quality": quality}
    payload.update(end_to_end(args, runs, summaries, budget, w, h))
    payload.update(stage_alone(args, av, u, src, w, h, m16, m16f))
    payload.update({"ffmpeg": subprocess.run([ffmpeg, "-version"], capture_output=True,
                                             text=True).stdout.splitlines()[0],
                    "pyav": av.__version__})
    write_json("bench_video", payload)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    os.chdir(ROOT)
    sys.path.insert(0, str(ROOT / "bench"))
    main()

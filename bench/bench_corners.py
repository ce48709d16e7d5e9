"""Chessboard corners on truth, and calibration on two real sets: ours against OpenCV's.

1. Rendered views (gpudist.calib.render: perspective, lens distortion, blur, vignetting,
   noise; corners known exactly): corner RMS error against the truth for our X-junction fit
   (gpudist.calib.corners, started from the classic detector), cv2.cornerSubPix with
   winSize (5, 5) and (11, 11) (windows of 11 x 11 and 23 x 23 pixels), the SB detector with
   CALIB_CB_ACCURACY, and SB with CALIB_CB_NORMALIZE_IMAGE added.
2. Real sets, each calibrated by gpudist.calibrate on the corners of each method (ours:
   gpudist.calib.detect_boards, as `gpudist calibrate` finds them): views found, rms, and the largest distance of (fx, fy, cx, cy) from the set's published
   reference. OpenCV samples left*.jpg (9x6, k1 k2 p1 p2 k3): the reference is OpenCV's own
   calibration of them (shared/data/lens_profiles/opencv/left_camera.yml: classic detector,
   cornerSubPix winSize (5, 5)). Bouguet's Caltech example Image1-20.tif (13x12, 30 mm, k1 k2 p1 p2):
   the reference is the toolbox's published Calib_Results.m of that example.

3. The corner fit's time per image, host (numpy float64) against device (kernels/corners.cl,
   float64), interleaved, medians, from the same detector corners; and the share of
   calibrate_images' time (`gpudist calibrate`: detection, fit, calibration) spent in the fit,
   with the fit on the host and on the device.

Usage: python bench/bench_corners.py [--views N] [--real-only | --rendered-only |
       --timing-only | --layouts] [--images N] [--repeats N]
"""
import argparse
import re
import sys
from pathlib import Path

import numpy as np

from timing import environment, write_json

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
#: Bouguet's Caltech toolbox, first calibration example, Calib_Results.m: fc, cc (pixels, the
#: centre of the top-left pixel at (0, 0)), kc = k1 k2 p1 p2 (k3 = 0)
BOUGUET_REFERENCE = {"fx": 657.462902987407233, "fy": 657.946729179114413,
                     "cx": 303.136648967949213, "cy": 242.569349480213276}
CONDITIONS = {                     # rendered-view conditions: blur sigma px, noise grey levels
    "sharp, low noise": {"blur": 0.5, "noise": 1.0, "vignetting": 0.2},
    "mild blur, noise 2": {"blur": 0.8, "noise": 2.0, "vignetting": 0.3},
    "blurred, noisy": {"blur": 1.4, "noise": 4.0, "vignetting": 0.4},
}
METHODS = ("ours", "cornerSubPix win 5", "cornerSubPix win 11", "SB accuracy",
           "SB normalize")
#: ours on the host (numpy) as well: its largest distance from the device's is reported
OURS_HOST = "ours, host sums"


def _order(c):
    c = np.asarray(c, dtype=np.float64).reshape(-1, 2)
    return c[::-1].copy() if c[0].sum() > c[-1].sum() else c


def corners_by_method(cv2, gray, pattern):
    """{method: (N, 2) corners or None} for one image (all from the same initial board); ours
    with the sums of ``find_chessboard`` (fit_on="auto") and, as OURS_HOST, on the host."""
    from gpudist.calib.corners import refine_corners
    from gpudist.calib.targets import fit_sums
    out = dict.fromkeys(METHODS + (OURS_HOST,))
    ok, c = cv2.findChessboardCorners(gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH |
                                      cv2.CALIB_CB_NORMALIZE_IMAGE)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    sb = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    ok_sb, s = cv2.findChessboardCornersSB(gray, pattern, flags=sb)
    ok_sn, sn = cv2.findChessboardCornersSB(gray, pattern,
                                            flags=sb | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        for name, half in (("cornerSubPix win 5", 5), ("cornerSubPix win 11", 11)):
            out[name] = _order(cv2.cornerSubPix(gray, c.copy(), (half, half), (-1, -1), crit))
    out["SB accuracy"] = _order(s) if ok_sb else None
    out["SB normalize"] = _order(sn) if ok_sn else None
    start = out["cornerSubPix win 5"] if ok else out["SB normalize"]
    if start is not None:
        for name, sums in (("ours", fit_sums("auto")), (OURS_HOST, fit_sums("host"))):
            fit = refine_corners(gray, start, pattern, sums=sums)
            out[name] = np.where(fit.ok[:, None], fit.points, np.nan)
    return out


def rendered(cv2, n_views):
    from gpudist.calib.render import random_views
    from gpudist.models.camera import CameraModel
    cam = CameraModel([[560.0, 0, 322.0], [0, 558.0, 241.0], [0, 0, 1]],
                      (-0.22, 0.07, 0.0008, -0.0004, 0.0), (640, 480))
    results = {}
    for k, (cond, opts) in enumerate(CONDITIONS.items()):
        errs = {m: [] for m in METHODS + (OURS_HOST,)}
        host_gap = 0.0
        for v in random_views(cam, (9, 6), n_views, seed=100 + k, **opts):
            got = corners_by_method(cv2, v.image, (9, 6))
            if got["ours"] is not None:
                host_gap = max(host_gap, float(np.nanmax(np.abs(got["ours"] - got[OURS_HOST]))))
            for m, c in got.items():
                if c is not None:
                    d = np.hypot(*(c - v.corners).T)
                    errs[m].append(d[np.isfinite(d)])
        row = {m: {"rms_px": float(np.sqrt(np.mean(np.concatenate(e) ** 2))),
                   "max_px": float(np.concatenate(e).max()), "views": len(e)}
               for m, e in errs.items() if e}
        best = min(v["rms_px"] for m, v in row.items() if not m.startswith("ours"))
        row["ours_over_best_opencv"] = row["ours"]["rms_px"] / best
        row["ours_device_minus_host_max_px"] = host_gap
        results[cond] = row
        print(f"\nrendered, {cond} ({opts}), {n_views} views of 9x6, 640x480:")
        for m in METHODS:
            if m in row:
                print(f"  {m:<20s} rms {row[m]['rms_px']:.4f} px  max {row[m]['max_px']:.4f}"
                      f"  ({row[m]['views']} views)")
        print(f"  ours / best OpenCV: {row['ours_over_best_opencv']:.2f}; ours device - host: "
              f"max {host_gap:.1e} px")
    return results


def _opencv_reference():
    text = (DATA / "lens_profiles" / "opencv" / "left_camera.yml").read_text()
    block = text[text.index("camera_matrix"):text.index("distortion_coefficients")]
    vals = [float(v) for v in re.findall(r"[-+]?\d+\.?\d*(?:[eE][-+]?\d+)?",
                                         block[block.index("data"):])]
    return {"fx": vals[0], "fy": vals[4], "cx": vals[2], "cy": vals[5]}


def _sets():
    """{name: (paths, pattern, square, distortion, reference K entries)} of the real sets."""
    return {"opencv left*.jpg 9x6": (sorted((DATA / "chessboard_opencv").glob("left*.jpg")),
                                     (9, 6), 1.0, "k1k2p1p2k3", _opencv_reference()),
            "bouguet Image1-20 13x12": ([DATA / "calib_bouguet" / f"Image{i}.tif"
                                         for i in range(1, 21)], (13, 12), 30.0, "k1k2p1p2",
                                        BOUGUET_REFERENCE)}


def real_sets(cv2):
    import gpudist
    from gpudist.calib import board_points, detect_boards
    from gpudist.imageio import read_image
    results = {}
    for name, (paths, pattern, square, dist, ref) in _sets().items():
        per = {m: ([], []) for m in METHODS + (OURS_HOST,)}
        board = board_points(pattern, square)
        for p in paths:
            for m, c in corners_by_method(cv2, read_image(p, grey=True), pattern).items():
                if c is not None and m in METHODS[1:]:
                    per[m][0].append(board)
                    per[m][1].append(c)
        for m, on in (("ours", "auto"), (OURS_HOST, "host")):   # what `gpudist calibrate` uses
            det = detect_boards(paths, pattern, fit_on=on)
            per[m] = (det.object_points(pattern, square), det.corners)
        row = {}
        refk = np.array([ref[k] for k in ("fx", "fy", "cx", "cy")])
        for m, (objs, imgs) in per.items():
            res = gpudist.calibrate(objs, imgs, (640, 480), distortion=dist)
            k = np.array([res.K[0, 0], res.K[1, 1], res.K[0, 2], res.K[1, 2]])
            row[m] = {"views": len(imgs), "rms_px": res.rms,
                      "K_max_distance_px": float(np.abs(k - refk).max()),
                      "fx_fy_cx_cy": k.tolist()}
        results[name] = row
        print(f"\nreal set {name} ({dist}); reference fx fy cx cy = {refk.round(3).tolist()}")
        for m, v in row.items():
            print(f"  {m:<20s} views {v['views']:2d}  rms {v['rms_px']:.4f} px  "
                  f"max |K - ref| {v['K_max_distance_px']:.3f} px  "
                  f"{np.round(v['fx_fy_cx_cy'], 2).tolist()}")
    return results


def _starts(paths, pattern):
    """(grey image, detector corners) per image where find_chessboard's detectors find the
    board: the fit's starting points."""
    from gpudist.calib.targets import DETECTORS, _as_gray, _find
    from gpudist.imageio import read_image
    out = []
    for p in paths:
        grey = _as_gray(read_image(p, grey=True))
        start, _, _ = _find(grey, pattern, DETECTORS, "opencv")
        if start is not None:
            out.append((p.name, grey, start))
    return out


def fit_timing(n_images=4, repeats=5):
    """The corner fit per image, host against device, interleaved (warm-up, medians): per
    set {image: {host_ms, device_ms}}, with the largest corner difference (checked < 1e-4 px
    before a time counts)."""
    from gpudist.calib.corners import refine_corners
    from gpudist.calib.targets import fit_sums
    from timing import interleaved, medians
    device = fit_sums("device")
    out = {}
    for name, (paths, pattern, *_) in _sets().items():
        rows = {}
        for img, grey, start in _starts(paths[:n_images], pattern):
            a = refine_corners(grey, start, pattern)
            b = refine_corners(grey, start, pattern, sums=device)
            gap = float(np.abs(a.points - b.points).max())
            assert gap < 1e-4 and (a.ok == b.ok).all(), (img, gap)
            med = medians(interleaved({
                "host": lambda: refine_corners(grey, start, pattern),
                "device": lambda: refine_corners(grey, start, pattern, sums=device)},
                repeats=repeats, warmup=1))
            rows[img] = {"host_ms": med["host"], "device_ms": med["device"],
                         "corners": len(start), "iterations": a.iterations, "max_gap_px": gap}
            print(f"  {name} {img}: fit host {med['host']:.1f} ms, device "
                  f"{med['device']:.1f} ms ({med['host'] / med['device']:.1f}x), "
                  f"{len(start)} corners, {a.iterations} iterations, gap {gap:.0e} px")
        out[name] = rows
    return out


#: kernel layouts timed by --layouts: (layout, work-group size)
LAYOUTS = (("group", 1), ("group", 8), ("group", 32), ("item", 8), ("item", 32))


def layout_timing(repeats=15):
    """Kernel time (profiling events, medians) of corner_normal and corner_cost per layout,
    on the first Bouguet image's corners at the fit's start (the sums checked against the
    float64 twin first)."""
    from gpudist.calib.corner_sums import CornerSums
    from gpudist.calib.corners import (HostSums, RADIUS_FRACTION, _initial, _linear_start,
                                       grid_directions)
    paths, pattern = _sets()["bouguet Image1-20 13x12"][:2]
    _, grey, start = _starts(paths[:1], pattern)[0]
    radius = np.clip(RADIUS_FRACTION * grid_directions(start, pattern)[2], 2.5, 8.0)
    theta = _initial(start, pattern, radius)
    _linear_start(HostSums(grey), theta, radius)
    want = HostSums(grey).normal(theta, theta[:, :2], radius)[2]
    out = {}
    for layout, wg in LAYOUTS:
        eng = CornerSums(layout=layout, wg=wg, profile=True)
        sums = eng.bind(grey)
        for _ in range(repeats):
            got = sums.normal(theta, theta[:, :2], radius)[2]
            sums.cost(theta, theta[:, :2], radius)
        assert np.allclose(got, want, rtol=1e-12)
        ms = {}
        for label, t in eng.log_profile()[2:]:                   # the first pair warms up
            ms.setdefault(label, []).append(t)
        out[f"{layout} {eng.wg}"] = row = {k: float(np.median(v)) for k, v in ms.items()}
        print(f"  layout {layout:5s} wg {eng.wg:2d}: corner_normal {row['corner_normal']:.2f} "
              f"ms, corner_cost {row['corner_cost']:.2f} ms ({len(start)} corners)")
    return out


def calibrate_share():
    """Wall and CPU time of calibrate_images on each set with the fit on the host and on the
    device, and the share of it spent in refine_corners."""
    import time
    from gpudist.calib import calibrate_images, targets
    real = targets.refine_corners
    spent = {"wall": 0.0, "cpu": 0.0}

    def timed(*a, **k):
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return real(*a, **k)
        finally:
            spent["wall"] += time.perf_counter() - t0
            spent["cpu"] += time.process_time() - c0
    out = {}
    targets.refine_corners = timed
    try:
        for name, (paths, pattern, square, dist, _) in _sets().items():
            for on in ("host", "device"):
                spent.update(wall=0.0, cpu=0.0)
                t0, c0 = time.perf_counter(), time.process_time()
                res = calibrate_images(paths, pattern, square, fit_on=on, distortion=dist)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                out[f"{name}, fit on {on}"] = row = {
                    "wall_s": wall, "cpu_s": cpu, "fit_wall_s": spent["wall"],
                    "fit_cpu_s": spent["cpu"], "fit_share_wall": spent["wall"] / wall,
                    "fit_share_cpu": spent["cpu"] / cpu, "rms_px": res.rms}
                print(f"  calibrate {name}, fit on {on}: {wall:.1f} s wall ({cpu:.1f} s CPU), "
                      f"fit {row['fit_share_wall']:.0%} of wall, {row['fit_share_cpu']:.0%} "
                      f"of CPU; rms {res.rms:.4f} px")
    finally:
        targets.refine_corners = real
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--views", type=int, default=4, help="rendered views per condition")
    ap.add_argument("--real-only", action="store_true")
    ap.add_argument("--rendered-only", action="store_true")
    ap.add_argument("--timing-only", action="store_true", help="only part 3")
    ap.add_argument("--layouts", action="store_true", help="only the kernel layouts' times")
    ap.add_argument("--images", type=int, default=4, help="timing: images per real set")
    ap.add_argument("--repeats", type=int, default=5, help="timing: interleaved repeats")
    args = ap.parse_args()
    import cv2
    out = {"env": environment()}
    if args.layouts:
        print("kernel time per layout (shared machine: medians)")
        out["layouts"] = layout_timing()
        return write_json("bench_corners_layouts", out)
    if not (args.real_only or args.timing_only):
        out["rendered"] = rendered(cv2, args.views)
    if args.rendered_only:
        pass
    elif not DATA.is_dir():
        print(f"real sets skipped: {DATA} is absent", file=sys.stderr)
    else:
        if not args.timing_only:
            out["real"] = real_sets(cv2)
        print("\ncorner fit per image, host vs device (shared machine: medians of interleaved "
              "runs)")
        out["fit_timing"] = fit_timing(args.images, args.repeats)
        out["calibrate_share"] = calibrate_share()
    write_json("bench_corners", out)


if __name__ == "__main__":
    main()

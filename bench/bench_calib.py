"""Camera calibration and the camera map: gpudist against OpenCV in one process, interleaved.

Workloads: the chessboard corner fit per image, host vs device (bench_corners.fit_timing: a
left*.jpg and a Bouguet image, interleaved medians); calibrate() vs cv2.calibrateCamera on the
same detected chessboard corners (OpenCV's left*.jpg, 9x6) and on synthetic views; the camera map build (Undistorter with a CameraModel:
kernels/camera_map.cl, queue.finish() inside) vs cv2.initUndistortRectifyMap (float32 maps);
per-frame undistortion vs cv2.remap with the same map. Results are checked before they count.

Usage: python bench/bench_calib.py [--repeats N] [--threads T] [--rounds R] [--calib-only]
"""
import argparse
import os
import sys
from pathlib import Path

import numpy as np

from timing import environment, interleaved, medians, report, write_json

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SIZES = {"vga": (640, 480), "1080p": (1920, 1080)}


def _calibration_cases():
    """{name: (object points, image points, image size)}: OpenCV's left*.jpg (9x6, corners as
    calibrate_images finds them) and synthetic views (20 and 200, 0.3 px noise)."""
    from gpudist.calib import detect_boards
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from calib_synth import SIZE, dataset
    cases = {}
    folder = DATA / "chessboard_opencv"
    if folder.is_dir():
        det = detect_boards(sorted(folder.glob("left*.jpg")), (9, 6))
        cases["chessboard_left_13x54"] = (det.object_points((9, 6)), det.corners,
                                          det.image_size)
    for n in (20, 200):
        _, board, _, images = dataset(seed=7, n_views=n, noise=0.3)
        cases[f"synthetic_{n}x70"] = (np.column_stack([board, np.zeros(len(board))]), images,
                                      SIZE)
    return cases


def bench_calibrate(rounds):
    """calibrate() against cv2.calibrateCamera on the same points, with OpenCV's default stop
    (30 iterations or a relative step of DBL_EPSILON) and a tight one (100, 1e-12): same rms
    checked first; then ``rounds`` rounds of interleaved runs (warm-up, medians), one ratio
    per round, reported as a range (the machine may be shared)."""
    import cv2
    import gpudist
    tight = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    out = {}
    for name, (obj, corners, size) in _calibration_cases().items():
        objs = ([o.astype(np.float32) for o in obj] if isinstance(obj, list) else
                [obj.astype(np.float32)] * len(corners))
        imgs = [c.astype(np.float32) for c in corners]
        ours = gpudist.calibrate(obj, corners, size)
        for crit in (None, tight):
            theirs = cv2.calibrateCamera(objs, imgs, size, None, None, criteria=crit) \
                if crit else cv2.calibrateCamera(objs, imgs, size, None, None)
            assert abs(ours.rms - theirs[0]) < 1e-5 * theirs[0], (ours.rms, theirs[0])
            assert np.allclose(ours.K, theirs[1], rtol=1e-4)
        work = {"gpudist.calibrate": lambda: gpudist.calibrate(obj, corners, size),
                "cv2.calibrateCamera (default stop)":
                    lambda: cv2.calibrateCamera(objs, imgs, size, None, None),
                "cv2.calibrateCamera (100, 1e-12)":
                    lambda: cv2.calibrateCamera(objs, imgs, size, None, None, criteria=tight)}
        reps = 7 if len(corners) < 100 else 3
        per_round = [medians(interleaved(work, repeats=reps, warmup=1)) for _ in range(rounds)]
        ratios = {k: [r["gpudist.calibrate"] / r[k] for r in per_round]
                  for k in work if k != "gpudist.calibrate"}
        med = {k: float(np.median([r[k] for r in per_round])) for k in work}
        report(f"calibrate {name} (rms {ours.rms:.6f} px, OpenCV {theirs[0]:.6f})", med,
               "cv2.calibrateCamera (default stop)")
        for k, v in ratios.items():
            print(f"  ratio to {k}: {min(v):.2f}-{max(v):.2f} over {rounds} rounds")
        out[f"calibrate_{name}"] = {"median_ms": med, "ratio_range": {
            k: [min(v), max(v)] for k, v in ratios.items()}, "rms": ours.rms,
            "rms_opencv": theirs[0]}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--rounds", type=int, default=5,
                    help="calibration: rounds of interleaved runs, each giving one ratio")
    ap.add_argument("--calib-only", action="store_true", help="skip the map and frame cases")
    args = ap.parse_args()

    import cv2
    import gpudist

    cv2.setNumThreads(args.threads)
    results = {"threads": args.threads, "cases": {}, "env": environment()}

    # -- the corner fit, then calibration ------------------------------------------------------
    if DATA.is_dir():
        from bench_corners import fit_timing
        print("\ncorner fit per image, host vs device (medians of interleaved runs)")
        results["cases"]["corner_fit"] = fit_timing(n_images=1, repeats=args.rounds)
    results["cases"].update(bench_calibrate(args.rounds))

    # -- the camera map and per-frame undistortion --------------------------------------------
    rng = np.random.default_rng(0)
    for sname, (w, h) in ({} if args.calib_only else SIZES).items():
        s = w / 640
        K = np.array([[531.9 * s, 0, 342.0 * s], [0, 531.9 * s, 233.1 * s], [0, 0, 1]])
        dist = np.array([-0.3116, 0.168, 0.00092, 0.00043, -0.0328])
        cam = gpudist.CameraModel(K, dist, (w, h))
        u = gpudist.Undistorter(cam, (w, h))
        results["env"] = environment(u.device_info)
        m1, m2 = cv2.initUndistortRectifyMap(K, dist, None, K, (w, h), cv2.CV_32FC1)
        assert np.nanmax(np.abs(u.map[..., 0] - m1)) < 1e-3

        def build():
            from gpudist.maps import camera
            camera.build(u.distortion_map)
            u.finish()

        med = medians(interleaved({
            "gpudist camera_map": build,
            "cv2.initUndistortRectifyMap": lambda: cv2.initUndistortRectifyMap(
                K, dist, None, K, (w, h), cv2.CV_32FC1)}, repeats=args.repeats))
        report(f"camera map build {sname} {w}x{h}", med, "cv2.initUndistortRectifyMap")
        results["cases"][f"map_{sname}"] = {"median_ms": med}

        frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        frame = cv2.GaussianBlur(frame, (0, 0), 2)
        out = np.empty_like(frame)
        assert np.abs(u(frame).astype(int) - cv2.remap(frame, m1, m2, cv2.INTER_LINEAR)).max() <= 1
        med = medians(interleaved({
            "gpudist Undistorter (u8 rgb, linear)": lambda: u(frame, out=out),
            "cv2.remap (float maps)": lambda: cv2.remap(frame, m1, m2, cv2.INTER_LINEAR)},
            repeats=args.repeats))
        report(f"undistort frame {sname} {w}x{h}", med, "cv2.remap (float maps)")
        results["cases"][f"frame_{sname}"] = {"median_ms": med}
    write_json("bench_calib", results)


if __name__ == "__main__":
    main()

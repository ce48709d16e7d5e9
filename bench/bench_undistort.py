"""Per-frame undistortion and map-build time: gpudist on its OpenCL device against cv2.remap
(same map, float32 and 16-bit fixed-point maps, linear, same thread count; uint16 and float32
frames and uint8 cubic beside the uint8 linear headline), the numpy reference,
and cv2.initUndistortRectifyMap for the map build (a radial and a camera model, from a new
model to its map on the host). The device is GPUDIST_DEVICE's (default: a GPU if any).

Usage: python bench/bench_undistort.py [--repeats N] [--threads T] [--sizes 1080p,4k]
"""
import argparse
import os

import numpy as np

from timing import environment, interleaved, medians, report, write_json

SIZES = {"1080p": (1920, 1080), "4k": (3840, 2160)}


def profiled(gpudist, model, size, frame, interp):
    """(workload, kernel_ms): a call on an Undistorter with a profiling queue, timed among the
    others, and the median duration of its resampling kernel alone (profiling events) over
    its calls after the first: what the whole call adds is the buffer wrapping and the read-back."""
    u = gpudist.Undistorter(model, size, interpolation=interp, profile=True)
    out = np.empty_like(frame)
    u(frame, out=out)
    u.events.clear()
    return (lambda: u(frame, out=out)), (
        lambda: float(np.median([ms for label, ms in u.log_profile() if label == "remap"])))


def map_build(cv2, gpudist, model, name, size, repeats):
    """Map build as a user meets it: a new model to its map on the host, everything included,
    against cv2.initUndistortRectifyMap (a camera model) for both families; returns the
    medians."""
    w, h = size
    f = 0.9 * w
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    dist = np.array([-0.2, 0.05, 0, 0, 0])
    camera = gpudist.CameraModel(K, dist, (w, h))
    cv_m1, cv_m2 = cv2.initUndistortRectifyMap(K, dist, None, K, (w, h), cv2.CV_32FC1)
    cam_map = gpudist.Undistorter(camera, (w, h)).map
    cam_err = float(np.nanmax(np.abs(cam_map - np.dstack([cv_m1, cv_m2]))))
    assert cam_err < 1e-3, cam_err

    def radial_resident():
        gpudist.Undistorter(model, (w, h)).finish()

    def radial_host():
        gpudist.Undistorter(model, (w, h)).map

    def camera_host():
        gpudist.Undistorter(camera, (w, h)).map

    def cv_map():
        cv2.initUndistortRectifyMap(K, dist, None, K, (w, h), cv2.CV_32FC1)

    tm = interleaved({"gpudist radial map, on the device": radial_resident,
                      "gpudist radial map, Undistorter(...).map": radial_host,
                      "gpudist camera map, Undistorter(...).map": camera_host,
                      "cv2.initUndistortRectifyMap": cv_map},
                     repeats=max(9, repeats // 2))
    medm = medians(tm)
    report(f"{name} map build (camera map vs OpenCV: max |diff| {cam_err:.2g} px)", medm,
           baseline="cv2.initUndistortRectifyMap")
    return medm


def other_frames(cv2, gpudist, ref, model, size, frame8, m, mapx, mapy, m16, m16f, repeats):
    """uint16 and float32 RGB frames (linear) and uint8 cubic against cv2.remap on the same map
    (float32 and 16-bit maps); returns {case: medians and ratios}."""
    w, h = size
    rows = slice(0, h, 17)
    cases = {"RGB uint16 linear": (frame8.astype(np.uint16) * 257, "linear", cv2.INTER_LINEAR),
             "RGB float32 linear": (frame8.astype(np.float32) / 255, "linear",
                                    cv2.INTER_LINEAR),
             "RGB uint8 cubic": (frame8, "cubic", cv2.INTER_CUBIC)}
    results = {}
    for kind, (frame, interp, cv_interp) in cases.items():
        u = gpudist.Undistorter(model, (w, h), interpolation=interp)
        out = np.empty_like(frame)
        u(frame, out=out)
        exact = ref.remap(frame, m[rows].astype(np.float64), interp, 0)
        if frame.dtype != np.float32:
            exact = ref.to_dtype(exact, frame.dtype)
        err = float(np.abs(out[rows].astype(np.float64) - exact).max())
        assert err <= (1e-4 if frame.dtype == np.float32 else 1), (kind, err)
        prof_call, prof_kernel = profiled(gpudist, model, size, frame, interp)
        t = interleaved({
            "gpudist": lambda: u(frame, out=out),
            "gpudist, profiling queue": prof_call,
            "cv2.remap float32 maps": lambda: cv2.remap(frame, mapx, mapy, cv_interp, dst=out,
                                                        borderMode=cv2.BORDER_CONSTANT),
            "cv2.remap 16-bit maps": lambda: cv2.remap(frame, m16, m16f, cv_interp, dst=out,
                                                       borderMode=cv2.BORDER_CONSTANT)},
            repeats=repeats)
        med = medians(t)
        report(f"{w}x{h} {kind}, per frame (max error vs float64: gpudist {err:.2g})", med,
               baseline="gpudist")
        kern = prof_kernel()
        print(f"  gpudist kernel alone {kern:.3f} ms (profiling events)")
        results[kind] = {"frame_ms": med, "kernel_ms": kern, "max_error": err,
                         "ratio_vs_cv2_float": med["gpudist"] / med["cv2.remap float32 maps"],
                         "ratio_vs_cv2_fixed": med["gpudist"] / med["cv2.remap 16-bit maps"]}
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=25)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--sizes", default="1080p,4k")
    args = ap.parse_args()

    import cv2
    import gpudist
    from gpudist import reference as ref

    cv2.setNumThreads(args.threads)
    results = {"env": None, "threads": {"opencv": args.threads, "pocl": os.environ.get(
        "POCL_MAX_PTHREAD_COUNT", "default (one per core)")}, "cases": {}}
    rng = np.random.default_rng(0)
    for name in args.sizes.split(","):
        w, h = SIZES[name]
        diag = np.hypot(w, h) / 2
        # a moderate wide-angle model: L(r) = 1 + k2 r^2 + k4 r^4, 12 % at the corner
        model = gpudist.RadialModel(((w - 1) / 2 + 3.25, (h - 1) / 2 - 2.5),
                                    [1.0, 0.0, 0.08 / diag**2, 0.0, 0.04 / diag**4])
        u = gpudist.Undistorter(model, (w, h))
        if results["env"] is None:
            results["env"] = environment(u.device_info)
            print(f"device {results['env']['device']}; threads {results['threads']}")
        frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        ys, xs = np.mgrid[0:h, 0:w]
        frame = ((frame.astype(np.uint16) + ((xs // 8 + ys // 8) % 2 * 255)[..., None]) // 2
                 ).astype(np.uint8)
        out = np.empty_like(frame)
        m = u.map
        mapx = np.where(np.isfinite(m[..., 0]), m[..., 0], -10).astype(np.float32)
        mapy = np.where(np.isfinite(m[..., 1]), m[..., 1], -10).astype(np.float32)
        m16, m16f = cv2.convertMaps(mapx, mapy, cv2.CV_16SC2)

        # correctness before any number is recorded
        u(frame, out=out)
        cv_out = cv2.remap(frame, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        rows = slice(0, h, 17)
        exact = ref.to_dtype(ref.remap(frame[:, :, :], m[rows].astype(np.float64), "linear", 0),
                             np.uint8)
        err_ours = int(np.abs(out[rows].astype(int) - exact).max())
        err_cv = int(np.abs(cv_out[rows].astype(int) - exact).max())
        assert err_ours <= 1, err_ours

        def ours():
            u(frame, out=out)

        def cv_float():
            cv2.remap(frame, mapx, mapy, cv2.INTER_LINEAR, dst=out,
                      borderMode=cv2.BORDER_CONSTANT)

        def cv_fixed():
            cv2.remap(frame, m16, m16f, cv2.INTER_LINEAR, dst=out,
                      borderMode=cv2.BORDER_CONSTANT)

        prof_call, prof_kernel = profiled(gpudist, model, (w, h), frame, "linear")
        t = interleaved({"gpudist": ours, "gpudist, profiling queue": prof_call,
                         "cv2.remap float32 maps": cv_float,
                         "cv2.remap 16-bit maps": cv_fixed}, repeats=args.repeats)
        med = medians(t)
        t_ref = interleaved({"numpy reference remap": lambda: ref.remap(frame, m, "linear", 0)},
                            repeats=1, warmup=0)
        med.update(medians(t_ref))
        report(f"{name} RGB uint8 linear, per frame (max error vs float64: gpudist {err_ours}, "
               f"cv2 {err_cv} grey levels)", med, baseline="gpudist")
        kern = prof_kernel()
        print(f"  gpudist kernel alone {kern:.3f} ms (profiling events)")
        other = other_frames(cv2, gpudist, ref, model, (w, h), frame, m, mapx, mapy, m16, m16f,
                             args.repeats)

        medm = map_build(cv2, gpudist, model, name, (w, h), args.repeats)
        cv_ms = medm["cv2.initUndistortRectifyMap"]
        results["cases"][name] = {
            "frame_ms": med, "kernel_ms": kern, "map_ms": medm,
            "ratio_vs_cv2_float": med["gpudist"] / med["cv2.remap float32 maps"],
            "ratio_vs_cv2_fixed": med["gpudist"] / med["cv2.remap 16-bit maps"],
            "ratio_map_vs_cv2": medm["gpudist radial map, on the device"] / cv_ms,
            "ratio_map_radial_host_vs_cv2": medm["gpudist radial map, Undistorter(...).map"]
            / cv_ms,
            "ratio_map_camera_host_vs_cv2": medm["gpudist camera map, Undistorter(...).map"]
            / cv_ms,
            "max_error_grey": {"gpudist": err_ours, "cv2": err_cv}, "other_frames": other}
        c = results["cases"][name]
        for kind, o in other.items():
            print(f"  ratios: {kind} {o['ratio_vs_cv2_float']:.2f}x cv2 float maps, "
                  f"{o['ratio_vs_cv2_fixed']:.2f}x cv2 16-bit maps")
        print(f"  ratios: frame {c['ratio_vs_cv2_float']:.2f}x cv2 float maps, "
              f"{c['ratio_vs_cv2_fixed']:.2f}x cv2 16-bit maps; map build to the host "
              f"{c['ratio_map_radial_host_vs_cv2']:.2f}x (radial), "
              f"{c['ratio_map_camera_host_vs_cv2']:.2f}x (camera) initUndistortRectifyMap")
    write_json("undistort", results)


if __name__ == "__main__":
    main()

"""Map build of each camera family against its peer: gpudist's device map (kernel run + queue
finish, the map left on the device) against cv2.initUndistortRectifyMap (5, 8, 14
coefficients, with R and P), cv2.fisheye.initUndistortRectifyMap and lensfunpy's
Modifier.apply_geometry_distortion; interleaved, warm-up, medians; maps checked equal first.

Usage: python bench/bench_maps.py [--repeats N] [--threads T] [--sizes 1080p,4k]
"""
import argparse
import os

import numpy as np

from timing import environment, interleaved, medians, report, write_json

SIZES = {"1080p": (1920, 1080), "4k": (3840, 2160)}
D14 = np.array([-0.3, 0.1, 0.001, -0.002, 0.01, 0.02, 0.01, 0.003, 0.001, -0.002, 0.0015,
                0.0005, 0.01, -0.02])


def _ours(u, builder):
    """The map build of Undistorter ``u`` again (its builder module), synchronised."""
    def run():
        builder.build(u.distortion_map)
        u.distortion_map.finish()
    return run


def _cases(size):
    """{family: (model, Undistorter kwargs, peer callable, peer map (h, w, 2))}."""
    import cv2
    import gpudist
    w, h = size
    f = 0.55 * w
    K = np.array([[f, 0, (w - 1) / 2 + 3], [0, f, (h - 1) / 2 - 2], [0, 0, 1.0]])
    R = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
    cases = {}
    for n in (5, 8, 14):
        d = D14[:n]
        cases[f"camera{n}"] = (gpudist.CameraModel(K, d, size), dict(R=R, P=K),
                               lambda d=d: cv2.initUndistortRectifyMap(K, d, R, K, size,
                                                                       cv2.CV_32FC1))
    D = np.array([0.05, -0.02, 0.01, -0.002])
    cases["fisheye"] = (gpudist.FisheyeModel(K, D, size), dict(R=R, P=K),
                        lambda: cv2.fisheye.initUndistortRectifyMap(K, D, R, K, size,
                                                                    cv2.CV_32FC1))
    try:
        import lensfunpy
        from gpudist.profiles import lensfun as lf
        db, entries = lf.database()
        lens = next(l for l in db.lenses if l.model == "Canon EF-S 18-55mm f/3.5-5.6 IS II")
        e = entries[lf._key(lens)]
        mod = lensfunpy.Modifier(lens, e.crop_factor, w, h)
        mod.initialize(24.0, 3.5, 1000.0, scale=1.0, flags=lensfunpy.ModifyFlags.DISTORTION)
        cases["lensfun_ptlens"] = (lf.lens_model(e, 24.0, size), {},
                                   lambda: (mod.apply_geometry_distortion(),))
    except ImportError:
        pass
    return cases


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--sizes", default="1080p,4k")
    args = ap.parse_args()
    import cv2
    import gpudist
    from gpudist.maps.builders import builder_for
    cv2.setNumThreads(args.threads)
    results = {"env": None, "threads": args.threads, "cases": {}}
    for name in args.sizes.split(","):
        size = SIZES[name]
        for family, (model, kw, peer) in _cases(size).items():
            u = gpudist.Undistorter(model, size, **kw)
            results["env"] = environment(u.device_info)
            theirs = peer()
            tm = np.dstack(theirs[:2]) if len(theirs) == 2 and theirs[0].ndim == 2 else theirs[0]
            ok = np.isfinite(u.map).all(axis=2)
            err = float(np.abs(u.map[ok] - tm[ok]).max())
            limit = 0.01 if family.startswith("lensfun") else 1e-3
            if not err < (0.6 if family.startswith("lensfun") else limit):
                raise SystemExit(f"{family} {name}: maps differ by {err} px")
            builder = builder_for(model)
            med = medians(interleaved({"gpudist": _ours(u, builder), "peer": peer},
                                      repeats=args.repeats))
            report(f"{family} map build, {name} ({size[0]}x{size[1]}); max |diff| {err:.2g} px",
                   med, baseline="peer")
            results["cases"][f"{family}_{name}"] = {**med, "ratio": med["gpudist"] / med["peer"],
                                                    "max_diff_px": err}
    write_json("bench_maps", results)


if __name__ == "__main__":
    main()

"""Benchmark of line-based estimation (gpudist.fit).

1. The energies over 10M points (1,000 lines of 10,000): LineSet.energy (the thread's
   LineMoments engine: OpenCL moments kernel + host finish) against vectorised float64 numpy evaluations of the same energy
   (gpudist.reference.line_energy, two-pass; and a one-pass shifted-sums variant), values
   checked equal to 1e-9 relative before timing.
2. The whole fit with centre optimisation on the real IPOL 130 line files (skipped when
   ../shared/data is absent); target under 1 s for about 5,000 points.
3. Against IPOL 2016/130's published models (gpudist.fit.ipol) on the lines its program
   found: fit_lines (division, centre free) and the published model in IPOL's measure
   (undistorted pixels, k0 = 1) and in source pixels (issue 9 item 7: ours lower in both).

Run: .venv/bin/python bench/bench_fit.py [--quick]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import timing  # noqa: E402

from gpudist import reference  # noqa: E402
from gpudist.evaluate import straightness  # noqa: E402
from gpudist.fit import LineSet, fit_lines, ipol, measure, read_lines  # noqa: E402
from gpudist.fit.moments import LineMoments, line_moments  # noqa: E402
from gpudist.models import RadialModel  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "lines_ipol130"
FILES = ipol.SIZES


def numpy_one_pass(points, offsets, model, kind):
    """Vectorised numpy, one pass of shifted sums per line (the kernel's algorithm)."""
    d = points - model.center
    lr = model.factor(np.hypot(d[:, 0], d[:, 1]))
    u = d * lr[:, None] if model.kind == "polynomial" else d / lr[:, None]
    starts = offsets[:-1]
    n = np.diff(offsets).astype(np.float64)
    u = u - np.repeat(u[starts], np.diff(offsets), axis=0)
    sx, sy = np.add.reduceat(u[:, 0], starts), np.add.reduceat(u[:, 1], starts)
    sxx = np.add.reduceat(u[:, 0] * u[:, 0], starts) / n - (sx / n) ** 2
    syy = np.add.reduceat(u[:, 1] * u[:, 1], starts) / n - (sy / n) ** 2
    sxy = np.add.reduceat(u[:, 0] * u[:, 1], starts) / n - sx * sy / n ** 2
    m, h = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
    lo = np.maximum(m - h, 0)
    if kind == "algebraic":
        return float(np.mean(lo * (m + h)))
    if kind == "distance":
        return float(np.mean(lo))
    return float(np.sum(n * lo) / n.sum())


def bench_energy(n_lines, n_per_line, repeats):
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, n_per_line)[:, None]
    true = RadialModel((1000.0, 750.0), [1, 0, 3e-7, 0, 1e-13])
    lines = []
    for _ in range(n_lines):
        p0, p1 = rng.uniform(0, 2000, 2), rng.uniform(0, 1500, 2)
        seg = true.undistort_points(np.stack([p0, p1]))
        pts = true.distort_points(seg[0] + t * (seg[1] - seg[0]))
        lines.append(pts + rng.normal(0, 0.5, pts.shape))
    t0 = time.perf_counter()
    ls = LineSet(lines)
    engine = line_moments()
    engine.upload(ls)
    pack_ms = (time.perf_counter() - t0) * 1e3
    model = RadialModel((1003.0, 748.0), [1, 0, 2.5e-7, 0, 1.2e-13])
    results = {}
    for kind in ("algebraic", "distance", "point"):
        ours = ls.energy(model, kind)
        ref2 = reference.line_energy(ls.points, ls.offsets, model, kind)
        ref1 = numpy_one_pass(ls.points, ls.offsets, model, kind)
        rel = abs(ours - ref2) / abs(ref2)
        if rel > 1e-9:
            raise SystemExit(f"energy {kind}: OpenCL {ours!r} vs numpy {ref2!r}: relative "
                             f"{rel:.3g} > 1e-9; not timing")
        results[kind] = {"opencl": ours, "numpy_two_pass": ref2, "numpy_one_pass": ref1,
                         "rel_err": rel}
    kind = "point"

    def ocl():
        ls.energy(model, kind)       # ends with a blocking read of the partials: synced

    workloads = {"opencl LineSet.energy": ocl,
                 "numpy two-pass (reference)": lambda: reference.line_energy(
                     ls.points, ls.offsets, model, kind),
                 "numpy one-pass shifted": lambda: numpy_one_pass(ls.points, ls.offsets,
                                                                  model, kind)}
    times = timing.interleaved(workloads, repeats=repeats, warmup=1)
    med = timing.medians(times)
    timing.report(f"energy ({kind}) over {ls.n_points:,} points in {n_lines} lines; "
                  f"device {engine.device_info.describe()}", med, baseline="opencl LineSet.energy")
    # kernel time alone, from profiling events
    prof = LineMoments(profile=True)
    for _ in range(3):
        prof.energy(ls, model, kind)
    kernel_ms = float(np.median([ms for _, ms in prof.log_profile()]))
    speedup = {name: med[name] / med["opencl LineSet.energy"] for name in med}
    print(f"  kernel alone (profiling events): {kernel_ms:.2f} ms; packing + upload "
          f"{pack_ms:.0f} ms (once)")
    for name, s in speedup.items():
        if name != "opencl LineSet.energy":
            print(f"  speed-up over {name}: {s:.1f}x (target >= 5x: "
                  f"{'met' if s >= 5 else 'NOT met'})")
    return {"points": ls.n_points, "lines": n_lines, "median_ms": med, "speedup": speedup,
            "kernel_ms": kernel_ms, "pack_ms": pack_ms, "values": results}


def bench_fit(repeats):
    if not DATA.is_dir():
        print(f"\nreal line files not found ({DATA}); fit benchmark skipped")
        return {}
    out = {}
    print("\nwhole fit with centre optimisation (fit_lines(list of arrays, ..., "
          "optimize_center=True)), median of", repeats)
    for name, size in FILES.items():
        lines = read_lines(DATA / name)
        res = None
        ts = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            res = fit_lines(lines, image_size=size, optimize_center=True)
            ts.append((time.perf_counter() - t0) * 1e3)
        ms = float(np.median(ts[1:]))
        n = sum(len(a) for a in lines)
        src = "n/a" if res.rms_source is None else f"{res.rms_source:.3f}"
        print(f"  {name:<22s} {n:5d} points  {ms:7.1f} ms  RMS {res.rms_before:6.3f} -> "
              f"{res.rms_after:6.3f} px (source-pixel RMS {src})  centre "
              f"({res.center[0]:.1f}, {res.center[1]:.1f})  "
              f"{'met' if ms < 1000 else 'NOT met'} (< 1 s)")
        out[name] = {"points": n, "median_ms": ms, "rms_before": res.rms_before,
                     "rms_after": res.rms_after, "rms_source": res.rms_source,
                     "center": res.center.tolist(), "coeffs": res.model.coeffs.tolist(),
                     "timings": res.timings}
        # center_search="local" from the image centre (no 5x5 grid of algebraic solves),
        # interleaved with the grid search: same centre expected when the start is near
        tg, tl, loc = [], [], None
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            fit_lines(lines, image_size=size, optimize_center=True)
            tg.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            loc = fit_lines(lines, image_size=size, optimize_center=True, center_search="local")
            tl.append((time.perf_counter() - t0) * 1e3)
        mg, ml = float(np.median(tg[1:])), float(np.median(tl[1:]))
        print(f"  {'':<22s} center_search='local': {ml:7.1f} ms vs grid {mg:7.1f} ms "
              f"({mg / ml:.1f}x); centre ({loc.center[0]:.1f}, {loc.center[1]:.1f}), "
              f"|diff| {np.hypot(*(loc.center - res.center)):.2f} px, RMS {loc.rms_after:.3f} px")
        out[name]["local"] = {"median_ms": ml, "grid_median_ms": mg,
                              "center": loc.center.tolist(), "rms_after": loc.rms_after}
    return out


def bench_published(repeats):
    """Section 3: both measures, ours and the published model's, and fit_lines' time."""
    if not DATA.is_dir():
        return {}
    out = {}
    print(f"\nagainst IPOL 130's published models (division, centre free; median of "
          f"{repeats}): RMS px in IPOL's measure / in source pixels")
    for name in FILES:
        lines = read_lines(DATA / name)
        kind = "division" if name in ipol.PUBLISHED else "polynomial"
        ts = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            res = fit_lines(lines, image_size=FILES[name], optimize_center=True, kind=kind)
            ts.append((time.perf_counter() - t0) * 1e3)
        row = {"kind": kind, "median_ms": float(np.median(ts[1:])),
               "ours": [straightness(res.model, lines), measure.straightness(res.model, lines)]}
        text = f"ours {row['ours'][0]:.4f} / {row['ours'][1]:.4f}"
        if name in ipol.PUBLISHED:
            pub = ipol.published_model(name)
            row["published"] = [straightness(pub, lines), measure.straightness(pub, lines)]
            won = all(a < b for a, b in zip(row["ours"], row["published"]))
            text += (f"   published {row['published'][0]:.4f} / {row['published'][1]:.4f}   "
                     f"{'both lower' if won else 'NOT lower in both'}")
        else:
            text += "   (no published model for this file)"
        print(f"  {name:<22s} {kind:<10s} {row['median_ms']:7.1f} ms   {text}")
        out[name] = row
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1M points, fewer repeats")
    args = ap.parse_args()
    n_lines, n_per, reps = (100, 10000, 3) if args.quick else (1000, 10000, 7)
    energy = bench_energy(n_lines, n_per, reps)
    fit = bench_fit(3 if args.quick else 5)
    published = bench_published(3 if args.quick else 5)
    timing.write_json("bench_fit", {"environment": timing.environment(), "energy": energy,
                                    "fit": fit, "published": published})


if __name__ == "__main__":
    main()

"""Benchmark of the automatic fit (``gpudist.fit_image``) against the truth (issue 9).

Prints one table with the time per image:

(a) the three IPOL 2016/130 photos (../shared/data/lines_ipol130: building, polynomial;
    rubiks and chicago, division; ``optimize_center=True``), judged on IPOL's own edge points
    (``*_lines.txt``, never seen by the fit): RMS point-to-own-line distance with no
    correction, with fit_image's model, with ``fit_lines`` on those points (a floor), and the
    IPOL program's figures on the same photos as reference columns;
(b) the rendered suite (:func:`gpudist.lines.suite.suite`, known lenses): L(r) error, centre
    error, corner displacement, verdict; distractor cases also show how far the distractor
    moved the model (corner displacement against the fit of the same scene without it); the
    "floor" columns fit oracle lines (:func:`fit_floor`: gathering right, is the refit?);
(c) line-less images (noise, circles, a bird close-up) with their verdicts;
(d) photo sets of calibrated cameras (Zhang's five photos and his published camera; OpenCV's
    left chessboard samples and two OpenCV calibrations of them, 5 and 8 coefficients;
    Bouguet's 20 photos and cv2.calibrateCamera on their corners):
    fit_image on all the photos of a set, the largest difference of the corrections where
    calibration data lie and at the frame's edge (:func:`gpudist.evaluate.camera_agreement`);
then the issue's targets and whether each is met. Works with today's API and tomorrow's: the
verdict is ``res.determined`` or ``res.fit.determined`` when they exist (n/a otherwise); a
``ValueError`` from fit_image (too few lines) counts as a refusal.

Run: .venv/bin/python bench/bench_autofit.py [--quick] [--suite bench|tests] [--only TEXT]
     [--size WxH] [--no-photos] [--no-lineless] [--no-cameras] [--out NAME]
     [--compare OLD.json]
(the whole bench: about 1.5 to 2.5 minutes on the shared 2-core machine; figures other than
the times are deterministic.)
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np


sys.path.insert(0, str(Path(__file__).resolve().parent))
import timing  # noqa: E402

import gpudist  # noqa: E402
from gpudist.evaluate import (camera_agreement, center_error,  # noqa: E402
                              corner_displacement_error, frame_radius, ipol_lines_in_image,
                              lr_error, shape_error, straightness, unit_zoom)
from gpudist.imageio import read_image  # noqa: E402
from gpudist.lines.suite import (TARGET_CENTER, TARGET_LR, TARGET_MOVE, Case,  # noqa: E402
                                 lineless_images, suite)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
# photo, point file, kind, the IPOL program's RMS (px) and time (s) on this machine (issue 9)
PHOTOS = (("building", "building_lines_a.txt", "polynomial", 1.39, 7.5),
          ("rubiks", "rubiks_lines.txt", "division", 2.63, 4.3),
          ("chicago", "chicago_lines.txt", "division", 14.8, 15.0))
TARGET_PHOTO = {"building": 1.39, "rubiks": 2.63, "chicago": 5.0}
TARGET_SECONDS = 1.5
#: Zhang 1998's published camera (data/README.md): K and k1, k2 of his five photos
ZHANG_K = [[832.5, 0.204494, 303.959], [0, 832.53, 206.585], [0, 0, 1]]
ZHANG_DIST = [-0.228601, 0.190353, 0, 0]


def verdict(res):
    """True/False from the result's ``determined`` (ImageFit's own, else its FitResult's);
    None when neither says."""
    value = getattr(res, "determined", None)
    if value is None:
        value = getattr(getattr(res, "fit", None), "determined", None)
    return None if value is None else bool(value)


def run_fit(image, kind):
    """(result or None, seconds, refusal message or None)."""
    t0 = time.perf_counter()
    try:
        res = gpudist.fit_image(image, kind=kind, optimize_center=True)
    except ValueError as exc:
        return None, time.perf_counter() - t0, str(exc).split(";")[0]
    if getattr(res, "model", None) is None:           # an answer without a model: a refusal
        return None, time.perf_counter() - t0, "no model"
    return res, time.perf_counter() - t0, None


def verdict_text(res, refusal):
    if res is None:
        return "refused"
    v = verdict(res)
    return "n/a" if v is None else ("determined" if v else "undetermined")


def bench_photos(repeats):
    """Rows for (a); the 1072x712 building photo is timed ``repeats`` times (median)."""
    rows = []
    for name, points, kind, ipol_rms, ipol_s in PHOTOS:
        png, txt = DATA / "lines_ipol130" / f"{name}.png", DATA / "lines_ipol130" / points
        if not (png.is_file() and txt.is_file()):
            print(f"  ({name}: {png} or {txt} absent, skipped)")
            continue
        img = read_image(png)
        lines = ipol_lines_in_image(gpudist.read_lines(txt), img.shape[0])
        times, cpu, res, refusal = [], [], None, None
        for _ in range(repeats if name == "building" else 1):
            c0 = time.process_time()
            res, seconds, refusal = run_fit(img, kind)
            times.append(seconds)
            cpu.append(time.process_time() - c0)
        h, w = img.shape[:2]
        floor = gpudist.fit_lines(lines, image_size=(w, h), kind=kind, optimize_center=True)
        rows.append({
            "name": name, "kind": kind, "size": [w, h], "points": points,
            "rms_none": straightness(None, lines),
            "rms_fit": None if res is None else straightness(res.model, lines),
            "rms_fit_lines": straightness(floor.model, lines),
            "ipol_rms": ipol_rms, "ipol_s": ipol_s, "seconds": statistics.median(times),
            "times_s": times, "cpu_s": statistics.median(cpu),
            "stages_ms": dict(getattr(res, "timings", None) or {}),
            "verdict": verdict_text(res, refusal), "refusal": refusal,
            "model": None if res is None else res.model.to_dict()})
    return rows


def _calibrations():
    """[(name, photo paths, [(label, CameraModel)], corner rows)]: photo sets whose camera a
    calibration knows, with lines of the target's corners (points the fit never sees, (N, 2)
    arrays)."""
    sets = (_zhang_set(), _opencv_left_set(), _bouguet_set())
    return [s for s in sets if s is not None]


def _zhang_set():
    """Zhang's five photos, his published camera, his corner files grouped by the rows and
    columns of his model plane."""
    paths = sorted((DATA / "zhang1998").glob("CalibIm*.png"))
    if not paths:
        return None
    model = np.loadtxt(DATA / "zhang1998" / "Model.txt").reshape(-1, 2)
    rows = []
    for i in range(1, len(paths) + 1):
        seen = np.loadtxt(DATA / "zhang1998" / f"data{i}.txt").reshape(-1, 2)
        for axis in (0, 1):
            keys = np.round(model[:, axis], 4)
            rows += [seen[keys == k] for k in np.unique(keys)]
    camera = gpudist.CameraModel(ZHANG_K, ZHANG_DIST, image_size=(640, 480))
    return "zhang1998 CalibIm1-5", paths, [("Zhang 1998, published", camera)], rows


def _opencv_left_set():
    """OpenCV's left chessboard samples, its two calibrations of them (5 and 8 coefficients,
    ../shared/data/lens_profiles/opencv), the corners by OpenCV's detector (9 x 6,
    sub-pixel)."""
    import cv2
    from gpudist.profiles.opencv import read_opencv
    paths = sorted((DATA / "chessboard_opencv").glob("left*.jpg"))
    profiles = DATA / "lens_profiles" / "opencv"
    cams = [(label, read_opencv(profiles / f)) for label, f in (
        ("OpenCV, 5 coefficients", "left_camera.yml"),
        ("OpenCV, rational (8)", "left_camera_rational.xml")) if (profiles / f).is_file()]
    if not (paths and cams):
        return None
    stop = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    rows = []
    for p in paths:
        grey = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        found, c = cv2.findChessboardCorners(grey, (9, 6))
        if found:
            c = cv2.cornerSubPix(grey, c, (5, 5), (-1, -1), stop).reshape(6, 9, 2)
            c = c.astype(np.float64)
            rows += [c[i] for i in range(6)] + [c[:, j] for j in range(9)]
    return "chessboard_opencv left01-14", paths, cams, rows


def _bouguet_set():
    """Bouguet's 20 photos (13 x 12 inner corners), cv2.calibrateCamera (5 coefficients) on
    the corners gpudist's detector finds, the rows and columns of those corners."""
    import cv2
    from gpudist.calib import board_points, detect_boards
    paths = sorted((DATA / "calib_bouguet").glob("Image*.tif"))
    if not paths:
        return None
    pattern = (13, 12)
    det = detect_boards(paths, pattern)
    obj = [board_points(pattern, 1.0)[ids].astype(np.float32) for ids in det.ids]
    _, K, dist, _, _ = cv2.calibrateCamera(
        obj, [np.asarray(c, np.float32) for c in det.corners], det.image_size, None, None)
    camera = gpudist.CameraModel.from_opencv(K, dist.ravel(), image_size=det.image_size)
    rows = []
    for c, ids in zip(det.corners, det.ids):
        c, ids = np.asarray(c, np.float64), np.asarray(ids)
        for along in (ids % pattern[0], ids // pattern[0]):
            rows += [c[along == k] for k in np.unique(along) if np.sum(along == k) >= 5]
    return "calib_bouguet Image1-20", paths, [("cv2.calibrateCamera (5)", camera)], rows


def _rows_rms(correct, rows):
    """RMS distance of the corrected points of each row to its own fitted line, pixels."""
    return straightness(None, [correct(p) for p in rows])


def bench_cameras():
    """Rows for (d): fit_image on all the photos of a set at once, against each calibration
    of their camera (:func:`gpudist.evaluate.camera_agreement`)."""
    rows = []
    for name, paths, cams, corners in _calibrations():
        photos = [read_image(p) for p in paths]
        t0 = time.perf_counter()
        res = gpudist.fit_image(photos)
        seconds = time.perf_counter() - t0
        size = photos[0].shape[1::-1]
        plain = {"rows_none": _rows_rms(lambda p: p, corners),
                 "rows_fit": _rows_rms(unit_zoom(res.model).undistort_points, corners)}
        for label, cam in cams:
            agree = camera_agreement(res.model, cam, size)
            pp = cam.principal_point
            reach = float(np.max(np.hypot(*(np.concatenate(corners) - pp).T))
                          / frame_radius(pp, size))
            rows.append({"name": name, "calibration": label, "photos": len(photos),
                         "lines": len(res.lines.lines), "verdict": verdict_text(res, None),
                         "corner_shift": res.fit.corner_shift,
                         "corner_shift_std": res.fit.corner_shift_std, "seconds": seconds,
                         "corner_rows": len(corners), "data_reach": reach,
                         **plain, "rows_calibration": _rows_rms(cam.undistort_points, corners),
                         **agree})
    return rows


def print_cameras(rows):
    if not rows:
        return
    print("(d) calibrated cameras: fit_image on all the photos of a set, against a calibration "
          "of their camera (px; both at magnification 1 at their centres): inside = largest "
          "difference of the corrections within 0.7 of the centre-to-corner radius, edge = of "
          "the sources of the corrected frame's edge; the calibration's and the fit's own "
          "move of the frame's edge; then the straightness of the target's corner rows, which "
          "the fit never saw and the calibration was made from")
    for r in rows:
        print(f"  {r['name']:<28s} {r['calibration']:<24s} inside {r['inside']:6.2f}  edge "
              f"{r['boundary']:6.2f}  calibration {r['camera_shift']:6.1f}  fit "
              f"{r['corner_shift']:6.1f} +- {r['corner_shift_std']:.1f}  {r['verdict']:<12s} "
              f"{r['lines']:4d} lines {r['photos']:2d} photos {r['seconds']:5.2f} s")
        print(f"  {'':<28s} {'':<24s} target corners on {r['corner_rows']} rows and columns, "
              f"RMS px to their lines: none {r['rows_none']:.3f}, fit {r['rows_fit']:.3f}, "
              f"calibration {r['rows_calibration']:.3f}")
        print(f"  {'':<28s} {'':<24s} the corners reach {r['data_reach']:.2f} of the "
              "centre-to-corner radius: beyond, the calibration is extrapolated (its edge "
              "and its move)")


def select(cases, quick=False, only=None, size=None):
    """The cases to run: every 4th (``quick``), those whose name holds ``only`` (with the base
    case of a distractor case, to measure how far it moved), rendered at ``size``."""
    if quick:
        cases = cases[::4]
    if only:
        keep = [c for c in cases if only in c.name]
        cases = [c for c in cases if c in keep or any(k.base == c for k in keep)]
    if size is not None:
        cases = [Case(**{**c.__dict__, "size": size}) for c in cases]
    return cases


def fit_floor(image, case, clean=0.25):
    """(lr_error, centre error) of ``fit_lines`` (centre free) on oracle lines: those gathered
    under the TRUE model that it makes straight to ``clean`` px RMS (a line mixing the two
    edges of a thin stripe is left out). What the refit gives when the gathering is right;
    (None, None) when too few lines remain or the detection fails."""
    true = case.model
    try:
        found = gpudist.detect_lines(image, model=true).lines
        lines = [a for a in found if straightness(true, [a]) < clean]
        fit = gpudist.fit_lines(lines, image_size=case.size, kind=case.kind,
                                optimize_center=True)
    except ValueError:
        return None, None
    return lr_error(fit.model, true, case.size), center_error(fit.model, true)


def bench_suite(cases, floor=True):
    """Rows for (b): every case rendered, fitted and compared with its lens; with ``floor``
    also the fit of oracle lines (:func:`fit_floor`)."""
    rows, fits = [], {}
    for case in cases:
        img, true = case.render(), case.model
        res, seconds, refusal = run_fit(img, case.kind)
        fits[case] = res
        floor_lr, floor_c = fit_floor(img, case) if floor else (None, None)
        row = {"name": case.name, "scene": case.scene, "kind": case.kind,
               "strength": case.strength, "offset": list(case.offset),
               "size": list(case.size), "seconds": seconds,
               "verdict": verdict_text(res, refusal), "refusal": refusal,
               "lr": None, "shape": None, "center": None, "corner": None, "moved": None,
               "floor_lr": floor_lr, "floor_center": floor_c}
        if res is not None:
            row.update(lr=lr_error(res.model, true, case.size),
                       center=center_error(res.model, true),
                       shape=shape_error(res.model, true, case.size),
                       corner=corner_displacement_error(res.model, true, case.size),
                       model=res.model.to_dict())
        base = fits.get(case.base)
        if case.base != case and res is not None and base is not None:
            row["moved"] = corner_displacement_error(res.model, base.model, case.size)
        rows.append(row)
    return rows


def bench_lineless():
    rows = []
    for name, img in lineless_images(DATA / "video" / "cockatoo.mp4").items():
        res, seconds, refusal = run_fit(img, "polynomial")
        rows.append({"name": name, "seconds": seconds, "verdict": verdict_text(res, refusal),
                     "refusal": refusal})
    return rows


def _f(value, fmt):
    return "-" if value is None else format(value, fmt)


# the table's columns after the image name: (key, header, width, number format)
COLUMNS = (("rms_none", "none", 6, ".2f"), ("rms_fit", "fit", 6, ".2f"),
           ("ipol_rms", "IPOL", 6, ".2f"), ("rms_fit_lines", "floor", 6, ".2f"),
           ("lr", "L err", 7, ".4f"), ("shape", "shape", 7, ".4f"), ("center", "c err", 6, ".1f"),
           ("corner", "corner", 7, ".2f"), ("moved", "moved", 6, ".2f"),
           ("floor_lr", "fl L", 7, ".4f"), ("floor_center", "fl c", 5, ".1f"),
           ("verdict", "verdict", -13, "s"), ("seconds", "time s", 6, ".2f"),
           ("ipol_s", "IPOL s", 6, ".1f"))


def _line(label, row):
    """One table line: ``label`` then the COLUMNS of ``row`` (blank where absent or None)."""
    cells = []
    for key, head, width, fmt in COLUMNS:
        value = row.get(key) if row is not None else head
        text = "" if value is None else (value if row is None else format(value, fmt))
        cells.append(text.ljust(-width) if width < 0 else text.rjust(width))
    return f"  {label:<48s} " + " ".join(cells)


def print_table(photos, cases, lineless):
    print("\n" + _line("image", None))
    sections = (
        ("(a) IPOL photos: RMS px on IPOL's points (none / fit_image / IPOL program / fit_lines "
         "on the points)", photos),
        ("(b) rendered scenes: L(r) error over the frame and shape error (relative), centre "
         "error px, corner displacement px, moved by the distractor px; fl L, fl c: L error and "
         "centre error of fit_lines on oracle lines (gathered under the true model, straight "
         "under it to 0.25 px)", cases),
        ("(c) line-less images", lineless))
    for title, rows in sections:
        if rows:
            print(title)
        for r in rows:
            label = r["name"] if "size" not in r or rows is not photos else (
                f"{r['name']} {r['kind'][:3]} {r['size'][0]}x{r['size'][1]}")
            print(_line(label, r))
    for r in photos:
        stages = ", ".join(f"{k} {v:.0f}" for k, v in r.get("stages_ms", {}).items())
        print(f"  {r['name']} fit_image: wall {r['seconds']:.2f} s (median of "
              f"{len(r['times_s'])}), CPU {r['cpu_s']:.2f} s; last run's stages ms: {stages}")


def targets(photos, cases, lineless):
    """[(target, measured, met)] of issue 9's targets."""
    out = []
    for r in photos:
        goal = TARGET_PHOTO[r["name"]]
        ok = r["rms_fit"] is not None and r["rms_fit"] <= goal
        out.append((f"{r['name']}: RMS <= {goal} px", _f(r["rms_fit"], ".2f") + " px", ok))
        if r["name"] == "building":
            out.append((f"building 1072x712 fit < {TARGET_SECONDS} s",
                        f"{r['seconds']:.2f} s (median of {len(r['times_s'])})",
                        r["seconds"] < TARGET_SECONDS))
    good = [r for r in cases if r["lr"] is not None and r["lr"] < TARGET_LR
            and r["center"] < TARGET_CENTER]
    if cases:
        out.append((f"rendered: L(r) < {TARGET_LR:.0%} and centre < {TARGET_CENTER:g} px",
                    f"{len(good)} of {len(cases)} cases", len(good) == len(cases)))
    moved = [r["moved"] for r in cases if r["moved"] is not None]
    n_pairs = sum(1 for r in cases if "+" in r["scene"])
    if n_pairs:
        out.append((f"distractor moves the model < {TARGET_MOVE} px",
                    f"max {max(moved):.2f} px over {len(moved)} of {n_pairs}" if moved else
                    f"no fit of {n_pairs}", len(moved) == n_pairs and max(moved) < TARGET_MOVE))
    never = [r for r in lineless if r["verdict"] in ("undetermined", "refused")]
    if lineless:
        out.append(("line-less images never determined",
                    f"{len(never)} of {len(lineless)} refused or undetermined",
                    len(never) == len(lineless)))
    return out


def _v(row, key):
    value = row.get(key)
    return value if isinstance(value, str) else _f(value, ".4g")


def compare(path, photos, cases, lineless):
    """Print each row's figures against those of an earlier run (its JSON at ``path``)."""
    import json
    before = json.loads(Path(path).read_text())
    print(f"\nagainst {path} (before -> now)")
    keys = (("photos", photos, ("rms_fit", "verdict", "seconds")),
            ("rendered", cases, ("lr", "center", "corner", "moved", "verdict")),
            ("lineless", lineless, ("verdict",)))
    for section, rows, fields in keys:
        old = {r["name"]: r for r in before.get(section, [])}
        for r in rows:
            if r["name"] not in old:
                continue
            cells = [f"{k} {_v(old[r['name']], k)} -> {_v(r, k)}" for k in fields]
            print(f"  {r['name']:<48s} " + ", ".join(cells))


def _size(text):
    w, _, h = text.partition("x")
    if not (w.isdigit() and h.isdigit()):
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 1072x712, got {text!r}")
    return int(w), int(h)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every 4th rendered case, one timing")
    ap.add_argument("--suite", default="bench", help="rendered suite (bench or tests)")
    ap.add_argument("--only", help="rendered cases whose name holds this text")
    ap.add_argument("--size", type=_size, help="render the cases at WxH instead")
    ap.add_argument("--no-photos", action="store_true", help="skip the IPOL photos")
    ap.add_argument("--no-lineless", action="store_true", help="skip the line-less images")
    ap.add_argument("--no-cameras", action="store_true",
                    help="skip the photo sets of calibrated cameras")
    ap.add_argument("--no-floor", action="store_true",
                    help="skip fit_lines on oracle lines (the floor columns)")
    ap.add_argument("--out", default="autofit", help="bench/results/OUT.json (default autofit)")
    ap.add_argument("--compare", help="an earlier run's JSON: print before -> now per row")
    args = ap.parse_args()
    t0 = time.perf_counter()
    warm = suite("tests")[1].render()
    run_fit(warm, "division")                 # warm-up: device programs built
    photos = [] if args.no_photos else bench_photos(1 if args.quick else 3)
    cases = bench_suite(select(suite(args.suite), args.quick, args.only, args.size),
                        floor=not args.no_floor)
    lineless = [] if args.no_lineless else bench_lineless()
    cameras = [] if args.no_cameras else bench_cameras()
    print_table(photos, cases, lineless)
    print_cameras(cameras)
    goals = targets(photos, cases, lineless)
    print("\ntargets (issue 9)")
    for goal, measured, met in goals:
        print(f"  {goal:<52s} {measured:<34s} {'met' if met else 'NOT met'}")
    print(f"\n(times: one run per image on a shared machine, fit_image defaults, "
          f"optimize_center=True; whole bench {time.perf_counter() - t0:.0f} s)")
    if args.compare:
        compare(args.compare, photos, cases, lineless)
    timing.write_json(args.out, {
        "environment": timing.environment(), "photos": photos, "rendered": cases,
        "lineless": lineless, "cameras": cameras,
        "targets": [{"target": g, "measured": m, "met": bool(ok)} for g, m, ok in goals]})


if __name__ == "__main__":
    main()

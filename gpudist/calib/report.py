"""What a user looks at after a calibration (``gpudist calibrate ... --report DIR``): per-view
rms, the residual vectors over the image, the coverage of the frame by corners, the
projection uncertainty across the image from the parameter covariance, the detected corners
drawn on each view; pictures (PNG, drawn with OpenCV: the `calib` extra) and JSON.

The projection uncertainty at pixel p: the direction that projects to p is held fixed in the
camera frame and projected through the calibrated intrinsics and distortion; its standard
deviation is sqrt(trace(J C J^T)) pixels, J = d pixel / d (fx, fy, cx, cy, skew, k1 .. k3),
C their covariance (the global block of sigma^2 (J^T J)^-1).
"""
import json
from pathlib import Path

import numpy as np

from .._atomic import write_text
from ..imageio import read_image, write_image
from ..models.brown_conrady import distort_normalized
from .refine import distortion_derivatives

#: residual arrows are drawn this many times longer than they are, at most
ARROW_SCALE = 200.0


def _cv2():
    from .targets import _cv2 as load
    return load()


def projection_uncertainty(result, step=8):
    """(h', w') standard deviations (pixels) of the projection on a grid of pixels every
    ``step`` (module docstring), and the grid's (xs, ys)."""
    cam = result.camera
    w, h = cam.image_size
    xs, ys = np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float)
    px = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    xy = cam.to_normalized(cam.undistort_points(px))
    xyd = distort_normalized(xy, cam.dist)
    J = np.zeros((len(px), 2, 10))
    J[:, 0, 0], J[:, 1, 1] = xyd[:, 0], xyd[:, 1]
    J[:, 0, 2] = J[:, 1, 3] = 1.0
    J[:, 0, 4] = xyd[:, 1]
    dd = distortion_derivatives(xy).transpose(2, 1, 0)              # (n, 2, 5)
    J[:, :, 5:] = np.array([[cam.fx, cam.skew], [0.0, cam.fy]]) @ dd
    var = np.einsum("nki,ij,nkj->n", J, result.covariance_named, J)
    sd = np.sqrt(np.maximum(var, 0.0)).reshape(len(ys), len(xs))
    return np.where(np.isfinite(sd), sd, np.nan), xs, ys


def _canvas(size):
    return np.full((size[1], size[0], 3), 255, np.uint8)


def _legend(cv2, img, lines):
    for k, text in enumerate(lines):
        cv2.putText(img, text, (8, 20 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return img


def _colours(n):
    """n distinct BGR colours (hues around the circle)."""
    cv2 = _cv2()
    hsv = np.stack([np.linspace(0, 179, n, endpoint=False), np.full(n, 220), np.full(n, 200)],
                   axis=1).astype(np.uint8)[None]
    return [tuple(int(c) for c in bgr) for bgr in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0]]


def residual_picture(result):
    """The residual vectors (projected minus observed) at each observed corner, magnified."""
    cv2 = _cv2()
    img = _canvas(result.image_size)
    largest = max(float(np.abs(r).max()) for r in result.residuals)
    scale = min(ARROW_SCALE, 40.0 / max(largest, 1e-12))
    for pts, res, col in zip(result.image_points, result.residuals,
                             _colours(len(result.names))):
        for p, r in zip(pts, res):
            a = tuple(int(v) for v in np.rint(p))
            b = tuple(int(v) for v in np.rint(p + scale * r))
            cv2.arrowedLine(img, a, b, col, 1, cv2.LINE_AA, tipLength=0.25)
    return _legend(cv2, img, [f"residuals x{scale:.0f} (projected - observed), one colour "
                              f"per view", f"rms {result.rms:.3f} px, largest "
                              f"{largest:.3f} px"])


def coverage_picture(result):
    """Every observed corner over the frame, and each view's board outline (convex hull)."""
    cv2 = _cv2()
    img = _canvas(result.image_size)
    for pts, col in zip(result.image_points, _colours(len(result.names))):
        hull = cv2.convexHull(np.rint(pts).astype(np.int32))
        cv2.polylines(img, [hull], True, col, 1, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, tuple(int(v) for v in np.rint(p)), 2, col, -1, cv2.LINE_AA)
    covered = coverage_fraction(result)
    return _legend(cv2, img, [f"{sum(len(p) for p in result.image_points)} corners in "
                              f"{len(result.names)} views",
                              f"{100 * covered:.0f}% of the frame within the boards"])


def coverage_fraction(result, step=4):
    """Fraction of the frame inside at least one view's board outline."""
    cv2 = _cv2()
    w, h = result.image_size
    mask = np.zeros((h, w), np.uint8)
    for pts in result.image_points:
        cv2.fillConvexPoly(mask, cv2.convexHull(np.rint(pts).astype(np.int32)), 1)
    return float(mask[::step, ::step].mean())


def uncertainty_picture(result, sd, xs, ys):
    """Heatmap of the projection uncertainty (pixels), colour scale in the legend."""
    cv2 = _cv2()
    w, h = result.image_size
    top = float(np.nanmax(sd))
    low = max(float(np.nanmin(sd)), 1e-6 * top, 1e-300)
    # log colour scale: the centre (tenths of a pixel) and the corners (pixels) both show
    norm = np.nan_to_num(np.log(np.maximum(sd, low) / low) / max(np.log(top / low), 1e-300),
                         nan=1.0)
    small = np.clip(np.rint(255 * norm), 0, 255).astype(np.uint8)
    img = cv2.applyColorMap(cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR),
                            cv2.COLORMAP_VIRIDIS)
    for pts in result.image_points:
        for p in pts:
            cv2.circle(img, tuple(int(v) for v in np.rint(p)), 1, (255, 255, 255), -1)
    bar = cv2.applyColorMap(np.tile(np.linspace(0, 255, 200).astype(np.uint8), (12, 1)),
                            cv2.COLORMAP_VIRIDIS)
    img[h - 24:h - 12, 8:208] = bar
    lines = [f"projection uncertainty (1 sigma), {low:.3f} .. {top:.3f} px, log scale "
             f"(bar, bottom left)",
             f"image corner: {corner_uncertainty(sd):.3f} px, centre: "
             f"{sd[len(ys) // 2, len(xs) // 2]:.3f} px; white: corners"]
    for k, text in enumerate(lines):
        cv2.putText(img, text, (8, 20 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return img


def corner_uncertainty(sd):
    """Largest uncertainty of the four image corners of the grid, pixels."""
    return float(np.nanmax([sd[0, 0], sd[0, -1], sd[-1, 0], sd[-1, -1]]))


def corners_on_view(gray, points, residuals, name):
    """A view with its detected corners (green) and the projection of the board (red)."""
    cv2 = _cv2()
    img = cv2.cvtColor(np.ascontiguousarray(gray), cv2.COLOR_GRAY2BGR) if gray.ndim == 2 \
        else np.ascontiguousarray(gray[..., :3]).copy()
    for p, r in zip(points, residuals):
        c = tuple(int(v) for v in np.rint(p * 4))
        cv2.circle(img, c, 12, (0, 200, 0), 1, cv2.LINE_AA, shift=2)
        q = tuple(int(v) for v in np.rint((p + r) * 4))
        cv2.drawMarker(img, (q[0] >> 2, q[1] >> 2), (0, 0, 255), cv2.MARKER_CROSS, 5, 1)
    return _legend(cv2, img, [f"{Path(name).name}: green detected corners, red reprojected"])


def summary(result, sd):
    """The numbers of the report as a JSON-ready dict."""
    c = result.camera
    return {"rms_px": result.rms, "views": len(result.names), "points": result.n_points,
            "image_size": list(c.image_size), "K": c.K.tolist(), "dist": c.dist.tolist(),
            "std": {k: float(v) for k, v in result.std.items()},
            "per_view": [{"name": n, "rms_px": float(r), "points": int(len(p)),
                          "largest_residual_px": float(np.hypot(*e.T).max())}
                         for n, r, p, e in zip(result.names, result.per_view_rms,
                                               result.image_points, result.residuals)],
            "coverage_fraction": coverage_fraction(result),
            "projection_uncertainty_px": {"image_corner_max": corner_uncertainty(sd),
                                          "max": float(np.nanmax(sd)),
                                          "median": float(np.nanmedian(sd))},
            "rejected_views": dict(result.rejected),
            "partial_views": dict(result.partial),
            "dropped_corners": {n: {str(i): why for i, why in d.items()}
                                for n, d in result.dropped.items()}}


#: the files of every report, in :func:`write_report`'s order (report.json last)
REPORT_FILES = ("residuals.png", "coverage.png", "uncertainty.png", "report.json")


def report_files(names):
    """The file names a report holds for views ``names`` (image paths or names): the
    fixed ones, then corners_<stem>.png per view."""
    return list(REPORT_FILES) + [f"corners_{Path(n).stem}.png" for n in names]


def write_report(result, out_dir, images=None, overwrite=False):
    """Write the report into ``out_dir`` (created when missing): report.json, residuals.png,
    coverage.png, uncertainty.png and, for each view whose image is given,
    corners_<name>.png.

    Parameters
    ----------
    result : CalibrationResult (from :func:`gpudist.calibrate` or calibrate_images)
    out_dir : folder
    images : sequence of image paths or arrays, one per view of ``result.names`` (optional)
    overwrite : bool
        Replace report files already in ``out_dir``; otherwise FileExistsError before
        anything is written.

    Returns
    -------
    list of the written paths.
    """
    out = Path(out_dir)
    targets = report_files(result.names[:len(images or ())])
    views = targets[len(REPORT_FILES):]
    there = [t for t in targets if (out / t).exists()]
    if there and not overwrite:
        raise FileExistsError(f"{out}: expected no report there (or overwrite), got existing "
                              f"{', '.join(there[:3])}{' ...' if len(there) > 3 else ''}")
    out.mkdir(parents=True, exist_ok=True)
    sd, xs, ys = projection_uncertainty(result)
    pictures = (residual_picture(result), coverage_picture(result),
                uncertainty_picture(result, sd, xs, ys))
    # overwrite passed on: a file that appears meanwhile is not replaced either
    written = [write_image(out / name, pic, overwrite=overwrite)
               for name, pic in zip(REPORT_FILES, pictures)]
    for k, (img, name) in enumerate(zip(images or (), views)):
        gray = read_image(img, grey=True) if isinstance(img, (str, Path)) else img
        written.append(write_image(out / name,
                                   corners_on_view(gray, result.image_points[k],
                                                   result.residuals[k], result.names[k]),
                                   overwrite=overwrite))
    path = out / REPORT_FILES[-1]
    write_text(path, json.dumps(summary(result, sd), indent=2) + "\n", overwrite=overwrite)
    return [Path(p) for p in written] + [path]

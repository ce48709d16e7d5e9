"""Refusals of degenerate or inconsistent calibration input and of absurd solutions:
``calibrate`` raises a ValueError naming the problem instead of returning a confident
camera (points outside the stated frame, too few distinct views, non-finite or absurd
intrinsics)."""
import numpy as np

from .._checks import points_in_frame

#: fewest distinct views Zhang's closed form needs
MIN_DISTINCT_VIEWS = 3


def _same_view(a, b, tol):
    return a.shape == b.shape and float(np.max(np.abs(a - b))) <= tol


def check_views(image_points, image_size, names, min_views=MIN_DISTINCT_VIEWS):
    """Every view's points inside the (w, h) frame; at least ``min_views`` distinct views
    (a view repeated adds no constraint). Two views are the same when they have as many points
    and no point moved by more than 1e-6 of the frame; only views whose mean points are that
    close are compared point by point."""
    w, h = image_size
    try:
        points_in_frame(image_points, image_size, "image_points")
    except ValueError:                                      # name the view
        for name, pts in zip(names, image_points):
            points_in_frame(pts, image_size, f"image_points: {name}")
    tol = 1e-6 * max(w, h)
    counts = np.array([len(p) for p in image_points])
    means = np.add.reduceat(np.concatenate(image_points), np.r_[0, np.cumsum(counts)[:-1]]) / \
        counts[:, None]
    close = np.abs(means[:, None, :] - means[None, :, :]).max(axis=2) <= tol    # (V, V)
    close &= np.tri(len(counts), k=-1, dtype=bool)                  # earlier views only
    distinct = np.ones(len(counts), dtype=bool)
    for i, j in zip(*np.nonzero(close)):                            # rare: near-repeats
        if distinct[j] and _same_view(image_points[i], image_points[j], tol):
            distinct[i] = False
    if distinct.sum() < min_views:
        raise ValueError(f"image_points: expected at least {min_views} distinct views, got "
                         f"{int(distinct.sum())} among {len(names)} (views repeated: they add no "
                         "constraint)")


def check_solution(K, rms, image_size):
    """Refuse non-finite or absurd intrinsics: focal lengths outside (0, 1000 max(w, h)],
    a principal point farther than a frame from the frame, an rms error larger than the
    frame."""
    w, h = image_size
    side = max(w, h)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (np.all(np.isfinite(K)) and np.isfinite(rms)):
        raise ValueError(f"calibration: expected a finite solution, got K {K.tolist()}, rms "
                         f"{rms} (degenerate views?)")
    if not (0 < fx <= 1e3 * side and 0 < fy <= 1e3 * side):
        raise ValueError(f"calibration: expected focal lengths in (0, {1e3 * side:.3g}] px "
                         f"for a {w}x{h} frame, got fx {fx:.4g}, fy {fy:.4g} (degenerate "
                         "views, or points in another unit?)")
    if not (-w <= cx <= 2 * w and -h <= cy <= 2 * h):
        raise ValueError(f"calibration: expected a principal point near the {w}x{h} frame, "
                         f"got ({cx:.4g}, {cy:.4g})")
    if rms > side:
        raise ValueError(f"calibration: expected an rms reprojection error below the frame "
                         f"size ({side} px), got {rms:.4g} px (the points do not fit a camera)")

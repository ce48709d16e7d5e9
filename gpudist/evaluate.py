"""Truth metrics for a radial model: how far its correction is from a known model's, and how
straight it makes points it did not see. Host maths only (numpy), for tests and benchmarks.

Every comparison first removes the one freedom a straightness fit cannot see, a uniform zoom
of the corrected image: a model is normalised so its magnification at its centre is 1
(:func:`unit_zoom`). Then its correction is F(x) = c + L(r) (x - c) (polynomial) or
c + (x - c) / L(r) (division) with L(0) = 1.
"""
import numpy as np

from ._checks import as_size
from .models.radial import RadialModel

#: relative errors are taken against at least this fraction of r_max (see :func:`lr_error`)
RADIUS_FLOOR = 0.05


def frame_radius(center, size):
    """Distance from ``center`` (x, y) to the farthest corner of a (w, h) frame (pixel edges,
    -0.5 .. w - 0.5), pixels."""
    w, h = as_size(size)
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    return float(np.max(np.hypot(*(corners - np.asarray(center, dtype=np.float64)).T)))


def unit_zoom(model):
    """``model`` with magnification 1 at its centre: every k_j divided by k_0 (for both kinds,
    the centre's magnification is L(0) = k_0 or 1 / k_0, and a uniform zoom scales every k_j
    alike: polynomial k_j -> s k_j, division k_j -> k_j / s)."""
    k0 = float(model.coeffs[0])
    if not k0 > 0:
        raise ValueError(f"model: expected k_0 > 0 (a positive magnification at the centre), "
                         f"got k_0 = {k0}")
    return RadialModel(model.center, model.coeffs / k0, kind=model.kind,
                       image_size=model.image_size)


def frame_points(size, samples=65):
    """(N, 2) points covering a (w, h) frame: a grid of ``samples`` points along the longer
    side (proportionally fewer along the shorter), edges and corners included."""
    w, h = as_size(size)
    n = max(2, int(samples))
    nx, ny = (n, max(2, round(n * h / w))) if w >= h else (max(2, round(n * w / h)), n)
    xs, ys = np.meshgrid(np.linspace(-0.5, w - 0.5, nx), np.linspace(-0.5, h - 0.5, ny))
    return np.column_stack([xs.ravel(), ys.ravel()])


def correction_difference(fitted, true, size, samples=65):
    """At the frame points (:func:`frame_points`): the difference of the two zoom-normalised
    corrections F_fit(x) - F_true(x) (N, 2), and the true corrected radius |F_true(x) - c_true|
    (N,), pixels of the corrected image (magnification 1 at the centre). The difference is
    inf everywhere when the fitted correction is not one-to-one over the frame (g = r L(r), or
    r / L(r), not increasing up to the farthest corner: a fold or a pole)."""
    pts = frame_points(size, samples)
    ft = unit_zoom(true).undistort_points(pts)
    fit = unit_zoom(fitted)
    if not fit.is_invertible(frame_radius(fit.center, size)):
        return np.full(pts.shape, np.inf), np.hypot(*(ft - true.center).T)
    ff = fit.undistort_points(pts)
    return ff - ft, np.hypot(*(ft - true.center).T)


def corner_displacement_error(fitted, true, size, samples=65):
    """Largest distance over the frame between the two models' corrected positions of one
    pixel, zoom-normalised (:func:`unit_zoom`), in pixels of the corrected image (about the
    input's near the centre; the corners are where it peaks). inf where the fitted model is
    not one-to-one over the frame (:func:`correction_difference`)."""
    diff, _ = correction_difference(fitted, true, size, samples)
    d = np.hypot(*diff.T)
    return float(np.max(d)) if np.all(np.isfinite(d)) else float("inf")


def lr_error(fitted, true, size, samples=65):
    """Largest relative error of the fitted correction over the frame:

        max_x |F_fit(x) - F_true(x)| / max(|F_true(x) - c_true|, RADIUS_FLOOR r_max)

    over the frame points x (:func:`frame_points`, corners included), both models normalised
    to magnification 1 at their centres (:func:`unit_zoom`), r_max the distance from the true
    centre to the farthest frame corner. With equal centres it is max |L_fit(r) / L_true(r) - 1|
    over the frame's radii (division: max |L_true / L_fit - 1|), so "L(r) within 1 %" is
    ``lr_error < 0.01``; a centre error enters as the displacement it causes. The floor only
    matters within 5 % of r_max of the true centre, where the ratio is 0/0 (a pure shift of
    the centre would otherwise give a large ratio on a tiny displacement).
    inf where the fitted model is not one-to-one over the frame (:func:`correction_difference`).
    """
    diff, radius = correction_difference(fitted, true, size, samples)
    floor = RADIUS_FLOOR * frame_radius(true.center, size)
    rel = np.hypot(*diff.T) / np.maximum(radius, floor)
    return float(np.max(rel)) if np.all(np.isfinite(rel)) else float("inf")


def camera_agreement(fitted, camera, size, reach=0.7, samples=65):
    """How far a fitted radial model is from a calibrated camera's distortion (e.g. a
    published calibration, :class:`gpudist.CameraModel`), both at magnification 1 at their
    centres (``fitted`` at unit zoom; the camera's undistorted pixels through its own K):

    - ``"inside"``: the largest distance between the two corrections of a frame point
      (:func:`frame_points`) within ``reach`` times the centre-to-corner radius of the camera's
      principal point, where a calibration's data usually lie;
    - ``"boundary"``: the largest distance, over the frame's edge, between the two sources of
      a point of the corrected frame (where its content comes from: the sense of the fit's
      corner shift for a barrel correction);
    - ``"camera_shift"``: the camera's own largest move of the frame's edge in that sense.

    Pixels; inf where the fitted model is not one-to-one over the frame; NaN where the camera's
    own inverse does not converge inside, or it has no source at the edge (a camera that folds
    within the frame)."""
    pts = frame_points(size, samples)
    w, h = as_size(size)
    edge = pts[(pts[:, 0] <= -0.5) | (pts[:, 0] >= w - 0.5) | (pts[:, 1] <= -0.5)
               | (pts[:, 1] >= h - 0.5)]
    cam_src = camera.distort_points(edge)
    shift = float(np.max(np.hypot(*(cam_src - edge).T)))
    fit = unit_zoom(fitted)
    if not fit.is_invertible(frame_radius(fit.center, size)):
        return {"inside": np.inf, "boundary": np.inf, "camera_shift": shift}
    pp = np.asarray(camera.principal_point, dtype=np.float64)
    near = np.hypot(*(pts - pp).T) <= reach * frame_radius(pp, size)
    inside = np.hypot(*(fit.undistort_points(pts[near]) - camera.undistort_points(pts[near])).T)
    boundary = np.hypot(*(fit.distort_points(edge) - cam_src).T)
    return {"inside": float(np.max(inside)), "boundary": float(np.max(boundary)),
            "camera_shift": shift}


def shape_error(fitted, true, size, samples=256):
    """The shape of the correction alone, each model about its own centre:
    max over r in [0, r_max] of |g_fit(r) / g_true(r) - 1|, g(r) the undistorted radius of
    the zoom-normalised model (r L(r), or r / L(r)), r_max the distance from the true centre
    to the farthest frame corner. Blind to the centre (see :func:`lr_error` for both)."""
    r = np.linspace(0.0, frame_radius(true.center, size), int(samples))[1:]
    with np.errstate(all="ignore"):
        ratio = unit_zoom(fitted).undistorted_radius(r) / unit_zoom(true).undistorted_radius(r)
    err = np.abs(ratio - 1.0)
    return float(np.max(err)) if np.all(np.isfinite(err)) else float("inf")


def center_error(fitted, true):
    """Distance between the two models' centres, pixels."""
    return float(np.hypot(*(np.asarray(fitted.center) - np.asarray(true.center))))


def _line_variances(model, lines):
    """Per line: point count and smallest eigenvalue of the covariance (1/N) of its points
    corrected by ``model`` at unit zoom (None: uncorrected)."""
    m = None if model is None else unit_zoom(model)
    counts, lam = [], []
    for pts in lines:
        p = np.asarray(pts, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise ValueError(f"lines: expected (N, 2) point arrays with N >= 3, got shape "
                             f"{p.shape}")
        u = p if m is None else m.undistort_points(p)
        d = u - u.mean(axis=0)
        cov = d.T @ d / len(d)
        lam.append(np.linalg.eigvalsh(cov)[0])       # mean squared distance to the TLS line
        counts.append(len(d))
    return np.asarray(counts, dtype=np.float64), np.maximum(np.asarray(lam), 0.0)


def straightness(model, lines, measure="rms"):
    """How straight ``model`` makes ``lines`` (a list of (N_i, 2) distorted points, e.g.
    :func:`gpudist.read_lines` of IPOL's edge points, or a LineSet), pixels.

    The points are corrected by ``model`` at unit zoom (:func:`unit_zoom`; None: left as they
    are), each line is fitted by total least squares, and

    - ``measure="rms"``: sqrt(sum_l N_l lambda_l / sum_l N_l), the RMS distance of all points
      to their own line (every point weighs the same; the issue's table);
    - ``measure="lines"``: sqrt((1 / L) sum_l lambda_l), every line weighs the same (the seed's
      and IPOL's distance energy D = average over lines of the mean squared distance),

    lambda_l the mean squared distance of line l's points to its fit. Unchanged by a uniform
    zoom of ``model``; no model can get a curved line's points below their noise.
    """
    if measure not in ("rms", "lines"):
        raise ValueError(f"measure: expected 'rms' or 'lines', got {measure!r}")
    lines = getattr(lines, "lines", lines)          # a LineSet holds its point arrays
    if len(lines) == 0:
        raise ValueError("lines: expected at least one line, got none")
    counts, lam = _line_variances(model, lines)
    if measure == "rms":
        return float(np.sqrt(np.sum(counts * lam) / np.sum(counts)))
    return float(np.sqrt(np.mean(lam)))


def ipol_lines_in_image(lines, height):
    """IPOL 2016/130's point files (``*_lines.txt`` of ../shared/data/lines_ipol130) in this
    project's pixel convention: their y axis points up from the bottom row, y_image =
    height - 1 - y_file (checked on building, rubiks and chicago: flipped so, their points lie
    a median 0.25 px from our sub-pixel edges, against 0.5-0.9 px for height - 0.5 or
    height; unflipped, they lie on no edge at all). A judge that skips the flip compares a
    model with the mirror image of its centre."""
    return [np.column_stack([p[:, 0], height - 1.0 - p[:, 1]]) for p in lines]

"""Straightness and displacement figures that a uniform zoom cannot change: host maths, no
OpenCL.

Every figure is taken with the model normalised to unit magnification at its centre (the
coefficients divided by k_0, :func:`unit_model`), so that shrinking or enlarging the
undistorted image (the zoom factor) leaves it as it is:

- straightness in *source pixels*: the distance of each corrected point to its line's total
  least-squares fit, divided by the local magnification F(r) of the correction (L, or 1 / L for
  the division kind) -- about the distance in the distorted photo, where the edge noise lives;
- straightness in *undistorted pixels*: the same distances undivided (the IPOL articles'
  measure, k_0 = 1);
- the *corner shift*: how far the correction moves the frame's corners, pixels of the photo
  (:func:`corner_shift`).
"""
import numpy as np

from ..models.radial import RadialModel

#: points per side of the frame where the corner shift is sought
BOUNDARY_SAMPLES = 33


def unit_model(model):
    """``model`` with L divided by k_0: magnification 1 at the centre, same shape."""
    k = np.asarray(model.coeffs, dtype=np.float64)
    return RadialModel(model.center, k / k[0], kind=model.kind, image_size=model.image_size)


def magnification(model, points):
    """Local (tangential) magnification F(r) = g(r) / r of the correction at distorted
    ``points`` (N, 2): L(r) for the polynomial kind, 1 / L(r) for the division kind."""
    return model.magnification(np.hypot(*(np.asarray(points, dtype=np.float64) - model.center).T))


def line_distances(model, lines, source=True):
    """Signed distances of each line's corrected points to the line's TLS fit.

    Parameters
    ----------
    model : RadialModel or None
        None: the points as they are (no correction).
    lines : sequence of (N_i, 2) distorted pixel points
    source : bool
        Divide by the local magnification (source pixels); else undistorted pixels (k_0 = 1).

    Returns
    -------
    list of (N_i,) float64 arrays, pixels.
    """
    unit = None if model is None else unit_model(model)
    out = []
    for pts in lines:
        p = np.asarray(pts, dtype=np.float64)
        u = p if unit is None else unit.undistort_points(p)
        q = u - u.mean(axis=0)
        evals, evecs = np.linalg.eigh(q.T @ q)
        d = q @ evecs[:, 0]
        if source and unit is not None:
            d = d / magnification(unit, p)
        out.append(d)
    return out


def rms(distances):
    """RMS of a list of distance arrays pooled (every point weighs the same), pixels."""
    if not len(distances):
        return float("nan")
    d = np.concatenate([np.asarray(x, dtype=np.float64) for x in distances])
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


def straightness(model, lines, source=True):
    """RMS point-to-own-line distance of ``lines`` corrected by ``model`` (see
    :func:`line_distances`), pixels."""
    return rms(line_distances(model, lines, source))


def frame_boundary_points(size, samples=BOUNDARY_SAMPLES):
    """(4 (samples - 1), 2) points along the outer edge of a (w, h) frame's pixel squares."""
    w, h = size
    t = np.linspace(0.0, 1.0, samples)[:-1]
    x0, x1, y0, y1 = -0.5, w - 0.5, -0.5, h - 0.5
    top = np.column_stack([x0 + t * (x1 - x0), np.full_like(t, y0)])
    right = np.column_stack([np.full_like(t, x1), y0 + t * (y1 - y0)])
    bottom = np.column_stack([x1 - t * (x1 - x0), np.full_like(t, y1)])
    left = np.column_stack([np.full_like(t, x0), y1 - t * (y1 - y0)])
    return np.concatenate([top, right, bottom, left])


def partners(model, points):
    """The point inside the frame that each frame point x corresponds to under ``model``
    normalised to unit magnification at its centre: where the correction expands (barrel),
    the source of x in the photo (x of the undistorted image shows it); where it contracts
    (pincushion), the undistorted position of x. Either lies nearer the centre than x, and
    both tend to x where the correction tends to none, so the choice is continuous."""
    unit = unit_model(model)
    pts = np.asarray(points, dtype=np.float64)
    fwd = unit.undistort_points(pts)
    out = fwd.copy()
    grows = np.hypot(*(fwd - unit.center).T) > np.hypot(*(pts - unit.center).T)
    if grows.any():
        out[grows] = unit.distort_points(pts[grows])
    return out


def corner_shift(model, size):
    """How far the correction moves the frame's corners, pixels of the photo: the largest
    distance between a point of the frame's edge and its partner (:func:`partners`) -- where
    the photo's content at the output's corner comes from, or where the photo's corner goes;
    inf where the model gives none."""
    pts = frame_boundary_points(size)
    shift = np.hypot(*(partners(model, pts) - pts).T)
    return float(np.max(shift)) if np.all(np.isfinite(shift)) else float("inf")

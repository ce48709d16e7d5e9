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
    arrays = [np.asarray(pts, dtype=np.float64).reshape(-1, 2) for pts in lines]
    sizes = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    out = [np.zeros(0) for _ in arrays]
    full = np.nonzero(sizes > 0)[0]
    if full.size == 0:
        return out
    # every line at once: one correction of all the points, per-line sums by reduceat
    p = np.concatenate([arrays[i] for i in full])
    n = sizes[full]
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])
    if model is None:
        u, f = p, None
    else:
        unit = unit_model(model)
        f = magnification(unit, p)
        u = unit.center + f[:, None] * (p - unit.center)
    q = u - np.repeat(np.add.reduceat(u, starts, axis=0) / n[:, None], n, axis=0)
    sxx, sxy, syy = (np.add.reduceat(a, starts) for a in (q[:, 0] * q[:, 0],
                                                          q[:, 0] * q[:, 1], q[:, 1] * q[:, 1]))
    # the normal of each line's total-least-squares fit: the scatter's smaller axis
    normal = np.linalg.eigh(np.stack([sxx, sxy, sxy, syy], axis=1).reshape(-1, 2, 2))[1][:, :, 0]
    d = np.einsum("ij,ij->i", q, np.repeat(normal, n, axis=0))
    if source and f is not None:
        d = d / f
    for i, part in zip(full, np.split(d, np.cumsum(n)[:-1])):
        out[i] = part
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


def corner_shift_gradient(model, size, n_coeffs=None):
    """:func:`corner_shift` and its gradient: (shift, d shift / d k_j for j < ``n_coeffs``
    (default: the model's; coefficients of :func:`unit_model`, k_0 held at 1: entry 0 is 0),
    d shift / d centre (2,)), pixels.

    The shift of a frame point at radius R is R - g^-1(R) where the correction expands (g(R)
    > R: its partner is its source, g(rho) = R) and R - g(R) elsewhere, g(r) = r F(r) the
    unit model's undistorted radius; at the farthest-moving point (the max's argument) the
    implicit function theorem gives d rho = -dg(rho) / g'(rho), and R moves with the centre
    by -(x - c) / R. NaN gradients where the shift is inf."""
    unit = unit_model(model)
    pts = frame_boundary_points(size)
    shift = np.hypot(*(partners(model, pts) - pts).T)
    nk = unit.coeffs.size if n_coeffs is None else int(n_coeffs)
    if not np.all(np.isfinite(shift)):
        return float("inf"), np.full(nk, np.nan), np.full(2, np.nan)
    i = int(np.argmax(shift))
    rel = pts[i] - unit.center
    big_r = float(np.hypot(*rel))
    g_r = float(unit.undistorted_radius(big_r))
    # r where g and its derivatives are taken: the source rho (expanding), else R itself
    r = big_r - shift[i] if g_r > big_r else big_r
    f, df = (float(v) for v in unit.correction(r))
    dg = f + r * df                           # g' = (r F)'
    powers = r ** np.arange(nk) * r           # d(r L) / dk_j = r^(j + 1); r / L: -F^2 that
    dg_dk = powers if unit.kind == "polynomial" else -powers * f * f
    dr_dc = -rel / big_r if big_r > 0 else np.zeros(2)
    if g_r > big_r:                           # shift = R - rho, g(rho) = R
        grad_k, grad_c = dg_dk / dg, dr_dc * (1.0 - 1.0 / dg)
    else:                                     # shift = R - g(R)
        grad_k, grad_c = -dg_dk, dr_dc * (1.0 - dg)
    grad_k[0] = 0.0
    return float(shift[i]), grad_k, grad_c

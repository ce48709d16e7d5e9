"""Sub-pixel chessboard corners: a fit of an X-junction model to the grey levels around each
corner, over a window scaled to the board's squares and kept symmetric about the estimate,
iterated to convergence; corners whose fit is poor are flagged. Host maths only.

Model (per corner, pixel p, q = p - c):
    I(p) = m + g . q + A erf(n1 . q / s) erf(n2 . q / s),  n_k = (cos a_k, sin a_k),
the two edges through the corner c blurred by s (a blurred X-junction; exact for orthogonal
edges and a Gaussian blur). Any point-symmetric junction seen through a point-symmetric blur
is fitted without bias because the window weights w(|p - c|) are symmetric about c at
convergence. Parameters (cx, cy, a1, a2, s, A, m, gx, gy) by damped Gauss-Newton, vectorised
over corners; weights w = (1 - r^2 / rho^2)^2 recomputed at each iterate (a fixed point).
The per-pixel sums of each iterate (normal equations, costs) come from a ``sums`` object:
HostSums here (numpy, float64; the twin of kernels/corners.cl), or the device's
(gpudist.calib.corner_sums); the loop, the 9x9 solves and the verdicts stay here.
"""
from dataclasses import dataclass

import numpy as np
from scipy.special import erf

_SQRT_PI = np.sqrt(np.pi)
#: window radius as a fraction of the distance to the nearest neighbouring corner
RADIUS_FRACTION = 0.42
#: window radius limits, pixels
RADIUS_MIN, RADIUS_MAX = 2.5, 8.0
#: a fit is poor when its weighted residual rms exceeds this fraction of its contrast |A|
MAX_RELATIVE_RMS = 0.35
#: once settled, the window is recentred on the estimate when they are this far apart, px
RECENTRE = 2e-3


@dataclass(frozen=True)
class CornerFit:
    """Refined corners.

    Attributes
    ----------
    points : (N, 2) refined pixels (the initial estimate where the fit was rejected)
    ok : (N,) bool, the fit converged and is good
    rms : (N,) weighted residual rms of the fit divided by its contrast
    blur : (N,) fitted edge blur s, pixels
    radius : (N,) window radius used, pixels
    reason : (N,) str, "" when ok, else why the corner was rejected
    iterations : int
    """

    points: np.ndarray
    ok: np.ndarray
    rms: np.ndarray
    blur: np.ndarray
    radius: np.ndarray
    reason: np.ndarray
    iterations: int


def grid_directions(corners, pattern):
    """Per corner of a row-major (cols, rows) grid: unit directions along its row and along
    its column (central differences, one-sided at the borders) and the distance to its
    nearest grid neighbour, pixels: ((N, 2), (N, 2), (N,))."""
    cols, rows = pattern
    g = np.asarray(corners, dtype=np.float64).reshape(rows, cols, 2)
    along = np.gradient(g, axis=1)
    down = np.gradient(g, axis=0)
    steps = [np.linalg.norm(np.diff(g, axis=1), axis=-1), np.linalg.norm(np.diff(g, axis=0),
                                                                          axis=-1)]
    near = np.full((rows, cols), np.inf)
    near[:, 1:] = np.minimum(near[:, 1:], steps[0])
    near[:, :-1] = np.minimum(near[:, :-1], steps[0])
    near[1:, :] = np.minimum(near[1:, :], steps[1])
    near[:-1, :] = np.minimum(near[:-1, :], steps[1])
    along = along / np.linalg.norm(along, axis=-1, keepdims=True)
    down = down / np.linalg.norm(down, axis=-1, keepdims=True)
    return along.reshape(-1, 2), down.reshape(-1, 2), near.reshape(-1)


def _model(theta, q, jacobian=True):
    """Model grey levels and their Jacobian at offsets q (N, P, 2) from the centre:
    ((N, P), (N, P, 9)), parameters (cx, cy, a1, a2, s, A, m, gx, gy); the values alone
    without ``jacobian``."""
    a1, a2, s, A = theta[:, 2:3], theta[:, 3:4], theta[:, 4:5], theta[:, 5:6]
    gx, gy = theta[:, 7:8], theta[:, 8:9]
    c1, s1, c2, s2 = np.cos(a1), np.sin(a1), np.cos(a2), np.sin(a2)
    qx, qy = q[..., 0], q[..., 1]
    ua = (c1 * qx + s1 * qy) / s
    ub = (c2 * qx + s2 * qy) / s
    e1, e2 = erf(ua), erf(ub)
    value = theta[:, 6:7] + gx * qx + gy * qy + A * e1 * e2
    if not jacobian:
        return value
    d1 = 2.0 / _SQRT_PI * np.exp(-ua * ua)
    d2 = 2.0 / _SQRT_PI * np.exp(-ub * ub)
    J = np.empty(q.shape[:2] + (9,))
    J[..., 0] = -gx - A * (d1 * c1 * e2 + e1 * d2 * c2) / s
    J[..., 1] = -gy - A * (d1 * s1 * e2 + e1 * d2 * s2) / s
    J[..., 2] = A * d1 * e2 * (-s1 * qx + c1 * qy) / s
    J[..., 3] = A * e1 * d2 * (-s2 * qx + c2 * qy) / s
    J[..., 4] = -A * (d1 * ua * e2 + e1 * d2 * ub) / s
    J[..., 5] = e1 * e2
    J[..., 6] = 1.0
    J[..., 7] = qx
    J[..., 8] = qy
    return value, J


def box_half(radius):
    """Half-size of the pixel box about the rounded window centre b that holds every window of
    radius <= ``radius``: |o - b| <= 1/2 per axis, so ceil(radius + 1/2)."""
    return int(np.ceil(np.max(radius) + 0.5))


def window_inside(centre, radius, shape):
    """(N,) bool: every pixel of the window (|p - centre| < radius) lies inside an (h, w)
    image; the nearest pixel outside each side is tested."""
    h, w = shape
    cx, cy = np.asarray(centre, dtype=np.float64).T
    dx0, dy0 = np.abs(cx - np.rint(cx)), np.abs(cy - np.rint(cy))
    r2 = np.asarray(radius, dtype=np.float64) ** 2
    sides = [(np.maximum(cx + 1.0, 0.0), dy0), (np.maximum(w - cx, 0.0), dy0),
             (np.maximum(cy + 1.0, 0.0), dx0), (np.maximum(h - cy, 0.0), dx0)]
    leaves = np.zeros(cx.shape, dtype=bool)
    for d, off in sides:
        leaves |= d * d + off * off < r2
    return ~leaves


class HostSums:
    """The per-corner sums of the fit in float64 numpy, the twin of kernels/corners.cl (and
    the host path): over the window of radius rho about o, weights w = (1 - |p - o|^2 /
    rho^2)^2 inside the image, r = I(p) - model(p).

    Parameters
    ----------
    image : (h, w) real grey image
    """

    def __init__(self, image):
        self.image = np.asarray(image, dtype=np.float64)

    def _window(self, centre, radius):
        """(N, P) grey levels, (N, P, 2) pixel positions, (N, P) weights."""
        h, w = self.image.shape
        half = box_half(radius)
        o = np.arange(-half, half + 1, dtype=np.float64)
        oy, ox = np.meshgrid(o, o, indexing="ij")
        pos = np.rint(centre)[:, None, :] + np.stack([ox.ravel(), oy.ravel()], axis=-1)[None]
        inside = (pos[..., 0] >= 0) & (pos[..., 0] < w) & (pos[..., 1] >= 0) & \
            (pos[..., 1] < h)
        xi = np.clip(pos[..., 0], 0, w - 1).astype(np.intp)
        yi = np.clip(pos[..., 1], 0, h - 1).astype(np.intp)
        r2 = np.sum((pos - centre[:, None, :]) ** 2, axis=-1) / (radius[:, None] ** 2)
        return self.image[yi, xi], pos, np.where(inside & (r2 < 1.0), (1.0 - r2) ** 2, 0.0)

    def normal(self, theta, centre, radius):
        """Per corner: H = sum w J^T J (N, 9, 9), g = sum w J r (N, 9), cost = sum w r^2 (N,)
        for parameters ``theta`` (N, 9) over windows about ``centre`` (N, 2) of ``radius``
        (N,)."""
        vals, pos, w = self._window(centre, radius)
        model, J = _model(theta, pos - theta[:, None, :2])
        r = vals - model
        Jw = J * w[..., None]
        return Jw.transpose(0, 2, 1) @ J, np.einsum("npi,np->ni", Jw, r), np.sum(w * r * r,
                                                                                 axis=1)

    def cost(self, theta, centre, radius):
        """Per corner: cost = sum w r^2 and sum w, ((N,), (N,)), as for :meth:`normal`."""
        vals, pos, w = self._window(centre, radius)
        model = _model(theta, pos - theta[:, None, :2], jacobian=False)
        return np.sum(w * (vals - model) ** 2, axis=1), np.sum(w, axis=1)


def _linear_start(sums, theta, radius):
    """Weighted least squares of the linear parameters (A, m, gx, gy) for the current
    nonlinear ones (the model is linear in them, J[5:9] its basis), from zero: fills
    theta[:, 5:9]."""
    theta[:, 5:9] = 0.0
    H, g, _ = sums.normal(theta, theta[:, :2], radius)
    theta[:, 5:9] = np.linalg.solve(H[:, 5:9, 5:9] + 1e-9 * np.eye(4), g[:, 5:9, None])[..., 0]


def _initial(corners, pattern, radius):
    along, down, _ = grid_directions(corners, pattern)
    theta = np.zeros((len(corners), 9))
    theta[:, :2] = corners
    # normals of the edge along the row and of the edge along the column
    theta[:, 2] = np.arctan2(along[:, 0], -along[:, 1])
    theta[:, 3] = np.arctan2(down[:, 0], -down[:, 1])
    theta[:, 4] = np.clip(0.15 * radius, 0.8, 2.0)
    return theta


def as_grey(image):
    """``image`` as an array after checking that it is an (h, w) real grey image."""
    image = np.asarray(image)
    if image.ndim != 2 or image.size == 0 or image.dtype.kind not in "uif":
        raise ValueError(f"image: expected an (h, w) real grey image, got shape {image.shape} "
                         f"of {image.dtype}")
    return image


def _check_inputs(image, corners, pattern):
    """(image as an array, corners as (N, 2) float64) after checking shapes and values."""
    image = as_grey(image)
    c0 = np.asarray(corners, dtype=np.float64)
    cols, rows = pattern
    if c0.size != 2 * cols * rows or not np.isfinite(c0).all():
        raise ValueError(f"corners: expected {cols * rows} finite (x, y) points of a "
                         f"{cols}x{rows} grid, got shape {c0.shape}")
    return image, c0.reshape(-1, 2)


def refine_corners(image, corners, pattern, radius=None, max_iter=30, tol=1e-4, sums=HostSums):
    """Sub-pixel chessboard corners by the X-junction fit of the module docstring.

    Parameters
    ----------
    image : (h, w) grey image (any real dtype)
    corners : (cols * rows, 2) initial corners (within a pixel or so), row-major
    pattern : (cols, rows)
    radius : window radius in pixels, scalar or (N,); default RADIUS_FRACTION of the distance
        to each corner's nearest neighbour, clipped to [RADIUS_MIN, RADIUS_MAX]
    max_iter : iterations at most; tol : convergence, pixels (largest centre step)
    sums : who forms the per-corner sums: a callable ``sums(image)`` returning an object with
        the methods of :class:`HostSums` (the default, float64 numpy here), e.g.
        ``CornerSums().bind`` of :mod:`gpudist.calib.corner_sums` for the OpenCL device

    Returns
    -------
    CornerFit
    """
    image, c0 = _check_inputs(image, corners, pattern)
    if radius is None:
        radius = np.clip(RADIUS_FRACTION * grid_directions(c0, pattern)[2], RADIUS_MIN,
                         RADIUS_MAX)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(c0),)).copy()
    if not (np.isfinite(radius).all() and np.all(radius > 0)):
        raise ValueError(f"radius: expected positive window radii, got {radius.min()!r}")
    acc = sums(image)
    theta = _initial(c0, pattern, radius)
    _linear_start(acc, theta, radius)
    active, it = _iterate(acc, theta, radius, max_iter, tol)
    return _judge(acc, theta, c0, image.shape, radius, active, it)


def _iterate(acc, theta, radius, max_iter, tol):
    """Damped Gauss-Newton on the active corners (theta updated in place); returns the
    still-active flags and the iterations run."""
    lam = np.full(len(theta), 1e-3)
    active = np.ones(len(theta), dtype=bool)
    centre = theta[:, :2].copy()                 # where the window is centred
    it = 0
    for it in range(1, max_iter + 1):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        th = theta[idx]
        # the window follows the estimate; once it has settled it moves only when the
        # estimate is RECENTRE px away (no endless cycling between weights and fit)
        far = np.hypot(*(th[:, :2] - centre[idx]).T) > (RECENTRE if it > 6 else 0.0)
        centre[idx[far]] = th[far, :2]
        H, g, cost = acc.normal(th, centre[idx], radius[idx])
        diag = np.einsum("nii->ni", H) + 1e-12
        step = np.linalg.solve(H + lam[idx, None, None] * np.eye(9) * diag[:, None, :],
                               g[..., None])[..., 0]
        trial = th + step
        # the trial is judged on the same pixels and weights (the step of a fixed point)
        good = acc.cost(trial, centre[idx], radius[idx])[0] <= cost
        theta[idx[good]] = trial[good]
        lam[idx] = np.where(good, np.maximum(lam[idx] / 3.0, 1e-7), lam[idx] * 4.0)
        moved = np.hypot(step[:, 0], step[:, 1])
        active[idx] = ~(good & (moved < tol) & ~far) & (lam[idx] < 1e6)
    return active, it


def _judge(acc, theta, c0, shape, radius, active, iterations):
    """Flag poor fits; rejected corners keep their initial position."""
    finite = np.isfinite(theta).all(axis=1)
    safe = np.where(finite[:, None], theta, np.column_stack([c0, np.ones((len(c0), 7))]))
    cost, wsum = acc.cost(safe, safe[:, :2], radius)
    rel = np.sqrt(cost / np.maximum(wsum, 1e-300)) / np.maximum(np.abs(safe[:, 5]), 1e-300)
    angle = np.abs(np.sin(theta[:, 2] - theta[:, 3]))
    shift = np.hypot(*(theta[:, :2] - c0).T)
    reason = np.full(len(c0), "", dtype=object)
    checks = [(~finite, "fit diverged"),
              (active, "fit did not converge"),
              (~window_inside(safe[:, :2], radius, shape), "window leaves the image"),
              (shift > 0.5 * radius, "moved too far from the detector's corner"),
              (angle < 0.25, "edges nearly parallel"),
              (~((theta[:, 4] > 0.2) & (theta[:, 4] < radius)), "implausible edge blur"),
              (rel > MAX_RELATIVE_RMS, "poor fit (residual / contrast "
                                       f"> {MAX_RELATIVE_RMS})")]
    for bad, why in reversed(checks):                     # the first failing check is named
        reason[bad] = why
    ok = reason == ""
    points = np.where(ok[:, None], theta[:, :2], c0)
    return CornerFit(points=points, ok=ok, rms=np.where(finite, rel, np.nan),
                     blur=np.abs(theta[:, 4]), radius=radius, reason=reason,
                     iterations=iterations)

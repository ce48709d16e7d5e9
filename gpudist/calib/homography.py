"""Plane-to-image homographies: normalised DLT, then least-squares refinement of the
reprojection error (Zhang 1998, appendix A; the shared DLT code is gpudist/calib/dlt.py).

Host maths only (numpy, scipy).
"""
import numpy as np

from .dlt import dlt, refine


def apply_homography(H, points):
    """(N, 2) points through the 3x3 H (with the division), (N, 2)."""
    p = np.asarray(points, dtype=np.float64)
    q = p @ H[:, :2].T + H[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[:, :2] / q[:, 2:3]


def _scaled(H):
    """H with ||H||_F = 1 and H[2, 2] >= 0."""
    H = H / np.linalg.norm(H)
    return -H if H[2, 2] < 0 else H


def homography_dlt(src, dst):
    """Normalised DLT (:func:`gpudist.calib.dlt.dlt`): H (3, 3) with dst ~ H src from N >= 4
    correspondences (N, 2); ||H||_F = 1 with H[2, 2] >= 0."""
    return _scaled(dlt(src, dst))


def refine_homography(H, src, dst):
    """Least-squares refinement of H minimising sum |dst - H(src)|^2 (pixels^2;
    :func:`gpudist.calib.dlt.refine`); ||H||_F = 1 with H[2, 2] >= 0."""
    return _scaled(refine(H, src, dst))


def find_homography(src, dst, refine=True):
    """H (3, 3) with dst ~ H src: :func:`homography_dlt`, then :func:`refine_homography`.

    Parameters
    ----------
    src, dst : (N, 2) float, N >= 4, e.g. plane coordinates and pixels.
    """
    H = homography_dlt(src, dst)
    return refine_homography(H, src, dst) if refine else H


def _padded(points, counts):
    """(V, n_max, 2) zero-padded stack of per-view (n_i, 2) arrays, and the (V, n_max) mask."""
    n_max = int(max(counts))
    out = np.zeros((len(points), n_max, 2))
    mask = np.arange(n_max)[None, :] < np.asarray(counts)[:, None]
    for i, p in enumerate(points):
        out[i, :len(p)] = p
    return out, mask


def _normalisers(pts, mask):
    """Hartley's similarities (V, 3, 3) of padded point sets (centroid 0, mean distance
    sqrt 2), as :func:`gpudist.calib.dlt.normalising_transform` per view."""
    m = mask[..., None]
    n = mask.sum(axis=1)[:, None]
    c = (pts * m).sum(axis=1) / n
    dist = np.where(mask, np.linalg.norm(pts - c[:, None], axis=-1), 0.0).sum(axis=1)
    mean = dist / n[:, 0]
    s = np.where(mean > 0, np.sqrt(2.0) / np.where(mean > 0, mean, 1.0), 1.0)
    T = np.zeros((len(pts), 3, 3))
    T[:, 0, 0] = T[:, 1, 1] = s
    T[:, :2, 2] = -s[:, None] * c
    T[:, 2, 2] = 1.0
    return T


def _reproject(m, x, d, mask):
    """Residuals of normalised homographies m (V, 9) at points x (V, 3, n) observed at d
    (V, 2, n) and their Jacobian, augmented: (V, 10, 2, n), the columns (m, then the
    residual) first, zero on padding."""
    q = m.reshape(-1, 3, 3) @ x
    iw = mask / q[:, 2]
    xw = x * iw[:, None]
    J = np.empty((len(m), 10, 2, x.shape[2]))
    J[:, 0:3, 0] = xw
    J[:, 3:6, 0] = 0.0
    J[:, 0:3, 1] = 0.0
    J[:, 3:6, 1] = xw
    J[:, 6:9, 0] = -(q[:, 0] * iw)[:, None] * xw
    J[:, 6:9, 1] = -(q[:, 1] * iw)[:, None] * xw
    J[:, 9] = q[:, :2] * iw[:, None] - d
    return J


def find_homographies(srcs, dsts, refine=True, max_iter=100, start=None):
    """:func:`find_homography` of many views at once (vectorised): normalised DLT, then
    Levenberg-Marquardt on the reprojection error in the normalised frames with the entry of
    largest magnitude held; converged to machine precision.

    Parameters
    ----------
    srcs, dsts : sequences of V (N_i, 2) arrays, N_i >= 4
    refine : bool
        False: the normalised DLT alone.
    start : (V, 3, 3), optional
        Homographies near the solution, e.g. those of a calibrated camera: the refinement
        starts there instead of at the DLT (same optimum, fewer iterations).

    Returns
    -------
    (V, 3, 3), each ||H||_F = 1 with H[2, 2] >= 0.
    """
    counts = [len(s) for s in srcs]
    S, mask = _padded(srcs, counts)
    D, _ = _padded(dsts, counts)
    Ts, Td = _normalisers(S, mask), _normalisers(D, mask)
    x = np.concatenate([S @ Ts[:, :2, :2].transpose(0, 2, 1) + Ts[:, None, :2, 2],
                        np.ones(S.shape[:2] + (1,))], axis=2)
    x[~mask] = (0.0, 0.0, 1.0)                                      # padding: harmless
    d = (D @ Td[:, :2, :2].transpose(0, 2, 1) + Td[:, None, :2, 2]) * mask[..., None]
    if start is None or not refine:
        m = _dlt_normalised(x, d, mask)
    else:                                   # start in the normalised frames: Td H Ts^-1
        m = (Td @ np.asarray(start, dtype=np.float64) @ np.linalg.inv(Ts)).reshape(-1, 9)
    fixed = np.argmax(np.abs(m), axis=1)
    m = m / m[np.arange(len(m)), fixed][:, None]
    keep = np.ones_like(m)
    keep[np.arange(len(m)), fixed] = 0.0                            # the held entry
    if refine:
        m = _lm_homographies(m, keep, x, d, mask, max_iter)
    Hs = np.linalg.solve(Td, m.reshape(-1, 3, 3) @ Ts)
    Hs /= np.linalg.norm(Hs, axis=(1, 2))[:, None, None]
    return Hs * np.where(Hs[:, 2, 2] < 0, -1.0, 1.0)[:, None, None]


def _dlt_normalised(x, d, mask):
    """The DLT in the normalised frames: the right singular vector (V, 9) of the smallest
    singular value of each view's (2 N, 9) system (Hartley & Zisserman, alg. 4.2)."""
    xa = x * mask[..., None]
    A = np.zeros((len(x), 2 * x.shape[1], 9))
    A[:, 0::2, 0:3] = xa
    A[:, 0::2, 6:9] = -d[..., 0:1] * xa
    A[:, 1::2, 3:6] = xa
    A[:, 1::2, 6:9] = -d[..., 1:2] * xa
    return np.linalg.svd(A, full_matrices=False)[2][:, -1]


def _lm_homographies(m, keep, x, d, mask, max_iter):
    """Levenberg-Marquardt of normalised homographies m (V, 9), the entries where ``keep`` is
    0 held; each view stops when a step it took was below 1e-9 relative (Gauss-Newton near
    the optimum: what is left is its square, rounding level) or no step decreases its
    cost. The normal equations of every view from one product [J r]^T [J r]."""
    n_views = len(m)
    lam = np.full(n_views, 1e-6)
    hold = (keep[:, :, None] * keep[:, None, :])                    # held row and column
    x, d = x.transpose(0, 2, 1).copy(), d.transpose(0, 2, 1).copy()    # (V, 3 or 2, n)
    A = _normal(_reproject(m, x, d, mask), n_views)
    active = np.ones(n_views, dtype=bool)
    for _ in range(max_iter):
        if not active.any():
            break
        H, g, cost = A[:, :9, :9] * hold, A[:, :9, 9] * keep, A[:, 9, 9]
        damp = np.einsum("vii->vi", H) * lam[:, None] + (1 - keep)
        step = -np.linalg.solve(H + damp[..., None] * np.eye(9), g[..., None])[..., 0]
        step *= active[:, None]
        trial = m + step
        A_t = _normal(_reproject(trial, x, d, mask), n_views)
        # a predicted decrease below rounding: the step is taken and the view is done
        pred = -np.sum(g * step, axis=1) + np.sum(damp * step * step, axis=1)
        tiny = pred <= 1e-13 * cost
        good = active & ((A_t[:, 9, 9] <= cost) | tiny)
        m = np.where(good[:, None], trial, m)
        A = np.where(good[:, None, None], A_t, A)
        lam = np.where(good, np.maximum(lam / 10, 1e-15), lam * 10)
        small = tiny | good & (np.abs(step).max(axis=1) <= 1e-9 * np.abs(trial).max(axis=1))
        active &= ~small & (lam <= 1e4)
    return m


def _normal(J, n_views):
    """[J r]^T [J r] per view: (V, 10, 10) of an augmented (V, 10, 2, n) Jacobian."""
    Jf = J.reshape(n_views, 10, -1)
    return Jf @ Jf.transpose(0, 2, 1)

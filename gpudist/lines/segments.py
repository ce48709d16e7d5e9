"""Line and parabola fits of many point sets at once (segments of one array): the batched
twins of :func:`gpudist.lines.geometry.fit_line` and of the parabola of
:func:`gpudist.lines.join._parabola_fit`, one numpy pass for all sets instead of a Python loop.

Plain float64 numpy. The sums run in another order than the per-set functions', so the results
agree with theirs to rounding (about 1e-12 px on photos), not bit for bit: callers use them
to skip work whose outcome they decide with a margin, and run the per-set function otherwise.
"""
import numpy as np

from .geometry import parabola_normal_sine


def segment_starts(counts):
    """Start of each segment in the concatenation of segments of ``counts`` (all > 0)."""
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


#: a segment whose scatter's two eigenvalues differ by less than this share of their sum has
#: no direction to rounding: the per-set fit, summing in another order, may take the other axis
DIRECTION_GAP_MIN = 1e-6


def fit_line_segments(p, starts, counts, gaps=False):
    """Total-least-squares line of each segment of the points ``p`` (M, 2): (unit normals
    (S, 2), offsets rho (S,)) with n . x = rho, the normal signed as
    :func:`gpudist.lines.geometry.smallest_axis` signs it; with ``gaps`` also the relative
    eigen gap (l1 - l0) / (l1 + l0) of each segment's scatter (S,) (0: no direction)."""
    cnt = counts.astype(np.float64)
    seg = np.repeat(np.arange(counts.size), counts)
    mean = np.add.reduceat(p, starts, axis=0) / cnt[:, None]
    q = p - mean[seg]
    a = np.add.reduceat(q[:, 0] * q[:, 0], starts) / cnt
    b = np.add.reduceat(q[:, 0] * q[:, 1], starts) / cnt
    c = np.add.reduceat(q[:, 1] * q[:, 1], starts) / cnt
    # the smaller eigenvalue's vector of [[a, b], [b, c]] from the better conditioned row
    lowest = 0.5 * (a + c) - np.hypot(0.5 * (a - c), b)
    first = np.abs(lowest - a) >= np.abs(lowest - c)
    v0 = np.where(first, b, lowest - c)
    v1 = np.where(first, lowest - a, b)
    flat = b == 0.0
    v0 = np.where(flat, (a <= c).astype(np.float64), v0)
    v1 = np.where(flat, (a > c).astype(np.float64), v1)
    norm = np.hypot(v0, v1)
    v0, v1 = v0 / norm, v1 / norm
    sign = np.where(np.where(np.abs(v0) >= np.abs(v1), v0, v1) > 0, -1.0, 1.0)
    sign = np.where(flat, 1.0, sign)
    n = np.column_stack([v0 * sign, v1 * sign])
    if not gaps:
        return n, np.sum(n * mean, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = 2.0 * np.hypot(0.5 * (a - c), b) / (a + c)
    return n, np.sum(n * mean, axis=1), np.where(np.isfinite(gap), gap, 0.0)


def parabola_residuals(p, nc, starts, counts):
    """Per point of each segment of ``p`` (M, 2): its distance across the parabola v = a + b
    s + c s^2 fitted to its segment in the frame of the segment's line (t along it, v across,
    s = (t - t0) / half over the segment's span), and the sine of the angle between its
    normal ``nc`` (M, 2) and the parabola's there; and per segment whether the normal
    equations were well conditioned and its line's direction determined (relative eigen gap
    above DIRECTION_GAP_MIN; False: the residuals of that segment are not to be trusted).
    Returns ((M,), (M,), (S,) bool)."""
    n, rho, gap = fit_line_segments(p, starts, counts, gaps=True)
    seg = np.repeat(np.arange(counts.size), counts)
    ns = n[seg]
    t = p[:, 1] * ns[:, 0] - p[:, 0] * ns[:, 1]                 # along: (-n1, n0) . p
    v = p[:, 0] * ns[:, 0] + p[:, 1] * ns[:, 1] - rho[seg]
    lo, hi = np.minimum.reduceat(t, starts), np.maximum.reduceat(t, starts)
    t0, half = 0.5 * (hi + lo), np.maximum(0.5 * (hi - lo), 1e-9)
    s = (t - t0[seg]) / half[seg]
    s2 = s * s
    g0, g1, g2 = counts.astype(np.float64), np.add.reduceat(s, starts), np.add.reduceat(s2, starts)
    g3, g4 = np.add.reduceat(s2 * s, starts), np.add.reduceat(s2 * s2, starts)
    r0, r1, r2 = (np.add.reduceat(v * w, starts) for w in (np.ones_like(s), s, s2))
    coef, ok = _solve_spd3_batched(g0, g1, g2, g3, g4, r0, r1, r2)
    a, b, c = (coef[:, i][seg] for i in range(3))
    across = v - (a + s * (b + c * s))
    sin_d = parabola_normal_sine(nc, ns.T, (-ns[:, 1], ns[:, 0]), (b + 2.0 * c * s) / half[seg])
    return across, sin_d, ok & np.isfinite(coef).all(axis=1) & (gap > DIRECTION_GAP_MIN)


def _solve_spd3_batched(g0, g1, g2, g3, g4, r0, r1, r2, rel=1e-9):
    """The systems [[g0, g1, g2], [g1, g2, g3], [g2, g3, g4]] x = [r0, r1, r2] (one per
    entry) by LDL^T, as :func:`gpudist.lines.geometry._solve_spd3`: ((S, 3), (S,) bool, False
    where a pivot falls below ``rel`` times its diagonal entry)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        d0 = g0
        l10, l20 = g1 / d0, g2 / d0
        d1 = g2 - l10 * g1
        l21 = (g3 - l20 * g1) / d1
        d2 = g4 - l20 * g2 - l21 * l21 * d1
        y1 = r1 - l10 * r0
        y2 = r2 - l20 * r0 - l21 * y1
        x2 = y2 / d2
        x1 = y1 / d1 - l21 * x2
        x0 = r0 / d0 - l10 * x1 - l20 * x2
    ok = (d0 > 0.0) & (d1 > rel * g2) & (d2 > rel * g4)
    return np.column_stack([x0, x1, x2]), ok

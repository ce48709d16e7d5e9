"""Host maths of line extraction (points are corrected by :meth:`RadialModel.correct`):
scoring Hough strengths, picking the points of each line, merging near-duplicates.

Plain float64 numpy; no OpenCL (the voting itself is in :mod:`gpudist.lines.hough`).
"""
import math

import numpy as np

from ..models.radial import RadialModel


def division_model(center, k):
    """The one-parameter division model x_u = c + (x - c) / (1 + k r^2) as a RadialModel."""
    return RadialModel(center=center, coeffs=[1.0, 0.0, float(k)], kind="division")


def suppress_peaks(peaks, n_theta, n_rho, radius_bins=(3, 3), limit=None):
    """Greedy non-maximum suppression of one accumulator's peaks.

    Parameters
    ----------
    peaks : (M, 3) int (j, b, v): theta bin, rho bin, votes
    radius_bins : (dj, db)
        A peak within dj theta bins and db rho bins of a stronger kept peak is dropped (theta
        wraps across 0 / pi with rho mirrored).
    limit : int or None
        Stop after this many kept peaks.

    Returns
    -------
    (K, 3) the kept peaks, strongest first (ties: smaller j, then b).
    """
    peaks = np.asarray(peaks, dtype=np.int64).reshape(-1, 3)
    order = np.lexsort((peaks[:, 1], peaks[:, 0], -peaks[:, 2]))
    peaks = peaks[order]
    dj, db = radius_bins
    limit = peaks.shape[0] if limit is None else int(limit)
    # the cells near a kept peak, marked as it is kept: a later peak is dropped when its cell
    # is marked (one look-up, instead of a distance test against every peak)
    blocked = np.zeros((n_theta, n_rho), dtype=bool)
    kept = []
    for m, (j, b) in enumerate(peaks[:, :2].tolist()):
        if 0 <= j < n_theta and 0 <= b < n_rho and blocked[j, b]:
            continue
        if not (0 <= j < n_theta and 0 <= b < n_rho) and _near_kept(peaks, kept, m, n_theta,
                                                                   n_rho, dj, db):
            continue
        kept.append(m)
        if len(kept) >= limit:
            break
        _block(blocked, j, b, dj, db)
    return peaks[kept]


def _block(blocked, j, b, dj, db):
    """Mark the cells within (dj, db) bins of cell (j, b), and those across the theta wrap
    (theta bins within dj of j modulo n_theta there, rho mirrored: n_rho - 1 - b)."""
    n_theta, n_rho = blocked.shape
    blocked[max(j - dj, 0):j + dj + 1, max(b - db, 0):b + db + 1] = True
    mb = n_rho - 1 - b
    cols = slice(max(mb - db, 0), max(mb + db + 1, 0))
    if j + n_theta - dj <= n_theta - 1:               # |j' - j| >= n_theta - dj
        blocked[max(j + n_theta - dj, 0):, cols] = True
    if j - n_theta + dj >= 0:
        blocked[:j - n_theta + dj + 1, cols] = True


def _near_kept(peaks, kept, m, n_theta, n_rho, dj, db):
    """Whether peak m (a cell outside the accumulator) lies near a kept peak (the distance
    tests of :func:`suppress_peaks`)."""
    if not kept:
        return False
    j, b = peaks[m, 0], peaks[m, 1]
    jk, bk = peaks[kept, 0], peaks[kept, 1]
    dd = np.abs(jk - j)
    near = ((dd <= dj) & (np.abs(bk - b) <= db)) | (
        (n_theta - dd <= dj) & (np.abs((n_rho - 1 - bk) - b) <= db))
    return bool(near.any())


def strength_scores(peaks, n_k, n_theta, n_rho, top=20):
    """Score of each strength from its ``top`` strongest maxima after :func:`suppress_peaks`
    (after the IPOL 2014 criterion): the sum of their squared votes. Squared, a line that a
    wrong strength bends into two maxima of half the votes scores half, where the plain sum
    would not tell them apart once there are fewer lines than ``top``.
    ``peaks`` (M, 4) (q, j, b, v)."""
    peaks = np.asarray(peaks, dtype=np.int64).reshape(-1, 4)
    scores = np.zeros(n_k)
    for q in range(n_k):
        mine = peaks[peaks[:, 0] == q, 1:]
        if mine.size == 0:
            continue
        kept = suppress_peaks(mine, n_theta, n_rho, limit=top)
        scores[q] = np.sum(kept[:, 2].astype(np.float64) ** 2)
    return scores


def mean_point(p):
    """p.mean(axis=0) of (N, 2) points, the same sums and division with less overhead."""
    return np.add.reduce(p, axis=0) / p.shape[0]


def fit_line(points, weights=None):
    """Total-least-squares line through (N, 2) points: (unit normal n, offset rho) with
    n . x = rho, and the RMS distance of the points to it."""
    p = np.asarray(points, dtype=np.float64)
    if weights is None:
        mean = mean_point(p)
        q = p - mean
        cov = (q.T @ q) / p.shape[0]
    else:
        wgt = np.asarray(weights, dtype=np.float64)
        mean = (wgt[:, None] * p).sum(0) / wgt.sum()
        q = p - mean
        cov = (wgt[:, None] * q).T @ q / wgt.sum()
    n, lowest = smallest_axis(cov)
    return n, float(n @ mean), math.sqrt(max(lowest, 0.0))


def smallest_axis(cov):
    """(unit eigenvector, eigenvalue) of the smaller eigenvalue of a symmetric 2 x 2 matrix,
    in closed form (several times faster than np.linalg.eigh on one 2 x 2 matrix, to a few
    ulps of it): lambda = (a + c) / 2 - hypot((a - c) / 2, b), the vector from the better
    conditioned row of cov - lambda I, signed as eigh signs it (its largest component
    negative; e_x or e_y when b = 0)."""
    (a, b), (_, c) = np.asarray(cov, dtype=np.float64).tolist()     # plain floats from here
    if b == 0.0:
        return (np.array([1.0, 0.0]), a) if a <= c else (np.array([0.0, 1.0]), c)
    lowest = 0.5 * (a + c) - float(np.hypot(0.5 * (a - c), b))
    v0, v1 = (b, lowest - a) if abs(lowest - a) >= abs(lowest - c) else (lowest - c, b)
    norm = float(np.hypot(v0, v1))
    v0, v1 = v0 / norm, v1 / norm
    if (v0 if abs(v0) >= abs(v1) else v1) > 0:        # scalars: no array until the end
        v0, v1 = -v0, -v1
    return np.array([v0, v1]), lowest


def _select(u, nc, avail, n, rho, tol, cos_tol):
    """Indices of the available points within ``tol`` (scalar or per point) of the line
    n . x = rho whose normal agrees with n within the angle of cosine ``cos_tol`` (the
    distance first: the other tests run on the few points near the line)."""
    dist = np.abs(u[:, 0] * n[0] + u[:, 1] * n[1] - rho)
    pre = np.nonzero(dist <= tol)[0]
    agree = np.abs(nc[pre, 0] * n[0] + nc[pre, 1] * n[1]) >= cos_tol
    return pre[avail[pre] & agree]


def _runs(t, gap):
    """Indices of the longest run of sorted positions ``t`` without a gap larger than ``gap``
    (in the original order)."""
    order = np.argsort(t)
    ts = t[order]
    breaks = np.nonzero(np.diff(ts) > gap)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [ts.size]])
    return [order[s:e] for s, e in zip(starts, ends)]


def _longest_run(t, gap):
    """The number of points in the longest run of :func:`_runs` (no index arrays made)."""
    breaks = np.nonzero(np.diff(np.sort(t)) > gap)[0]
    if breaks.size == 0:
        return t.size
    return int(max(breaks[0] + 1, t.size - 1 - breaks[-1], np.max(np.diff(breaks),
                                                                     initial=0)))


def _stable_argsort(keys):
    """np.argsort(keys, kind="stable") of a 1-d float array: the (several times faster)
    default sort where no two keys tie, which then gives the same order (NaNs sort last:
    two tie when the last two keys are NaN); the stable sort itself otherwise."""
    order = np.argsort(keys)
    ks = keys[order]
    if ks.size > 1 and (np.any(ks[1:] == ks[:-1]) or np.isnan(ks[-2:]).all()):
        return np.argsort(keys, kind="stable")
    return order


class AngleIndex:
    """Points sorted by the angle of their normal (mod pi), for the points whose normal lies
    within an angle of a given one (a contiguous window, or two across 0 / pi)."""

    def __init__(self, normals):
        phi = np.mod(np.arctan2(normals[:, 1], normals[:, 0]), np.pi)
        self.order = _stable_argsort(phi)
        self.phi = phi[self.order]

    def window(self, n, half):
        """Slices of the sorted order whose normal angle is within ``half`` (radians) of
        the unit vector ``n``'s (mod pi)."""
        phi = self.phi
        if half >= np.pi / 2:
            return [slice(0, phi.size)]
        t = float(np.mod(np.arctan2(n[1], n[0]), np.pi))
        lo, hi = t - half, t + half
        out = [slice(int(phi.searchsorted(max(lo, 0.0))),
                     int(phi.searchsorted(min(hi, np.pi), side="right")))]
        if lo < 0:
            out.append(slice(int(phi.searchsorted(lo + np.pi)), phi.size))
        if hi > np.pi:
            out.append(slice(0, int(phi.searchsorted(hi - np.pi, side="right"))))
        return out

    def points(self, n, half):
        """Original indices of the points within ``half`` of ``n``'s angle."""
        return np.concatenate([self.order[sl] for sl in self.window(n, half)])


def extract_lines(u, nc, ok, peaks, n_theta, radius, n_rho, tol=2.0, angle_tol_deg=3.0,
                  min_points=30, max_lines=200, gap=None, scale=None, angles=None):
    """The points of each line, peak by peak, strongest first.

    For a peak (theta_j, rho_b): the unassigned points within ``tol`` pixels of the line whose
    corrected normal agrees within ``angle_tol_deg``; a total-least-squares fit of those, a
    second selection around the fitted line; with ``gap`` (pixels), the selection is split
    where consecutive points along the line are farther apart than ``gap`` and each piece of at
    least ``min_points`` becomes a line of its own; lines of fewer points are dropped.

    Parameters
    ----------
    u, nc : (N, 2) corrected points (pixels, relative to any origin) and unit normals
    ok : (N,) bool, points that may be used
    peaks : (K, 3) int (j, b, v), strongest first (theta bin, rho bin, votes)
    radius : float, the rho half-range R of the accumulator, so rho_b = (b + 1/2) 2R / n_rho - R
        (u must be relative to the accumulator's centre)
    scale : (N,) float or None
        Local magnification of the correction at each point: the tolerance of a point is
        ``tol * scale`` corrected pixels (``tol`` distorted pixels).
    angles : AngleIndex of ``nc`` or None (built here)

    Returns
    -------
    list of (index array into the points, votes), strongest first.
    """
    avail = np.asarray(ok, dtype=bool)
    cos_tol = np.cos(np.deg2rad(angle_tol_deg))
    tol = tol * (np.ones(u.shape[0]) if scale is None else np.asarray(scale, dtype=np.float64))
    # only points whose own normal is within the angle tolerance can join a line: sort them by
    # the angle of their normal (mod pi) so that each peak tests a contiguous window only
    index = AngleIndex(nc) if angles is None else angles
    order = index.order
    # column-major: each coordinate of a window is a contiguous run
    u_s, nc_s, tol_s = _column_major(u, order), _column_major(nc, order), tol[order]
    avail_s = avail[order]
    # _select keeps only the normals within the angle tolerance of n: the window holds them
    # all (the margin is far above the rounding of the angles and of the cosine test)
    half = np.deg2rad(angle_tol_deg) + 1e-9

    def window(n):
        return index.window(n, half)

    def select(slices, n, rho, extra=0.0):
        """Sorted indices of the available points of ``slices`` on the line n . x = rho."""
        found = []
        for sl in slices:
            if sl.stop <= sl.start:
                continue
            within = tol_s[sl] + extra if extra else tol_s[sl]      # no copy for + 0
            found.append(_select(u_s[sl], nc_s[sl], avail_s[sl], n, rho, within, cos_tol)
                         + sl.start)
        if len(found) == 1:
            return found[0]
        return np.concatenate(found) if found else np.zeros(0, dtype=np.int64)

    lines = []
    for j, b, v in peaks:
        if len(lines) >= max_lines:
            break
        theta = (j + 0.5) * np.pi / n_theta
        n = np.array([np.cos(theta), np.sin(theta)])
        rho = (b + 0.5) * 2.0 * radius / n_rho - radius
        # the bin is 2R / n_rho wide: search its whole width first
        idx = select(window(n), n, rho, radius / n_rho)
        if idx.size < min_points:
            continue
        for _ in range(2):
            n, rho, _rms = fit_line(u_s[idx])
            idx = select(window(n), n, rho)
            if idx.size < min_points:
                break
        if idx.size < min_points:
            continue
        pieces = [idx] if gap is None else [
            idx[piece] for piece in _runs(u_s[idx] @ np.array([-n[1], n[0]]), gap)]
        for piece in pieces:
            if piece.size >= min_points:
                avail_s[piece] = False
                lines.append((np.sort(order[piece]), int(v)))
    return lines


def _column_major(a, order):
    """np.asfortranarray(a[order]) of (N, 2) ``a``, gathered column by column (several times
    faster than a row gather and a transposing copy)."""
    out = np.empty((order.size, 2), dtype=a.dtype, order="F")
    out[:, 0], out[:, 1] = a[order, 0], a[order, 1]
    return out


def merge_lines(u, lines, tol=2.0, angle_tol_deg=1.0):
    """Merge lines whose points all lie within ``tol`` of each other's fitted line and whose
    directions agree within ``angle_tol_deg`` (near-duplicates of one straight edge).

    ``lines``: list of (index array, votes); returns the merged list, votes summed."""
    lines = [(np.asarray(i), v) for i, v in lines]
    cos_tol = np.cos(np.deg2rad(angle_tol_deg))
    fits = [fit_line(u[i])[:2] for i, _ in lines]
    means = [mean_point(u[i]) for i, _ in lines]
    while len(lines) > 1:
        n = np.array([f[0] for f in fits])
        rho = np.array([f[1] for f in fits])
        # a mean point within tol of the other line is necessary for all points to be (the
        # distance is convex): the exact test runs only on the pairs that pass it
        d = np.abs(np.array(means) @ n.T - rho[None, :])     # d[b, a]: b's mean to a's line
        cand = np.triu((np.abs(n @ n.T) >= cos_tol) & (d <= tol) & (d.T <= tol), 1)
        pair = None
        for a, b in zip(*np.nonzero(cand)):                  # in the order (a, b) of a scan
            ia, ib = lines[a][0], lines[b][0]
            if (np.max(np.abs(u[ib] @ n[a] - rho[a])) <= tol
                    and np.max(np.abs(u[ia] @ n[b] - rho[b])) <= tol):
                pair = (a, b)
                break
        if pair is None:
            break
        a, b = pair
        merged = (np.concatenate([lines[a][0], lines[b][0]]), lines[a][1] + lines[b][1])
        keep = [m for m in range(len(lines)) if m not in pair]
        lines = [lines[m] for m in keep] + [merged]
        fits = [fits[m] for m in keep] + [fit_line(u[merged[0]])[:2]]
        means = [means[m] for m in keep] + [mean_point(u[merged[0]])]
    return lines


def _bent_fit(p):
    """The total-least-squares line n . x = rho of the points ``p`` (N, 2) and the
    least-squares parabola v = a + b s + c s^2 in its frame (t along it, v across it; s = (t -
    t0) / half, t centred and scaled by its half-span): (n, rho, tdir, t0, half, (a, b, c),
    (t_min, t_max)), every number a plain float (n and tdir pairs of them)."""
    n, rho, _ = fit_line(p)
    n0, n1 = n.tolist()
    x, y = p[:, 0], p[:, 1]
    t = x * -n1 + y * n0
    v = x * n0 + y * n1 - rho
    lo, hi = float(np.minimum.reduce(t)), float(np.maximum.reduce(t))
    t0, half = 0.5 * (hi + lo), max(0.5 * (hi - lo), 1e-9)
    coef = _parabola((t - t0) / half, v)
    return (n0, n1), rho, (-n1, n0), t0, half, coef.tolist(), (lo, hi)


def _parabola(s, v):
    """Least-squares (a, b, c) of v = a + b s + c s^2 (normal equations; s in [-1, 1], so
    they are well conditioned), the minimum-norm solution when they are singular."""
    s2 = s * s
    add = np.add.reduce                      # the sums of ndarray.sum, less overhead
    m1, m2, m3, m4 = float(add(s)), float(add(s2)), float(add(s2 * s)), float(add(s2 * s2))
    gram = [[float(s.size), m1, m2], [m1, m2, m3], [m2, m3, m4]]
    rhs = [float(add(v)), float(v @ s), float(v @ s2)]
    out = _solve_spd3(gram, rhs)
    return np.linalg.lstsq(np.array(gram), np.array(rhs), rcond=None)[0] if out is None else out


def _solve_spd3(g, r, rel=1e-9):
    """Solution of the symmetric positive definite 3 x 3 system g x = r by LDL^T in plain
    floats (a numpy call costs more than the arithmetic), None when a pivot falls below
    ``rel`` times its diagonal entry (singular or nearly)."""
    d0 = g[0][0]
    if not d0 > 0.0:
        return None
    l10, l20 = g[1][0] / d0, g[2][0] / d0
    d1 = g[1][1] - l10 * g[1][0]
    if not d1 > rel * g[1][1]:
        return None
    l21 = (g[2][1] - l20 * g[1][0]) / d1
    d2 = g[2][2] - l20 * g[2][0] - l21 * l21 * d1
    if not d2 > rel * g[2][2]:
        return None
    y0 = r[0]
    y1 = r[1] - l10 * y0
    y2 = r[2] - l20 * y0 - l21 * y1
    x2 = y2 / d2
    x1 = y1 / d1 - l21 * x2
    x0 = y0 / d0 - l10 * x1 - l20 * x2
    return np.array([x0, x1, x2])


def grow_lines(u, nc, ok, lines, tol, angle_tol_deg=3.0, min_points=30, rounds=3,
               reach=0.5, angles=None):
    """Lines gathered along their bend: each line's points, extended to every available point
    near the parabola fitted to them (across gaps), strongest line first.

    Under a model that is not yet right, a straight scene line is bent in the corrected frame:
    an error dk in the coefficient of r^2 moves a point of the line at distance d from the
    centre by dk d (d^2 + t^2) across it, a parabola in the position t along it. A selection
    about a straight line keeps only a fragment of the line (the points straight under the
    wrong model), and a fit to fragments stays near the model that chose them; the parabola
    keeps the whole line, so the fit can straighten it.

    Parameters
    ----------
    u, nc : (N, 2) corrected points and unit normals; ok : (N,) bool points that may be used
    lines : list of (index array, votes), strongest first (e.g. :func:`extract_lines`)
    tol : float or (N,) tolerance across the parabola, corrected pixels
    angle_tol_deg : a point's normal must agree with the parabola's within this angle
    reach : each round the line may extend by ``reach`` times its span at either end
    angles : AngleIndex of ``nc`` or None (built here)

    Returns
    -------
    list of (index array, votes) of at least ``min_points`` points, no point in two lines.
    """
    u = np.asarray(u, dtype=np.float64)
    nc = np.asarray(nc, dtype=np.float64)
    tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (u.shape[0],))
    owner = np.full(u.shape[0], -1)
    for m, (idx, _) in enumerate(lines):
        owner[idx] = m
    owner[~np.asarray(ok, dtype=bool)] = -2
    sin_tol = np.sin(np.deg2rad(angle_tol_deg))
    angles = AngleIndex(nc) if angles is None else angles
    # the points in the order of their normal's angle, one coordinate per array: the position
    # tests run on contiguous slices
    index = (angles, np.ascontiguousarray(u[angles.order, 0]),
             np.ascontiguousarray(u[angles.order, 1]), tol[angles.order], _largest(tol))
    out = []
    for m, (idx, votes) in enumerate(lines):
        idx = idx[owner[idx] == m]        # less the points an earlier line took
        mine = idx
        if idx.size < min_points:
            continue
        for _ in range(rounds):
            keep = _grow_once(u, nc, owner, m, idx, sin_tol, angle_tol_deg, reach, index)
            if keep.size < min_points or np.array_equal(keep, idx):
                idx = keep if keep.size >= min_points else idx
                break
            idx = keep
        if idx.size < min_points:
            continue
        owner[mine] = -1                   # released points may be taken by later lines
        owner[idx] = -3 - m                # taken for good
        out.append((np.sort(idx), votes))
    return out


def _largest(tol):
    """The largest tolerance, inf when one is not finite (the pre-selection then keeps all)."""
    top = float(np.max(tol, initial=0.0))
    return top if np.isfinite(top) else np.inf


def _grow_once(u, nc, owner, m, idx, sin_tol, angle_tol_deg, reach, index):
    """One growth step of line ``m`` (points ``idx``): the free or own points near the
    parabola through ``idx`` whose normal agrees with the parabola's (sorted indices).
    ``index``: (AngleIndex of the normals, x, y and tolerance in its order, the largest
    tolerance)."""
    angles, x_s, y_s, tol_s, tol_max = index
    # plain floats for the scalar arithmetic (the same values: cheaper than numpy scalars)
    (n0, n1), rho, (d0, d1), t0, half, (a, b, c), (lo, hi) = _bent_fit(u[idx])
    span = hi - lo
    # the parabola's normal turns by at most atan(max |v'|) over the reach
    s_end = 1.0 + 2.0 * reach * span / max(2.0 * half, 1e-9)
    turn = float(np.arctan((abs(b) + 2.0 * abs(c) * s_end) / half))
    t_lo, t_hi = lo - reach * span, hi + reach * span
    # |v - rho| <= max |parabola| + tol is necessary: the exact tests run on the points that
    # pass it (a pixel to spare for rounding)
    s_lo, s_hi = (t_lo - t0) / half, (t_hi - t0) / half
    ends = [s_lo, s_hi] + ([-b / (2.0 * c)] if c != 0 and s_lo < -b / (2.0 * c) < s_hi else [])
    bound = max(abs(a + e * (b + c * e)) for e in ends) + tol_max + 1.0
    near = []
    for sl in angles.window((n0, n1), np.deg2rad(angle_tol_deg) + turn):
        xs, ys = x_s[sl], y_s[sl]
        w = xs * n0 + ys * n1 - rho
        pre = np.nonzero(np.abs(w) <= bound)[0]
        t = xs[pre] * d0 + ys[pre] * d1
        sv = (t - t0) / half
        across = np.abs(w[pre] - (a + sv * (b + c * sv)))
        hit = (t >= t_lo) & (t <= t_hi) & (across <= tol_s[sl][pre])
        near.append(pre[hit] + sl.start)
    cand = angles.order[np.concatenate(near) if len(near) != 1 else near[0]]
    held = owner[cand]
    cand = cand[(held == m) | (held == -1)]
    s = ((u[cand] @ np.array([d0, d1])) - t0) / half
    sin_d = parabola_normal_sine(nc[cand], (n0, n1), (d0, d1), (b + 2.0 * c * s) / half)
    return np.sort(cand[sin_d <= sin_tol])


def parabola_normal_sine(nc, n, tdir, slope):
    """|sin| of the angle between each normal of ``nc`` (M, 2) and the normal of a parabola
    v(t) in the frame of a line (unit normal ``n``, direction ``tdir``, each a pair of floats
    or of (M,) arrays) where its slope dv/dt is ``slope`` (M,): that normal is (n - slope
    tdir) / sqrt(1 + slope^2)."""
    root = np.sqrt(1.0 + slope * slope)          # slope ** 2, without the power call
    pn0, pn1 = (n[0] - slope * tdir[0]) / root, (n[1] - slope * tdir[1]) / root
    return np.abs(nc[:, 0] * pn1 - nc[:, 1] * pn0)


def spanning(u, lines, min_span):
    """The lines whose points extend at least ``min_span`` (pixels) along the line: a short
    line barely bends under any lens, so it tells little and costs a lot when it is not a
    straight scene line (a leaf, a letter)."""
    out = []
    for idx, votes in lines:
        n, _, _ = fit_line(u[idx])
        t = u[idx] @ np.array([-n[1], n[0]])
        if t.max() - t.min() >= min_span:
            out.append((idx, votes))
    return out


def with_runs(u, lines, gap=2.0, min_run=10):
    """The lines that hold a real edge: at least one run of ``min_run`` points along the line
    with no gap over ``gap`` (pixels). A chance alignment of scattered edge points (noise,
    foliage, clutter) crosses a line in ones and twos; a straight edge runs along it. The
    runs need not touch: the edges of a row of windows are one line.

    ``lines``: list of (index array, votes); returns the lines kept."""
    out = []
    for idx, votes in lines:
        p = u[idx]
        n, _, _ = fit_line(p)
        t = p @ np.array([-n[1], n[0]])
        if _longest_run(t, gap) >= min_run:
            out.append((idx, votes))
    return out


def split_polarity(nc, lines, min_points=30):
    """Lines split by the sign of their edge: the two edges of a thin stripe (a grout line,
    a drawn line) lie a pixel or two apart with opposite gradients; one line holding both is
    straight only to a pixel, so each becomes a line of its own (those of ``min_points``
    points or more are kept). ``nc``: (N, 2) signed unit normals (gradient directions);
    ``lines``: list of (index array, votes)."""
    out = []
    for idx, votes in lines:
        q = nc[idx]
        mean = q.sum(axis=0)
        ref = mean if np.hypot(*mean) > 0 else q[0]
        side = q @ ref >= 0
        for part in (idx[side], idx[~side]):
            if part.size >= min_points:
                out.append((part, votes))
    return out

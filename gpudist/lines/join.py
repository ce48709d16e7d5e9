"""Pieces of one scene line joined across gaps: lines that one parabola carries as straight
as each of them alone, with the same edge polarity (IPOL 2014/106 and 2016/130: a line is
every edge point on the same straight scene line, however far apart).
"""
import numpy as np

from . import segments
from .geometry import _parabola, fit_line, mean_point, parabola_normal_sine

#: pieces whose chords turn by more than this (degrees) are never one line
JOIN_TURN_DEG = 10.0
#: ... as its tangent and cosine, fixed at import (a later change of JOIN_TURN_DEG is not seen)
_TAN_TURN, _COS_TURN = np.tan(np.deg2rad(JOIN_TURN_DEG)), np.cos(np.deg2rad(JOIN_TURN_DEG))
#: the union's RMS distance to its parabola may exceed the pieces' own (pooled) by this factor
JOIN_RMS_GROWTH = 1.25
#: ... and this share of the union's points must lie within the tolerance of its parabola
JOIN_INLIERS = 0.95
#: the pairs' parabolas fitted at once (:func:`_may_join`) agree with the exact ones to about
#: 1e-12 px (measured on building, rubiks, chicago); a point this close to its tolerance, or a
#: normal this close to the angle tolerance (sine), is left to the exact test
JOIN_EPS_ACROSS = 1e-6
JOIN_EPS_SIN = 1e-9
#: most points of the pairs fitted in one batch
JOIN_BATCH_POINTS = 1 << 20


def _parabola_fit(p, nc, sin_tol):
    """Residuals of the points ``p`` (N, 2) across the parabola v = a + b s + c s^2 fitted in
    the frame of their total-least-squares line (t along it, v across it), and whether each
    normal of ``nc`` lies within ``sin_tol`` of the parabola's there: ((N,), (N,) bool)."""
    n, rho, _ = fit_line(p)
    tdir = np.array([-n[1], n[0]])
    t, v = p @ tdir, p @ n - rho
    t0, half = 0.5 * (t.max() + t.min()), max(0.5 * (t.max() - t.min()), 1e-9)
    s = (t - t0) / half
    a, b, c = _parabola(s, v)
    across = v - (a + s * (b + c * s))
    return across, parabola_normal_sine(nc, n, tdir, (b + 2.0 * c * s) / half) <= sin_tol


def join_lines(u, nc, lines, tol, angle_tol_deg=3.0):
    """Lines that are pieces of one scene line, joined: longest first, each line takes every
    other line (nearest first) that continues it (:func:`_continuation`), until none does.

    Under a model not yet right a straight scene line is a parabola in the corrected frame
    (:func:`gpudist.lines.geometry.grow_lines`); its pieces, broken by occlusions or by the
    gaps between the windows of a row, lie on that one parabola as closely as each lies on its
    own. Two parallel edges a few pixels apart (a sticker and the plastic under it) do not:
    one curve through both is far less straight than either.

    Parameters
    ----------
    u, nc : (N, 2) corrected points and their unit normals (signed: the gradient direction)
    lines : list of (index array, votes)
    tol : float or (N,) tolerance across the parabola, corrected pixels
    angle_tol_deg : a point's normal must agree with the parabola's within this angle

    Returns
    -------
    list of (index array, votes), votes summed over the pieces, longest first.
    """
    tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (u.shape[0],))
    sin_tol = np.sin(np.deg2rad(angle_tol_deg))
    pending = sorted(((np.asarray(i), v) for i, v in lines), key=lambda t: -t[0].size)
    # per pending line: mean point, summed normal, fitted normal, largest tolerance (rows of
    # one table); its number in ``pending``'s first order; and the sum of its squared
    # distances to its own parabola (each computed once)
    table = _Summaries([_summary(u, nc, tol, i) for i, _ in pending])
    ids = list(range(len(pending)))
    may = _may_join(u, nc, tol, sin_tol, [i for i, _ in pending], table)
    own = [None] * len(pending)
    out = []
    while pending:
        (idx, votes), line, idx_own, first = pending.pop(0), table.pop(0), own.pop(0), ids.pop(0)
        while pending:
            k, idx_own = _continuation(u, nc, tol, sin_tol, (idx, line, idx_own, first),
                                       pending, table, own, may.get, ids)
            if k is None:
                break
            idx = np.sort(np.concatenate([idx, pending[k][0]]))
            votes += pending.pop(k)[1]
            table.pop(k)
            own.pop(k)
            ids.pop(k)
            line, idx_own, first = None, None, None
        out.append((idx, votes))
    out.sort(key=lambda t: -t[0].size)
    return out


def _continuation(u, nc, tol, sin_tol, growing, pending, table, own, may, ids):
    """(k, the squared distances of the growing line to its own parabola, summed): the first
    pending line, nearest first, that continues it, or None. ``growing``: (its indices, its
    summary or None, that sum or None: not yet known, its number in the first order or None
    once it has taken a piece); ``own`` (per pending line, filled as needed) keeps each
    line's own sum; ``may(pair)``: False where the union of two lines of the first order
    surely fails the test of :func:`_across_one_parabola` (:func:`_may_join`)."""
    idx, line, idx_own, first = growing
    for k in _candidates(_summary(u, nc, tol, idx) if line is None else line, table):
        if first is not None and not may((first, ids[k]), True):
            continue
        across = _across_one_parabola(u, nc, idx, pending[k][0], tol, sin_tol)
        if across is None:
            continue
        # no rougher: the union's RMS at most JOIN_RMS_GROWTH times the pieces' own
        idx_own = _own_sse(u, nc, idx, sin_tol) if idx_own is None else idx_own
        if own[k] is None:
            own[k] = _own_sse(u, nc, pending[k][0], sin_tol)
        if np.mean(across ** 2) <= JOIN_RMS_GROWTH ** 2 * (idx_own + own[k]) / across.size:
            return k, idx_own
    return None, idx_own


def _summary(u, nc, tol, idx):
    """(mean point, summed normal, fitted unit normal, largest tolerance) of line ``idx``."""
    p = u[idx]              # ufunc reductions: the sums of mean, sum and max, less overhead
    return (mean_point(p), np.add.reduce(nc[idx], axis=0), fit_line(p)[0],
            float(np.maximum.reduce(tol[idx])))


class _Summaries:
    """The summaries (:func:`_summary`) of the pending lines as arrays, one row per line:
    ``means``, ``nsums``, ``normals`` (L, 2) and ``tols`` (L,)."""

    def __init__(self, summaries):
        self.means, self.nsums, self.normals = (
            np.array([s[i] for s in summaries]).reshape(-1, 2) for i in range(3))
        self.tols = np.array([s[3] for s in summaries], dtype=np.float64)

    def __len__(self):
        return self.tols.size

    def pop(self, k):
        """Row ``k`` as a summary tuple, removed."""
        row = (self.means[k], self.nsums[k], self.normals[k], float(self.tols[k]))
        self.means, self.nsums, self.normals, self.tols = (_without(a, k) for a in (
            self.means, self.nsums, self.normals, self.tols))
        return row


def _without(a, k):
    """``a`` less its row ``k`` (the first: a view, no copy)."""
    return a[1:] if k == 0 else np.delete(a, k, axis=0)


def _candidates(line, others):
    """Indices of the ``others`` (a :class:`_Summaries`) that may continue ``line`` (a
    summary, :func:`_summary`), nearest first: the same polarity, chords within
    JOIN_TURN_DEG, and the centre near the line (as far as the turn allows over the distance
    along it)."""
    if not len(others):
        return []
    mean, nsum, n, _ = line
    d = others.means - mean
    along = np.abs(d @ np.array([-n[1], n[0]]))
    ok = ((others.nsums @ nsum > 0)
          & (np.abs(others.normals @ n) >= _COS_TURN)
          & (np.abs(d @ n) <= 4.0 * others.tols + _TAN_TURN * along))
    near = np.nonzero(ok)[0]
    return near[np.argsort(np.hypot(d[near, 0], d[near, 1]), kind="stable")].tolist()


def _may_join(u, nc, tol, sin_tol, lines, table):
    """{(i, k): False where the union of lines i < k (indices into ``lines``, summaries in
    ``table``) surely fails the inlier test of :func:`_across_one_parabola`, True where it
    may pass}, for every pair that :func:`_candidates` may offer (its tests with a margin).
    The parabolas of all pairs are fitted at once (:mod:`gpudist.lines.segments`), to
    rounding: a point within JOIN_EPS_ACROSS of its tolerance, or a normal within
    JOIN_EPS_SIN of the angle tolerance, counts as a possible inlier, so that only the pairs
    the exact test would refuse too are skipped."""
    m = len(lines)
    if m < 2:
        return {}
    i, k = np.triu_indices(m, 1)
    mean, nsum, n = table.means, table.nsums, table.normals
    d = mean[k] - mean[i]
    along = np.abs(d[:, 1] * n[i, 0] - d[:, 0] * n[i, 1])
    slack = 1e-9 * (1.0 + np.hypot(d[:, 0], d[:, 1]))
    near = ((np.sum(nsum[k] * nsum[i], axis=1)
             > -1e-9 * np.hypot(*nsum[k].T) * np.hypot(*nsum[i].T))
            & (np.abs(np.sum(n[k] * n[i], axis=1)) >= _COS_TURN - 1e-12)
            & (np.abs(d[:, 0] * n[i, 0] + d[:, 1] * n[i, 1])
               <= 4.0 * table.tols[k] + _TAN_TURN * along + slack))
    i, k = i[near], k[near]
    may = {}
    sizes = np.array([a.size for a in lines])
    # in chunks of about JOIN_BATCH_POINTS points (bounded memory)
    total = np.cumsum(sizes[i] + sizes[k])
    cuts = [0] + np.searchsorted(total, np.arange(JOIN_BATCH_POINTS, total[-1] if total.size
                                                  else 0, JOIN_BATCH_POINTS)).tolist() + [i.size]
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        if hi > lo:
            may.update(zip(zip(i[lo:hi].tolist(), k[lo:hi].tolist()),
                           _may_pass(u, nc, tol, sin_tol, lines, i[lo:hi], k[lo:hi], sizes)))
    return may


def _may_pass(u, nc, tol, sin_tol, lines, i, k, sizes):
    """Per pair (i, k) of lines: whether the union may pass the inlier test (list of bool)."""
    both = np.concatenate([a for p, q in zip(i.tolist(), k.tolist())
                           for a in (lines[p], lines[q])])
    counts = sizes[i] + sizes[k]
    starts = segments.segment_starts(counts)
    across, sin_d, ok = segments.parabola_residuals(u[both], nc[both], starts, counts)
    gap = np.abs(across) - tol[both]
    maybe = (gap <= JOIN_EPS_ACROSS) & (sin_d - sin_tol <= JOIN_EPS_SIN)
    share = np.add.reduceat(maybe.astype(np.float64), starts) / counts
    return (~ok | (share >= JOIN_INLIERS) | ~np.isfinite(share)).tolist()


def _own_sse(u, nc, idx, sin_tol):
    """The sum of squared distances of line ``idx``'s points to its own parabola."""
    return float(np.sum(_parabola_fit(u[idx], nc[idx], sin_tol)[0] ** 2))


def _across_one_parabola(u, nc, a, b, tol, sin_tol):
    """The distances of the points of lines ``a`` and ``b`` (indices) across one parabola
    fitted to both, or None unless JOIN_INLIERS of them lie within ``tol`` of it with normals
    along it."""
    both = np.concatenate([a, b])
    across, along_ok = _parabola_fit(u[both], nc[both], sin_tol)
    ok = np.mean((np.abs(across) <= tol[both]) & along_ok) >= JOIN_INLIERS
    return across if ok else None

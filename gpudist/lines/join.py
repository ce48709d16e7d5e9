"""Pieces of one scene line joined across gaps: lines that one parabola carries as straight
as each of them alone, with the same edge polarity (IPOL 2014/106 and 2016/130: a line is
every edge point on the same straight scene line, however far apart).
"""
import numpy as np

from .geometry import _parabola, fit_line

#: pieces whose chords turn by more than this (degrees) are never one line
JOIN_TURN_DEG = 10.0
#: the union's RMS distance to its parabola may exceed the pieces' own (pooled) by this factor
JOIN_RMS_GROWTH = 1.25
#: ... and this share of the union's points must lie within the tolerance of its parabola
JOIN_INLIERS = 0.95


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
    slope = (b + 2.0 * c * s) / half
    pn = (n[None, :] - slope[:, None] * tdir[None, :]) / np.sqrt(1.0 + slope ** 2)[:, None]
    sin_d = np.abs(nc[:, 0] * pn[:, 1] - nc[:, 1] * pn[:, 0])
    return across, sin_d <= sin_tol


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
    # per pending line: mean point, summed normal, fitted normal, largest tolerance; and the
    # sum of its squared distances to its own parabola (each computed once)
    summary = [_summary(u, nc, tol, i) for i, _ in pending]
    own = [None] * len(pending)
    out = []
    while pending:
        (idx, votes), _, idx_own = pending.pop(0), summary.pop(0), own.pop(0)
        while pending:
            k, idx_own = _continuation(u, nc, tol, sin_tol, idx, idx_own, pending, summary, own)
            if k is None:
                break
            idx = np.sort(np.concatenate([idx, pending[k][0]]))
            votes += pending.pop(k)[1]
            summary.pop(k)
            own.pop(k)
            idx_own = None
        out.append((idx, votes))
    out.sort(key=lambda t: -t[0].size)
    return out


def _continuation(u, nc, tol, sin_tol, idx, idx_own, pending, summary, own):
    """(k, the squared distances of line ``idx`` to its own parabola, summed): the first
    pending line, nearest first, that continues ``idx``, or None. ``own`` (per pending line,
    filled as needed) and ``idx_own`` (None: not yet known) keep each line's own sum."""
    for k in _candidates(_summary(u, nc, tol, idx), summary):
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
    return u[idx].mean(axis=0), nc[idx].sum(axis=0), fit_line(u[idx])[0], float(np.max(tol[idx]))


def _candidates(line, others):
    """Indices of the ``others`` (summaries, :func:`_summary`) that may continue ``line``,
    nearest first: the same polarity, chords within JOIN_TURN_DEG, and the centre near the
    line (as far as the turn allows over the distance along it)."""
    if not others:
        return []
    mean, nsum, n, _ = line
    means = np.array([o[0] for o in others])
    nsums = np.array([o[1] for o in others])
    normals = np.array([o[2] for o in others])
    tols = np.array([o[3] for o in others])
    d = means - mean
    along = np.abs(d @ np.array([-n[1], n[0]]))
    turn = np.tan(np.deg2rad(JOIN_TURN_DEG))
    ok = ((nsums @ nsum > 0) & (np.abs(normals @ n) >= np.cos(np.deg2rad(JOIN_TURN_DEG)))
          & (np.abs(d @ n) <= 4.0 * tols + turn * along))
    near = np.nonzero(ok)[0]
    return near[np.argsort(np.hypot(d[near, 0], d[near, 1]), kind="stable")].tolist()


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

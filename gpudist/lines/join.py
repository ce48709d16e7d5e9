"""Pieces of one scene line joined across gaps: lines that one parabola carries as straight
as each of them alone, with the same edge polarity (IPOL 2014/106 and 2016/130: a line is
every edge point on the same straight scene line, however far apart).
"""
import numpy as np

from .geometry import fit_line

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
    c, b, a = np.polyfit(s, v, 2)
    across = v - (a + s * (b + c * s))
    slope = (b + 2.0 * c * s) / half
    pn = (n[None, :] - slope[:, None] * tdir[None, :]) / np.sqrt(1.0 + slope ** 2)[:, None]
    sin_d = np.abs(nc[:, 0] * pn[:, 1] - nc[:, 1] * pn[:, 0])
    return across, sin_d <= sin_tol


def join_lines(u, nc, lines, tol, angle_tol_deg=3.0):
    """Lines that are pieces of one scene line, joined: longest first, each line takes every
    other line (nearest first) that continues it (:func:`_candidates`, :func:`_one_curve`),
    until none does.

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
    # per pending line: mean point, summed normal, fitted normal, largest tolerance
    summary = [_summary(u, nc, tol, i) for i, _ in pending]
    out = []
    while pending:
        idx, votes = pending.pop(0)
        summary.pop(0)
        joined = True
        while joined and pending:
            joined = False
            for k in _candidates(_summary(u, nc, tol, idx), summary):
                other = pending[k][0]
                if _one_curve(u, nc, idx, other, tol, sin_tol):
                    idx = np.sort(np.concatenate([idx, other]))
                    votes += pending.pop(k)[1]
                    summary.pop(k)
                    joined = True
                    break
        out.append((idx, votes))
    out.sort(key=lambda t: -t[0].size)
    return out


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


def _one_curve(u, nc, a, b, tol, sin_tol):
    """Whether lines ``a`` and ``b`` (indices) lie on one parabola: JOIN_INLIERS of their
    points within ``tol`` of it and with normals along it, its RMS at most JOIN_RMS_GROWTH
    times the pieces' own about their own parabolas."""
    both = np.concatenate([a, b])
    across, along_ok = _parabola_fit(u[both], nc[both], sin_tol)
    if np.mean((np.abs(across) <= tol[both]) & along_ok) < JOIN_INLIERS:
        return False
    own = sum(float(np.sum(_parabola_fit(u[i], nc[i], sin_tol)[0] ** 2)) for i in (a, b))
    return float(np.mean(across ** 2)) <= JOIN_RMS_GROWTH ** 2 * own / both.size

"""Least-squares refinement of the radial coefficients (and the centre) by the point-to-line
distances of the corrected points (the later IPOL articles' energy). Host only (scipy).

In normalised units x' = (x - c0) / A, d = x' - delta (delta: the centre offset), r = |d|,
L(r) = 1 + sum_j k'_j r^e_j, the corrected point is u = L d (polynomial) or d / L (division).
The lines are eliminated (variable projection): the residual of point i of line l is
sqrt(w_i) n_l . (u_i - ubar_l) / m_i, with ubar_l and n_l the weighted mean and the normal of
the weighted total-least-squares fit of the line's corrected points, and m_i = g(r_i) / r_i the
local magnification of the correction (L, or 1 / L): the distance measured back in the source's
pixels, where the edge noise lives, and blind to a uniform scaling of the correction (which
otherwise pays by shrinking the image). The unknowns are only p = (k', delta) and the Jacobian
(exact, analytic) has P + 2 columns. Robust losses are
iteratively reweighted: w_i = rho'(z_i), z_i = (residual_i / f_scale)^2, until the weights
settle (each step a weighted least-squares solve of the same form).
"""
import numpy as np
from scipy.optimize import Bounds, least_squares, minimize

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")

#: rho'(z) of the robust losses (scipy.optimize.least_squares' definitions), z = (r / s)^2
_WEIGHT = {
    "linear": lambda z: np.ones_like(z),
    "huber": lambda z: np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0))),
    "soft_l1": lambda z: 1.0 / np.sqrt(1.0 + z),
    "cauchy": lambda z: 1.0 / (1.0 + z),
    "arctan": lambda z: 1.0 / (1.0 + z * z),
}


#: rho(z) of the same losses (for scoring)
_RHO = {
    "linear": lambda z: z,
    "huber": lambda z: np.where(z <= 1.0, z, 2.0 * np.sqrt(np.maximum(z, 1.0)) - 1.0),
    "soft_l1": lambda z: 2.0 * (np.sqrt(1.0 + z) - 1.0),
    "cauchy": np.log1p,
    "arctan": np.arctan,
}
_IRLS_MAX = 30
#: the polish after a linear-loss solve (:func:`polish`): models whose source-pixel RMS lies
#: within POLISH_TOL (relative) of the minimum are ones the lines cannot tell apart (that RMS
#: has a line-clustered standard error of percents); of them, the straightest in undistorted
#: pixels is kept: POLISH_ROUNDS rounds on local models, each step halved at most
#: POLISH_HALVINGS times, invertibility held at POLISH_SAMPLES radii (checked at 256).
POLISH_TOL = 5e-4
POLISH_ROUNDS = 1
POLISH_HALVINGS = 6
POLISH_SAMPLES = 32


def rowdot(a, b):
    """Row-wise dot products of (N, 2) arrays: np.sum(a * b, axis=1) to the bit (its
    reduction starts from 0.0, which fixes the sign of a zero), ten times faster (numpy's
    reduction over a short last axis is slow)."""
    return (0.0 + a[:, 0] * b[:, 0]) + a[:, 1] * b[:, 1]


def robust_cost(residuals_px, loss="linear", f_scale_px=1.0):
    """Mean of f_scale^2 rho((r / f_scale)^2) over the residuals (pixels^2): the refinement's
    objective per point, comparable across models."""
    z = (np.asarray(residuals_px) / f_scale_px) ** 2
    return float(np.mean(_RHO[loss](z))) * f_scale_px ** 2


class _Projected:
    """The refinement problem with the lines eliminated, for fixed point weights w."""

    def __init__(self, pts, offsets, exponents, kind, optimize_center, weights=None,
                 zoom_grid=None):
        self.pts = pts
        self.zg = zoom_grid
        self.offsets = offsets
        self.starts = offsets[:-1]
        self.n = np.diff(offsets)
        self.e = np.asarray(exponents, dtype=np.float64)
        self.ie = np.asarray(exponents, dtype=np.int64)
        self.kind = kind
        self.nk = self.e.size
        self.nc = 2 if optimize_center else 0
        self.set_weights(np.ones(pts.shape[0]) if weights is None else weights)

    def set_weights(self, w):
        self.w = np.asarray(w, dtype=np.float64)
        self.sw = np.sqrt(self.w)
        self.wsum = np.maximum(np.add.reduceat(self.w, self.starts), 1e-300)
        # the last parameters' state and derivatives (scipy asks for the residuals and the
        # Jacobian at the same p; the diagnostics ask again at the solution)
        self._memo = {}

    def _memoised(self, name, p, compute):
        """``compute(p)`` for the last p asked under ``name`` (weights unchanged)."""
        key = np.asarray(p, dtype=np.float64).tobytes()
        hit = self._memo.get(name)
        if hit is None or hit[0] != key:
            hit = (key, compute(np.array(p, dtype=np.float64)))
            self._memo[name] = hit
        return hit[1]

    def _wmean(self, a):
        """Per-line weighted mean of a (N, ...) -> (L, ...)."""
        wa = a * self.w.reshape((-1,) + (1,) * (a.ndim - 1))
        return np.add.reduceat(wa, self.starts, axis=0) / self.wsum.reshape(
            (-1,) + (1,) * (a.ndim - 1))

    def _per_point(self, a):
        return np.repeat(a, self.n, axis=0)

    def _powers(self, r):
        """r^e_j for every exponent (M, nk), by repeated products (integer exponents; a
        float power is several times slower)."""
        out = np.empty((r.size, self.nk))
        acc = np.ones_like(r)
        done = 0
        for j in np.argsort(self.ie):
            for _ in range(self.ie[j] - done):
                acc = acc * r
            done = self.ie[j]
            out[:, j] = acc
        return out

    def split(self, p):
        return p[:self.nk], (p[self.nk:self.nk + self.nc] if self.nc else np.zeros(2))

    def corrected(self, k, delta):
        d = self.pts - delta
        r = np.hypot(d[:, 0], d[:, 1])
        rp = self._powers(r)                                 # (N, nk)
        lr = 1.0 + rp @ k
        u = d * lr[:, None] if self.kind == "polynomial" else d / lr[:, None]
        return d, r, rp, lr, u

    def _state(self, p):
        return self._memoised("state", p, self._compute_state)

    def _compute_state(self, p):
        k, delta = self.split(p)
        d, r, rp, lr, u = self.corrected(k, delta)
        v = u - self._per_point(self._wmean(u))
        sxx = self._wmean(v[:, 0] ** 2)
        syy = self._wmean(v[:, 1] ** 2)
        sxy = self._wmean(v[:, 0] * v[:, 1])
        theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)              # major axis angle
        tl = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        nl = np.stack([-tl[:, 1], tl[:, 0]], axis=1)
        m, h = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
        return k, d, r, rp, lr, v, tl, nl, m - h, m + h

    def distances(self, p, scaled=False):
        """Signed point-to-line distances n_l . (u_i - ubar_l) (N,), normalised units; with
        ``scaled``, divided by the local magnification m = g(r) / r (L, or 1 / L for the
        division kind): to first order the same distances in the distorted image (the
        source's pixels, whatever the model's scale)."""
        _, _, _, _, lr, v, _, nl, _, _ = self._state(p)
        dist = rowdot(self._per_point(nl), v)
        if not scaled:
            return dist
        return dist / lr if self.kind == "polynomial" else dist * lr

    def scaled_distances(self, p):
        """:meth:`distances` divided by the local magnification (pixels of the source)."""
        return self.distances(p, scaled=True)

    def margin(self, p, samples=256, jacobian=False):
        """g'(r) up to the factor L^2 at ``samples`` radii t r_max, t over [0, 1], r_max the
        farthest zoom-grid point (an image corner) from the centre: polynomial L + r L',
        division L and L - r L' (both rows); all positive where the model is invertible (g
        increasing, no pole). With ``jacobian``: (margin, d margin / dp). None without a
        grid."""
        if self.zg is None:
            return None
        k, delta = self.split(p)
        far = self.zg - delta
        i = int(np.argmax(np.hypot(*far.T)))
        r_max = float(np.hypot(*far[i]))
        t = np.linspace(0.0, 1.0, samples)
        rp = self._powers(t * r_max)
        factors = [1.0 + self.e] if self.kind == "polynomial" else [np.ones_like(self.e),
                                                                    1.0 - self.e]
        value = np.concatenate([1.0 + (rp * f) @ k for f in factors])
        if not jacobian:
            return value
        cols = []
        for f in factors:
            dk = rp * f                                      # d row / dk_j = f_j r^e_j
            # d row / d delta = (sum_j f_j k_j e_j r^(e_j - 1)) t d r_max / d delta
            slope = (rp * f * self.e) @ k / np.where(t > 0, t * r_max, 1.0)
            dd = np.outer(slope * t, -far[i] / r_max) if self.nc else np.zeros((samples, 0))
            cols.append(np.hstack([dk, dd]))
        return value, np.concatenate(cols)

    def feasible(self, p, samples=256):
        """True when the model is invertible over the zoom grid's extent (:meth:`margin`
        positive). Always True without a grid."""
        m = self.margin(p, samples)
        return True if m is None else bool(np.all(m > 0))

    def residuals(self, p):
        # a step out of the invertible set (a fold or a pole of g over the image) is refused:
        # non-finite residuals make scipy's trf shrink its trust region
        if not self.feasible(p):
            return np.full(self.pts.shape[0], np.nan)
        return self.sw * self.scaled_distances(p)

    def jacobian(self, p, scaled=True):
        """d residuals / dp (N, P + 2 or P); without ``scaled``, of the weighted distances
        undivided by the magnification (undistorted units); a fresh array (only it copied)."""
        return self._memoised("evaluate", p, self._evaluate)[2 if scaled else 3].copy()

    def evaluate(self, p):
        """Distances and their Jacobians from one pass: (scaled distances (N,), distances
        (N,), jacobian(p), jacobian(p, scaled=False)); fresh arrays (the caller may write)."""
        return tuple(a.copy() for a in self._memoised("evaluate", p, self._evaluate))

    def _evaluate(self, p):
        nv, m, jd, dm = self._derivatives(p)
        # d(dist / m) = jd / m - dist dm / m^2
        return (nv / m, nv, self.sw[:, None] * (jd / m[:, None] - (nv / m ** 2)[:, None] * dm),
                self.sw[:, None] * jd)

    def _derivatives(self, p):
        """(distance n . v (N,), magnification m (N,), d distance / dp (N, P'), dm / dp)."""
        k, d, r, rp, lr, v, tl, nl, lo, hi = self._state(p)
        tp, npp = self._per_point(tl), self._per_point(nl)
        nv, tv = rowdot(npp, v), rowdot(tp, v)
        # t . du/dp_j and n . du/dp_j for every point (N, P'), du/dp_j formed along t and n
        # only (t, n are constant along a line, so t . d(u - ubar) = t . du - wmean(t . du))
        td, nd = rowdot(tp, d), rowdot(npp, d)
        if self.kind == "polynomial":
            radial = rp                                                   # du = r^e d
        else:
            radial = -rp / (lr ** 2)[:, None]                             # du = -r^e / L^2 d
        t_cols, n_cols = [radial * td[:, None]], [radial * nd[:, None]]
        if self.nc:
            # L'(r) / r = sum_j e_j k_j r^(e_j - 2); where r = 0, d = 0 and the term vanishes
            dl_r = ((rp * self.e) @ k) / np.where(r > 0, r * r, 1.0)
            # du/d delta_a = -(L e_a + (L'/r) d_a d) (polynomial), -(e_a / L - L'/(r L^2) d_a d)
            iso, aniso = (lr, dl_r) if self.kind == "polynomial" else (1.0 / lr,
                                                                        -dl_r / lr ** 2)
            for axis in (0, 1):
                t_cols.append(-(iso * tp[:, axis] + aniso * d[:, axis] * td)[:, None])
                n_cols.append(-(iso * npp[:, axis] + aniso * d[:, axis] * nd)[:, None])
        both = np.hstack(t_cols + n_cols)
        both = both - self._per_point(self._wmean(both))                 # d(u - ubar)
        t_du, n_du = np.hsplit(both, 2)
        gap = lo - hi
        gap = np.where(gap < 0, gap, -1e-300)
        # dn_l = t_l (t^T dS n) / (lambda_min - lambda_max), dS = wmean(dv v^T + v dv^T)
        coef = self._wmean(t_du * nv[:, None] + tv[:, None] * n_du) / gap[:, None]
        jd = self._per_point(coef) * tv[:, None] + n_du               # d(distance)/dp
        # d(dist / m) = jd / m - dist dm / m^2; dL/dk_j = r^e_j, dL/d delta = -(L'/r) d
        dl = rp if not self.nc else np.hstack([rp, -dl_r[:, None] * d])
        if self.kind == "polynomial":
            return nv, lr, jd, dl
        return nv, 1.0 / lr, jd, -dl / (lr ** 2)[:, None]


def refine(points, offsets, center0, scale, exponents, k0, kind="polynomial",
           optimize_center=False, loss="linear", f_scale_px=1.0, max_nfev=100, zoom_grid=None,
           center_box=None, tol=1e-13):
    """Minimise the sum of (robust) squared point-to-line distances of the corrected points.

    Parameters
    ----------
    points : (N, 2) pixels; offsets : (L + 1,) line boundaries
    center0 : (2,) starting centre, pixels; scale : A, pixels per normalised unit
    exponents : (P,) ints; k0 : (P,) starting normalised coefficients k'_j
    kind : "polynomial" or "division"; optimize_center : bool
    loss : one of LOSSES; f_scale_px : its inlier scale, pixels
    zoom_grid : (M, 2) pixels or None
        Image points (e.g. the zoom grid of fit.zoom_grid): given, steps whose model is not
        invertible out to the farthest of them are refused.
    center_box : ((2,), (2,)) pixels or None
        With ``optimize_center``: the centre is confined to the box lo <= c <= hi (bounds of
        the trust-region solve); ``center0`` must lie in it.
    tol : float
        The trust-region solve's xtol, ftol and gtol (relative).

    Returns
    -------
    dict: k (P,) normalised, center (2,) pixels, cost (robust mean cost per point,
    pixels^2), distances (N,) pixels, divided by the local magnification (about the
    distances in the distorted image), nfev, irls (reweighting rounds), success, message,
    weak (names of the parameters the lines do not determine: empty when all are),
    center_std (2,) pixels (the centre's standard error from the Jacobian at the solution,
    s^2 (J^T J)^-1 with s^2 the residual variance; inf where singular, NaN without the
    centre), at_bound (the centre axes "x"/"y" that end on a face of ``center_box``), cov
    ((P + 2, P + 2) with the centre, else (P, P): the line-clustered covariance of
    (k', delta), normalised units), active_mask (the bounds active at the trust-region
    solution).
    """
    prob = _problem(points, offsets, center0, scale, exponents, kind, optimize_center,
                    zoom_grid)
    p = np.concatenate([np.asarray(k0, dtype=np.float64), np.zeros(prob.nc)])
    for _ in range(60):              # an infeasible start (e.g. a converted division model)
        if prob.feasible(p):         # is pulled towards the identity until it is invertible
            break
        p[:prob.nk] *= 0.5
    bounds = _bounds(prob, center0, scale, center_box)
    p, sol, nfev, rounds = _solve(prob, p, bounds, loss, f_scale_px / scale, max_nfev, tol)
    out = {"nfev": int(nfev), "irls": rounds, "success": bool(sol.success),
           "message": sol.message, "active_mask": sol.active_mask}
    out.update(_outcome(prob, p, center0, scale, center_box, loss, f_scale_px,
                        sol.active_mask))
    return out


def refine_polished(points, offsets, center0, scale, exponents, out, kind="polynomial",
                    optimize_center=False, zoom_grid=None, center_box=None):
    """:func:`refine`'s linear-loss result ``out`` (with the same arguments) polished
    (:func:`polish`): a new dict of the same keys at the polished parameters."""
    prob = _problem(points, offsets, center0, scale, exponents, kind, optimize_center,
                    zoom_grid)
    delta = (np.asarray(out["center"], dtype=np.float64) - center0) / scale
    p = np.concatenate([np.asarray(out["k"], dtype=np.float64), delta[:prob.nc]])
    q = polish(prob, p, _bounds(prob, center0, scale, center_box))
    new = dict(out)
    new.update(_outcome(prob, q, center0, scale, center_box, "linear", 1.0,
                        out["active_mask"]))
    return new


def _problem(points, offsets, center0, scale, exponents, kind, optimize_center, zoom_grid):
    """The _Projected problem in normalised units x' = (x - center0) / scale."""
    pts = (np.asarray(points, dtype=np.float64) - center0) / scale
    offsets = np.asarray(offsets, dtype=np.int64)
    zg = None if zoom_grid is None else (np.asarray(zoom_grid, dtype=np.float64) - center0) / scale
    return _Projected(pts, offsets, exponents, kind, optimize_center, zoom_grid=zg)


def _outcome(prob, p, center0, scale, center_box, loss, f_scale_px, active_mask):
    """refine()'s figures at parameters p (see its Returns)."""
    k, delta = prob.split(p)
    dist_px = prob.scaled_distances(p) * scale
    out = {"k": k.copy(), "center": np.asarray(center0, dtype=np.float64) + scale * delta,
           "cost": robust_cost(dist_px, loss, f_scale_px), "distances": dist_px}
    out.update(_diagnostics(prob, p, active_mask, center0, scale, center_box))
    return out


def _bounds(prob, center0, scale, center_box):
    """least_squares' bounds: the centre offset confined to ``center_box`` (normalised)."""
    if center_box is None or not prob.nc:
        return (-np.inf, np.inf)
    lo, hi = ((np.asarray(b, dtype=np.float64) - center0) / scale for b in center_box)
    if np.any(lo > 0) or np.any(hi < 0):
        raise ValueError(f"center_box: expected a box holding the start {center0}, got "
                         f"{center_box}")
    return (np.concatenate([np.full(prob.nk, -np.inf), lo]),
            np.concatenate([np.full(prob.nk, np.inf), hi]))


def _solve(prob, p, bounds, loss, fs, max_nfev, tol=1e-13):
    """The trust-region solve, iteratively reweighted for a robust loss (fs: its inlier scale,
    normalised). Returns (p, last solution, evaluations, rounds)."""
    nfev, rounds, sol = 0, 0, None
    if loss != "linear":
        # the first weights come from the start, so gross outliers never drive a round
        prob.set_weights(_WEIGHT[loss]((prob.scaled_distances(p) / fs) ** 2))
    for rounds in range(1, _IRLS_MAX + 1):
        sol = least_squares(prob.residuals, p, jac=prob.jacobian, method="trf", x_scale="jac",
                            bounds=bounds, xtol=tol, ftol=tol, gtol=tol,
                            max_nfev=max_nfev)
        nfev += sol.nfev
        step = np.max(np.abs(sol.x - p)) if rounds > 1 else np.inf
        p = sol.x
        if loss == "linear":
            break
        w_new = _WEIGHT[loss]((prob.scaled_distances(p) / fs) ** 2)
        change = np.max(np.abs(w_new - prob.w))
        prob.set_weights(w_new)
        if change <= 1e-6 or step <= 1e-12 * max(1.0, np.max(np.abs(p))):
            break
    return p, sol, nfev, rounds


def polish(prob, p, bounds=(-np.inf, np.inf), tol=POLISH_TOL):
    """Among the models whose source-pixel RMS is within ``tol`` (relative) of that of ``p``
    (the least-squares solution), the one straightest in undistorted units (the mean squared
    :meth:`_Projected.distances`, IPOL's measure at k_0 = 1), still invertible over the zoom
    grid and inside ``bounds``. Each of POLISH_ROUNDS rounds solves the problem on the
    Gauss-Newton models of both mean squares about the current point (SLSQP on 2-6 unknowns,
    the invertibility margin exact: it needs no points) and keeps the step, halved until it
    holds, where the true mean squares confirm it. Returns ``p`` where nothing is gained."""
    n = prob.pts.shape[0]
    d0 = prob.scaled_distances(p)
    cap = float(d0 @ d0) / n * (1.0 + tol) ** 2
    if not cap > 0:
        return p
    lo, hi = (np.broadcast_to(np.asarray(b, dtype=np.float64), p.shape) for b in bounds)
    floor = (0.5 * min(float(np.min(prob.margin(p))), 1e-9) if prob.zg is not None
             else None)
    best = p
    for _ in range(POLISH_ROUNDS):
        step = _polish_step(prob, best, cap, floor, lo, hi)
        if step is None:
            break
        best = step
    return best


def _polish_step(prob, p, cap, floor, lo, hi):
    """One round of :func:`polish` from p: the confirmed better point, or None."""
    n = prob.pts.shape[0]
    d, u, jd, ju = prob.evaluate(p)
    s0, u0 = float(d @ d) / n, float(u @ u) / n
    gs, gu = 2.0 * (jd.T @ d) / n, 2.0 * (ju.T @ u) / n
    hs, hu = 2.0 * (jd.T @ jd) / n, 2.0 * (ju.T @ ju) / n

    def s_model(x):
        return s0 + gs @ x + 0.5 * x @ hs @ x

    cons = [{"type": "ineq", "fun": lambda x: np.array([cap - s_model(x)]),
             "jac": lambda x: -(gs + hs @ x)[None, :]}]
    if floor is not None:
        m0, g = prob.margin(p, POLISH_SAMPLES, jacobian=True)
        c = m0 - floor
        cons.append({"type": "ineq", "fun": lambda x: c + g @ x, "jac": lambda x: g})
    with np.errstate(all="ignore"):
        sol = minimize(lambda x: (gu @ x + 0.5 * x @ hu @ x) / u0, np.zeros(p.size),
                       jac=lambda x: (gu + hu @ x) / u0, method="SLSQP",
                       bounds=Bounds(lo - p, hi - p), constraints=cons,
                       options={"maxiter": 50, "ftol": 1e-12})
    x = sol.x
    for _ in range(POLISH_HALVINGS):
        q = p + x
        if np.all(np.isfinite(q)) and prob.feasible(q) and np.all(q >= lo) and np.all(q <= hi):
            dq, uq = prob.distances(q, scaled=True), prob.distances(q)
            if float(dq @ dq) / n <= cap and float(uq @ uq) / n < u0 * (1.0 - 1e-12):
                return q
        x = 0.5 * x
    return None


def _diagnostics(prob, p, active_mask, center0, scale, center_box):
    """At the solution: the parameters the lines do not determine (weak), the centre's
    standard error and whether it ends on the box (at_bound), the line-clustered covariance."""
    k, delta = prob.split(p)
    # which parameters the lines determine: column-scaled Jacobian at the solution
    jac = prob.jacobian(p)
    norms = np.linalg.norm(jac, axis=0)
    names = ([f"k{int(e)}" for e in prob.e] + (["centre x", "centre y"] if prob.nc else []))
    weak = [nm for nm, c in zip(names, norms) if not c > 1e-9 * max(np.max(norms), 1e-300)]
    if not weak:
        sv = np.linalg.svd(jac / norms, compute_uv=False)
        if sv[-1] <= 1e-7 * sv[0]:
            weak = ["a combination of " + ", ".join(names)]
    center_std, at_bound = np.full(2, np.nan), []
    res = prob.residuals(p)
    cov = _line_clustered_covariance(jac, res, prob.offsets)
    if prob.nc:
        # standard errors: cov(p) = s^2 (J^T J)^-1, s^2 = sum r^2 / (N - P) (normalised units)
        dof = max(res.size - p.size, 1)
        try:
            cov_iid = np.linalg.inv(jac.T @ jac) * (float(res @ res) / dof)
            center_std = np.sqrt(np.abs(np.diag(cov_iid)[prob.nk:])) * scale
        except np.linalg.LinAlgError:
            center_std = np.full(2, np.inf)
        if center_box is not None:
            lo, hi = (np.asarray(b, dtype=np.float64) for b in center_box)
            c = np.asarray(center0, dtype=np.float64) + scale * delta
            tol = 1e-4 * np.maximum(hi - lo, 1e-9)
            at_bound = [ax for i, ax in enumerate("xy")
                        if c[i] - lo[i] <= tol[i] or hi[i] - c[i] <= tol[i]
                        or active_mask[prob.nk + i] != 0]
    return {"weak": weak, "center_std": center_std, "at_bound": at_bound, "cov": cov}


def _line_clustered_covariance(jac, res, offsets):
    """Covariance (P, P) of the parameters, robust to residuals correlated along a line
    (the sandwich A^-1 B A^-1, A = J^T J, B = sum over lines of (J_l^T r_l)(J_l^T r_l)^T,
    scaled by L / (L - 1)): a line that is not quite straight, or not straight at all, moves
    the model as one piece, whatever its number of points. inf where A is singular."""
    n_par = jac.shape[1]
    n_lines = offsets.size - 1
    g = np.add.reduceat(jac * res[:, None], offsets[:-1], axis=0)       # (L, P)
    try:
        a_inv = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return np.full((n_par, n_par), np.inf)
    b = g.T @ g * (n_lines / max(n_lines - 1, 1))
    return a_inv @ b @ a_inv


def distances_px(points, offsets, center, scale, exponents, k_norm, kind="polynomial"):
    """Point-to-line distances (N,) in pixels of the corrected points of the model with
    normalised coefficients ``k_norm`` about ``center`` (unweighted TLS line fits)."""
    pts = (np.asarray(points, dtype=np.float64) - center) / scale
    prob = _Projected(pts, np.asarray(offsets, dtype=np.int64), exponents, kind, False)
    return prob.distances(np.asarray(k_norm, dtype=np.float64)) * scale

"""Nonlinear refinement of all calibration parameters: minimise the reprojection error
sum_i sum_j |m_ij - Proj(M_j, A, delta, R_i, t_i)|^2 (seed note eq. 26; Zhang 1998 sec. 3.3)
with an analytic Jacobian, vectorised over views, by Levenberg-Marquardt on the normal
equations with the view blocks eliminated (lm.py); scipy.optimize.least_squares on the same
residuals and Jacobian is kept as a cross-check (``solve(method="scipy")``).

Host maths only. Parameters: the free intrinsics, the free distortion coefficients, then per
view a rotation vector and a translation (6 per view).
"""
import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from ..models.brown_conrady import distort_jacobian, distort_normalized
from .lm import levenberg_marquardt, normal_blocks, schur_inverse

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "skew")
#: distortion option -> indices of the free coefficients in (k1, k2, p1, p2, k3)
DISTORTIONS = {"k1k2": (0, 1), "k1k2p1p2": (0, 1, 2, 3), "k1k2p1p2k3": (0, 1, 2, 3, 4)}
#: Jacobians with more entries than this are handed to the sparse trust-region solver
DENSE_LIMIT = 4_000_000


def _skew3(v):
    """[v]_x for (N, 3) vectors: (N, 3, 3)."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return out


def rodrigues_many(rvecs):
    """Rotation matrices of (V, 3) rotation vectors: (V, 3, 3), R = I + sin t [k]_x +
    (1 - cos t) [k]_x^2 (series in t below 1e-5)."""
    v = np.asarray(rvecs, dtype=np.float64)
    t = np.linalg.norm(v, axis=1)
    small = t < 1e-5
    ts = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t * t / 6.0, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t * t / 24.0, (1.0 - np.cos(ts)) / ts ** 2)
    vx = _skew3(v)
    return np.eye(3) + a[:, None, None] * vx + b[:, None, None] * (vx @ vx)


def left_jacobians(rvecs):
    """:func:`left_jacobian` of (V, 3) rotation vectors: (V, 3, 3)."""
    v = np.asarray(rvecs, dtype=np.float64)
    t = np.linalg.norm(v, axis=1)
    small = t < 1e-5
    ts = np.where(small, 1.0, t)
    a = np.where(small, 0.5 - t * t / 24.0, (1 - np.cos(ts)) / ts ** 2)
    b = np.where(small, 1.0 / 6.0 - t * t / 120.0, (ts - np.sin(ts)) / ts ** 3)
    vx = _skew3(v)
    return np.eye(3) + a[:, None, None] * vx + b[:, None, None] * (vx @ vx)


def left_jacobian(rvec):
    """Left Jacobian of SO(3) at rotation vector v: R(v + e) = exp([J_l e]_x) R(v) + O(e^2);
    J_l = I + (1 - cos t)/t^2 [v]_x + (t - sin t)/t^3 [v]_x^2, t = |v|."""
    return left_jacobians(np.asarray(rvec, dtype=np.float64)[None])[0]


def distortion_derivatives(xy):
    """d x_d / d (k1, k2, p1, p2, k3) of :func:`distort_normalized` at normalised points
    xy (n, 2): (5, 2, n)."""
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    dd = np.empty((5, 2, len(xy)))
    dd[0] = x * r2, y * r2
    dd[1] = x * r2 ** 2, y * r2 ** 2
    dd[2] = 2 * x * y, r2 + 2 * y * y
    dd[3] = r2 + 2 * x * x, 2 * x * y
    dd[4] = x * r2 ** 3, y * r2 ** 3
    return dd


class Problem:
    """The least-squares problem of a planar calibration.

    Parameters
    ----------
    object_points : list of (N_i, 2) plane coordinates (Z = 0)
    image_points : list of (N_i, 2) pixels
    K0 : (3, 3) initial camera matrix; dist0 : (5,) initial distortion
    rvecs0, tvecs0 : (V, 3) initial extrinsics
    distortion : key of DISTORTIONS
    fix_skew, fix_principal_point, fix_aspect_ratio : bool
        Hold skew (at K0's), the principal point, or fx / fy at their initial values.
    """

    def __init__(self, object_points, image_points, K0, dist0, rvecs0, tvecs0,
                 distortion="k1k2p1p2k3", fix_skew=True, fix_principal_point=False,
                 fix_aspect_ratio=False):
        self.counts = np.array([len(p) for p in object_points])
        self.view = np.repeat(np.arange(len(self.counts)), self.counts)
        obj = np.concatenate([np.asarray(p, dtype=np.float64) for p in object_points])
        self.X = np.column_stack([obj, np.zeros(len(obj))])
        self.m = np.concatenate([np.asarray(p, dtype=np.float64) for p in image_points])
        self.n_views = len(self.counts)
        self.equal_counts = bool(np.all(self.counts == self.counts[0]))
        # intrinsics (fx, fy, cx, cy, skew) = base + M q, q the free ones
        base = np.array([K0[0, 0], K0[1, 1], K0[0, 2], K0[1, 2], K0[0, 1]])
        cols, names = [], []
        if fix_aspect_ratio:
            c = np.zeros(5)
            c[0], c[1] = K0[0, 0] / K0[1, 1], 1.0
            cols.append(c)
            names.append("fy")
        else:
            cols += [np.eye(5)[0], np.eye(5)[1]]
            names += ["fx", "fy"]
        if not fix_principal_point:
            cols += [np.eye(5)[2], np.eye(5)[3]]
            names += ["cx", "cy"]
        if not fix_skew:
            cols.append(np.eye(5)[4])
            names.append("skew")
        self.M = np.column_stack(cols)
        self.q0 = np.array([base[INTRINSIC_NAMES.index(n)] for n in names])
        self.base = base - self.M @ self.q0
        self.intrinsic_free = names
        self.dist_free = np.array(DISTORTIONS[distortion])
        self.dist_base = np.zeros(5)
        self.dist0 = np.asarray(dist0, dtype=np.float64)[self.dist_free]
        self.ng = len(self.q0) + len(self.dist_free)
        self.x0 = np.concatenate([self.q0, self.dist0,
                                  np.column_stack([rvecs0, tvecs0]).reshape(-1)])

    # -- parameter vector -------------------------------------------------------------------
    def unpack(self, x):
        """x -> (intrinsics (5,), dist (5,), rvecs (V, 3), tvecs (V, 3))."""
        nq = len(self.q0)
        intr = self.base + self.M @ x[:nq]
        dist = self.dist_base.copy()
        dist[self.dist_free] = x[nq:self.ng]
        ext = x[self.ng:].reshape(self.n_views, 6)
        return intr, dist, ext[:, :3], ext[:, 3:]

    def _forward(self, x):
        intr, dist, rvecs, tvecs = self.unpack(x)
        Rs = rodrigues_many(rvecs)
        if self.equal_counts:                   # views as blocks: one batched product
            Xv = self.X.reshape(self.n_views, -1, 3)
            RX = Xv @ Rs.transpose(0, 2, 1)
            Xc = (RX + tvecs[:, None, :]).reshape(-1, 3)
            RX = RX.reshape(-1, 3)
        else:
            RX = np.einsum("nij,nj->ni", Rs[self.view], self.X)
            Xc = RX + tvecs[self.view]
        xy = Xc[:, :2] / Xc[:, 2:3]
        xyd = distort_normalized(xy, dist)
        fx, fy, cx, cy, s = intr
        uv = np.column_stack([fx * xyd[:, 0] + s * xyd[:, 1] + cx, fy * xyd[:, 1] + cy])
        return intr, dist, rvecs, RX, Xc, xy, xyd, uv

    def residuals(self, x):
        """(2 N,) projected minus observed pixels, interleaved (u0, v0, u1, v1, ...)."""
        return (self._forward(x)[-1] - self.m).reshape(-1)

    def blocks(self, x, jacobian=True):
        """Residuals (n, 2) (projected minus observed) and, with ``jacobian``, their
        derivatives by the global parameters G (n, 2, ng) and by the own view's pose
        E (n, 2, 6) (rotation vector, translation).

        Chain rule per point: d uv/d xyd = [[fx, s], [0, fy]]; d xyd/d xy (distort_jacobian);
        d xy/d Xc = [[1/Z, 0, -X/Z^2], [0, 1/Z, -Y/Z^2]]; d Xc/d r = -[R X]_x J_l(r);
        d Xc/d t = I.
        """
        intr, dist, rvecs, RX, Xc, xy, xyd, uv = self._forward(x)
        r = uv - self.m
        if not jacobian:
            return r
        fx, fy, cx, cy, s = intr
        n = len(xy)
        G = np.empty((n, 2, self.ng))
        # global block: intrinsics (fx, fy, cx, cy, skew) through M, then distortion
        d_intr = np.zeros((n, 2, 5))
        d_intr[:, 0, 0] = xyd[:, 0]
        d_intr[:, 1, 1] = xyd[:, 1]
        d_intr[:, 0, 2] = 1.0
        d_intr[:, 1, 3] = 1.0
        d_intr[:, 0, 4] = xyd[:, 1]
        nq = self.M.shape[1]
        G[:, :, :nq] = (d_intr.reshape(2 * n, 5) @ self.M).reshape(n, 2, nq)
        dd = distortion_derivatives(xy)[self.dist_free]
        G[:, 0, nq:] = (fx * dd[:, 0] + s * dd[:, 1]).T         # [[fx, s], [0, fy]] d xyd
        G[:, 1, nq:] = (fy * dd[:, 1]).T
        # view block: d uv / d Xc = A2 (d xyd / d xy) (d xy / d Xc), element by element
        Jd = distort_jacobian(xy, dist)                         # (n, 2, 2)
        a0 = fx * Jd[:, 0, 0] + s * Jd[:, 1, 0]
        a1 = fx * Jd[:, 0, 1] + s * Jd[:, 1, 1]
        iz = 1.0 / Xc[:, 2]
        E = np.empty((n, 2, 6))
        for row, (u0, u1) in enumerate(((a0, a1), (fy * Jd[:, 1, 0], fy * Jd[:, 1, 1]))):
            E[:, row, 3] = u0 * iz
            E[:, row, 4] = u1 * iz
            E[:, row, 5] = -(u0 * xy[:, 0] + u1 * xy[:, 1]) * iz
        # d uv / d r = -(d uv / d Xc) [R X]_x J_l(r); a^T [p]_x = (a x p)^T
        a, p = E[:, :, 3:], RX[:, None, :]
        JRX = np.empty((n, 2, 3))                               # -(a x p), (n, 2, 3)
        JRX[..., 0] = a[..., 2] * p[..., 1] - a[..., 1] * p[..., 2]
        JRX[..., 1] = a[..., 0] * p[..., 2] - a[..., 2] * p[..., 0]
        JRX[..., 2] = a[..., 1] * p[..., 0] - a[..., 0] * p[..., 1]
        Jl = left_jacobians(rvecs)
        if self.equal_counts:                                   # views as blocks: batched
            E[:, :, :3] = (JRX.reshape(self.n_views, -1, 3) @ Jl).reshape(n, 2, 3)
        else:
            E[:, :, :3] = np.einsum("nik,nkl->nil", JRX, Jl[self.view])
        return r, G, E

    def jacobian(self, x, sparse=True):
        """d residuals / d x: (2 N, n_params), CSR when ``sparse`` else dense."""
        _, G, Gv = self.blocks(x)
        n = len(G)
        rows = np.arange(2 * n)
        if not sparse:
            J = np.zeros((2 * n, self.ng + 6 * self.n_views))
            J[:, :self.ng] = G.reshape(2 * n, -1)
            cols = self.ng + 6 * np.repeat(self.view, 2)[:, None] + np.arange(6)
            J[rows[:, None], cols] = Gv.reshape(2 * n, 6)
            return J
        ng = self.ng
        data = np.concatenate([G.reshape(2 * n, ng), Gv.reshape(2 * n, 6)], axis=1)
        cols = np.concatenate([np.broadcast_to(np.arange(ng), (2 * n, ng)),
                               ng + 6 * np.repeat(self.view, 2)[:, None] + np.arange(6)],
                              axis=1)
        return sp.csr_matrix((data.reshape(-1), cols.reshape(-1),
                              np.arange(0, (ng + 6) * 2 * n + 1, ng + 6)),
                             shape=(2 * n, ng + 6 * self.n_views))

    @property
    def starts(self):
        """(V,) index of each view's first point."""
        return np.concatenate([[0], np.cumsum(self.counts)[:-1]])

    def solve(self, max_nfev=2000, method="schur"):
        """Minimise; returns an object with ``x``, ``fun`` (residuals) and ``nfev``.

        "schur": Levenberg-Marquardt on the normal equations with the view blocks eliminated
        (:func:`gpudist.calib.lm.levenberg_marquardt`); "scipy": scipy's least_squares (dense
        MINPACK LM when the Jacobian is small, else the sparse trust-region solver with LSMR).
        """
        if method == "schur":
            return levenberg_marquardt(self.blocks, self.x0, self.ng, self.starts,
                                       max_iter=max_nfev)
        size = 2 * len(self.m) * len(self.x0)
        if size <= DENSE_LIMIT:
            return least_squares(self.residuals, self.x0,
                                 jac=lambda x: self.jacobian(x, sparse=False), method="lm",
                                 x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                 max_nfev=max_nfev)
        # LSMR solved tightly: loose inner solves stall the outer iteration under noise
        return least_squares(self.residuals, self.x0, jac=self.jacobian, method="trf",
                             tr_solver="lsmr", x_scale="jac", xtol=1e-15, ftol=1e-15,
                             gtol=1e-15, max_nfev=max_nfev,
                             tr_options={"atol": 1e-14, "btol": 1e-14,
                                         "maxiter": 10 * len(self.x0)})

    def covariance(self, x):
        """Covariance of the free parameters: sigma^2 (J^T J)^-1 with sigma^2 the residual
        variance (sum r^2 / (2 N - n_params)); (n_params, n_params), by blocks
        (:func:`gpudist.calib.lm.schur_inverse`)."""
        r, G, E = self.blocks(x)
        U, W, Vb, _, _ = normal_blocks(r, G, E, self.starts)
        dof = max(r.size - x.size, 1)
        sigma2 = float(np.sum(r * r)) / dof
        return sigma2 * schur_inverse(U, W, Vb)

"""Nonlinear refinement of all calibration parameters: minimise the reprojection error
sum_i sum_j |m_ij - Proj(M_j, A, delta, R_i, t_i)|^2 (seed note eq. 26; Zhang 1998 sec. 3.3)
with an analytic Jacobian, vectorised over views, by Levenberg-Marquardt on the normal
equations with the view blocks eliminated (lm.py); scipy.optimize.least_squares on the same
residuals and Jacobian is kept as a cross-check (``solve(method="scipy")``).

Host maths only. Parameters: the free intrinsics, the free distortion coefficients, then per
view a rotation vector and a translation (6 per view).
"""
from dataclasses import replace

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from .lm import levenberg_marquardt, schur_inverse_blocks
from .reprojection import PaddedViews, evaluate, normal_equations

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "skew")
#: distortion option -> indices of the free coefficients in (k1, k2, p1, p2, k3)
DISTORTIONS = {"k1k2": (0, 1), "k1k2p1p2": (0, 1, 2, 3), "k1k2p1p2k3": (0, 1, 2, 3, 4)}
#: Jacobians with more entries than this are handed to the sparse trust-region solver
DENSE_LIMIT = 4_000_000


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
        self.padded = PaddedViews(object_points, image_points)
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

    def evaluate(self, x, jacobian=True):
        """:func:`gpudist.calib.reprojection.evaluate` at x: the residuals (V, 2, N), or the
        augmented Jacobian (V, P, 2, N) (padded layout)."""
        intr, dist, rvecs, tvecs = self.unpack(x)
        return evaluate(self.padded, intr, dist, rvecs, tvecs, self.M, self.dist_free,
                        jacobian)

    def residuals(self, x):
        """(2 N,) projected minus observed pixels, interleaved (u0, v0, u1, v1, ...)."""
        return self.padded.unpad(self.evaluate(x, False)).reshape(-1)

    def normal(self, x, jacobian=True):
        """The normal equations at x (:func:`gpudist.calib.reprojection.normal_equations`):
        (r (V, 2, N), cost, U, W, Vb, g, e); without ``jacobian``, (r, cost)."""
        if not jacobian:
            r = self.evaluate(x, False)
            return r, float(np.vdot(r, r))
        J = self.evaluate(x)
        return (J[:, -1],) + normal_equations(J, self.ng)

    def blocks(self, x, jacobian=True):
        """Residuals (n, 2) (projected minus observed) and, with ``jacobian``, their
        derivatives by the global parameters G (n, 2, ng) and by the own view's pose
        E (n, 2, 6) (rotation vector, translation); points grouped by view.

        Chain rule per point: d uv/d xyd = [[fx, s], [0, fy]]; d xyd/d xy (distort_jacobian);
        d xy/d Xc = [[1/Z, 0, -X/Z^2], [0, 1/Z, -Y/Z^2]]; d Xc/d r = -[R X]_x J_l(r);
        d Xc/d t = I.
        """
        if not jacobian:
            return self.padded.unpad(self.evaluate(x, False))
        J = self.padded.unpad(self.evaluate(x)).transpose(0, 2, 1)         # (n, 2, P)
        return J[..., -1], J[..., :self.ng], J[..., self.ng:-1]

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
            res = levenberg_marquardt(self.normal, self.x0, self.ng, max_iter=max_nfev)
            return replace(res, fun=self.padded.unpad(res.fun).reshape(-1))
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

    def covariance(self, x, normal=None):
        """Covariance of the free parameters: sigma^2 (J^T J)^-1 with sigma^2 the residual
        variance (sum r^2 / (2 N - n_params)); (n_params, n_params), by blocks
        (:func:`gpudist.calib.lm.schur_inverse`)."""
        sigma2, inv = self.covariance_blocks(x, normal)
        return sigma2 * inv.dense()

    def covariance_blocks(self, x, normal=None):
        """(sigma^2, :class:`gpudist.calib.lm.BlockInverse` of J^T J) at x, from ``normal``
        (:meth:`normal`'s tuple at x) when given."""
        r, cost, U, W, Vb, _, _ = self.normal(x) if normal is None else normal
        dof = max(2 * int(self.counts.sum()) - x.size, 1)
        return cost / dof, schur_inverse_blocks(U, W, Vb)

"""The reprojection residuals of every view of a planar target at once, their Jacobian and the
blocks of the normal equations, in one padded (V, N) layout (views as rows, points as columns).

Host maths only. The model is OpenCV's pinhole camera with k1, k2, p1, p2, k3 (seed note
eqs. 5-6): X_c = R(r) X + t, (x, y) = X_c[:2] / Z_c, x_d = x L + 2 p1 x y + p2 (r^2 + 2 x^2),
y_d = y L + p1 (r^2 + 2 y^2) + 2 p2 x y, L = 1 + k1 r^2 + k2 r^4 + k3 r^6, then
u = fx x_d + s y_d + cx, v = fy y_d + cy. Views with fewer points than the largest are padded
with copies of their first point, and the padding is weighted 0.
"""
import numpy as np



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


class PaddedViews:
    """Target points and observations of V views in a (V, N) layout.

    Parameters
    ----------
    object_points : sequence of V (N_i, 2) plane coordinates (Z = 0)
    image_points : sequence of V (N_i, 2) pixels
    """

    def __init__(self, object_points, image_points):
        self.counts = np.array([len(p) for p in object_points])
        n_views, n = len(self.counts), int(self.counts.max())
        self.mask = np.arange(n)[None, :] < self.counts[:, None]           # (V, N)
        self.ragged = not bool(self.mask.all())
        # padding repeats the view's first point: finite, and weighted 0
        take = np.where(self.mask, np.arange(n)[None, :], 0)
        self.X = np.stack([np.asarray(p, dtype=np.float64)[t]
                           for p, t in zip(object_points, take)])           # (V, N, 2)
        m = np.stack([np.asarray(p, dtype=np.float64)[t]
                      for p, t in zip(image_points, take)])
        self.m = m.transpose(0, 2, 1).copy()                                # (V, 2, N)
        self.shape = (n_views, n)

    def unpad(self, a):
        """The (V, ..., N) array ``a`` as (n, ...) rows of the valid points, grouped by view."""
        moved = np.moveaxis(a, -1, 1)                                       # (V, N, ...)
        return moved[self.mask]


def _rotation_columns(a, RX, Jl):
    """d (u or v) / d r = -(d (u or v) / d X_c) [R X]_x J_l(r): a (V, 3, N) the derivative by
    X_c of one pixel coordinate, RX (V, 3, N); returns (V, 3, N). a^T [p]_x = (p x a)^T."""
    return Jl.transpose(0, 2, 1) @ np.cross(RX, a, axis=1)


def evaluate(views, intr, dist, rvecs, tvecs, M, dist_free, jacobian=True):
    """Residuals, and the Jacobian with the residuals as its last column.

    Parameters
    ----------
    views : PaddedViews
    intr : (5,) fx, fy, cx, cy, skew; dist : (5,) k1, k2, p1, p2, k3
    rvecs, tvecs : (V, 3) poses
    M : (5, nq) free intrinsics -> (fx, fy, cx, cy, skew) (:class:`gpudist.calib.refine.Problem`)
    dist_free : indices of the free coefficients in (k1, k2, p1, p2, k3)

    Returns
    -------
    r : (V, 2, N) projected minus observed pixels (0 on padding), without ``jacobian``;
    else J : (V, P, 2, N), P = nq + len(dist_free) + 6 + 1: columns the free intrinsics, the
    free distortion coefficients, the view's rotation vector and translation, then r.
    """
    fx, fy, cx, cy, s = intr
    k1, k2, p1, p2, k3 = dist
    R = rodrigues_many(rvecs)
    RX = R[:, :, :2] @ views.X.transpose(0, 2, 1)                          # (V, 3, N)
    Xc = RX + tvecs[:, :, None]
    iz = 1.0 / Xc[:, 2]
    x, y = Xc[:, 0] * iz, Xc[:, 1] * iz
    xx, yy, xy2 = x * x, y * y, 2.0 * x * y
    r2 = xx + yy
    L = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    tx, ty = r2 + 2.0 * xx, r2 + 2.0 * yy
    xd = x * L + p1 * xy2 + p2 * tx
    yd = y * L + p1 * ty + p2 * xy2
    nq, nd = M.shape[1], len(dist_free)
    ng = nq + nd
    J = np.empty((views.shape[0], ng + 7, 2, views.shape[1]))
    J[:, -1, 0] = fx * xd + s * yd + cx - views.m[:, 0]
    J[:, -1, 1] = fy * yd + cy - views.m[:, 1]
    if not jacobian:
        r = J[:, -1]
        return r * views.mask[:, None, :] if views.ragged else r
    # intrinsics: d u / d (fx, cx, skew) = (x_d, 1, y_d), d v / d (fy, cy) = (y_d, 1), via M
    for c in range(nq):
        mf, mfy, mcx, mcy, ms = M[:, c]
        J[:, c, 0] = mf * xd + ms * yd + mcx
        J[:, c, 1] = mfy * yd + mcy
    # distortion: [[fx, s], [0, fy]] d (x_d, y_d) / d k (seed eqs. 5-6)
    ax, ay = fx * x + s * y, fy * y
    per = {0: (ax * r2, ay * r2), 1: (ax * r2 * r2, ay * r2 * r2),
           2: (fx * xy2 + s * ty, fy * ty), 3: (fx * tx + s * xy2, fy * xy2),
           4: (ax * r2 ** 3, ay * r2 ** 3)}
    for c, k in enumerate(dist_free):
        J[:, nq + c, 0], J[:, nq + c, 1] = per[int(k)]
    # pose: d (u, v) / d X_c = [[fx, s], [0, fy]] (d x_d / d x) [[1/Z, 0, -x/Z], [0, 1/Z, -y/Z]]
    dL = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))
    j00 = L + xx * dL + 2.0 * p1 * y + 6.0 * p2 * x
    j01 = 0.5 * xy2 * dL + 2.0 * p1 * x + 2.0 * p2 * y                 # = d y_d / d x
    j11 = L + yy * dL + 6.0 * p1 * y + 2.0 * p2 * x
    Jl = left_jacobians(rvecs)
    for row, (d0, d1) in enumerate((((fx * j00 + s * j01), (fx * j01 + s * j11)),
                                    (fy * j01, fy * j11))):
        t = J[:, ng + 3:ng + 6, row]
        t[:, 0] = d0 * iz
        t[:, 1] = d1 * iz
        t[:, 2] = -(t[:, 0] * x + t[:, 1] * y)
        J[:, ng:ng + 3, row] = _rotation_columns(t, RX, Jl)
    if views.ragged:
        J *= views.mask[:, None, None, :]
    return J


def normal_equations(J, ng):
    """The blocks of J^T J and J^T r from the augmented Jacobian of :func:`evaluate` (one
    batched product per view, [J r]^T [J r]).

    Returns
    -------
    cost = |r|^2, U (ng, ng), W (V, ng, 6), Vb (V, 6, 6), g (ng,), e (V, 6)
    """
    n_views, P = J.shape[:2]
    Jf = J.reshape(n_views, P, -1)
    A = Jf @ Jf.transpose(0, 2, 1)                                        # (V, P, P)
    return (float(A[:, -1, -1].sum()), A[:, :ng, :ng].sum(axis=0), A[:, :ng, ng:ng + 6],
            A[:, ng:ng + 6, ng:ng + 6], A[:, :ng, -1].sum(axis=0), A[:, ng:ng + 6, -1])

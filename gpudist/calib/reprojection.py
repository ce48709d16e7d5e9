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


def rotations(rvecs, jacobian=False):
    """Rotation matrices of (V, 3) rotation vectors, R = I + sin t/t [v]_x +
    (1 - cos t)/t^2 [v]_x^2, t = |v|, and with ``jacobian`` their left Jacobians
    J_l = I + (1 - cos t)/t^2 [v]_x + (t - sin t)/t^3 [v]_x^2, R(v + e) = exp([J_l e]_x) R(v)
    + O(e^2); series in t below 1e-5. Returns R (V, 3, 3) or (R, J_l)."""
    v = np.asarray(rvecs, dtype=np.float64)
    t = np.sqrt(np.einsum("vi,vi->v", v, v))
    small = t < 1e-5
    ts = np.where(small, 1.0, t)
    sin, cos, t2 = np.sin(ts), np.cos(ts), t * t
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - cos) / ts ** 2)
    vx = _skew3(v)
    vx2 = vx @ vx
    R = np.eye(3) + np.where(small, 1.0 - t2 / 6.0, sin / ts)[:, None, None] * vx + \
        b[:, None, None] * vx2
    if not jacobian:
        return R
    c = np.where(small, 1.0 / 6.0 - t2 / 120.0, (ts - sin) / ts ** 3)
    return R, np.eye(3) + b[:, None, None] * vx + c[:, None, None] * vx2


def rodrigues_many(rvecs):
    """Rotation matrices (V, 3, 3) of (V, 3) rotation vectors (:func:`rotations`)."""
    return rotations(rvecs)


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
        self.X = np.stack([np.asarray(p, dtype=np.float64)[t].T
                           for p, t in zip(object_points, take)])           # (V, 2, N)
        m = np.stack([np.asarray(p, dtype=np.float64)[t]
                      for p, t in zip(image_points, take)])
        self.m = m.transpose(0, 2, 1).copy()                                # (V, 2, N)
        self.shape = (n_views, n)

    def unpad(self, a):
        """The (V, ..., N) array ``a`` as (n, ...) rows of the valid points, grouped by view."""
        moved = np.moveaxis(a, -1, 1)                                       # (V, N, ...)
        return moved[self.mask]


def distort5(x, y, dist):
    """OpenCV's distortion with (k1, k2, p1, p2, k3) of normalised points x, y (arrays of one
    shape): (x_d, y_d, (r^2, L, 2 x y, r^2 + 2 x^2, r^2 + 2 y^2)) (module docstring)."""
    k1, k2, p1, p2, k3 = dist
    xy2 = 2.0 * x * y
    xx, yy = x * x, y * y
    r2 = xx + yy
    L = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    tx, ty = r2 + 2.0 * xx, r2 + 2.0 * yy
    return x * L + p1 * xy2 + p2 * tx, y * L + p1 * ty + p2 * xy2, (r2, L, xy2, tx, ty)


def distort5_jacobian(x, y, dist, r2, L):
    """d (x_d, y_d) / d (x, y) of :func:`distort5` given its r^2 and L: the entries
    (d x_d/d x, d x_d/d y = d y_d/d x, d y_d/d y)."""
    k1, k2, p1, p2, k3 = dist
    dL = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))                  # 2 dL / d r^2
    j01 = x * y * dL + 2.0 * (p1 * x + p2 * y)
    return (L + x * x * dL + 2.0 * p1 * y + 6.0 * p2 * x, j01,
            L + y * y * dL + 6.0 * p1 * y + 2.0 * p2 * x)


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
    R, Jl = rotations(rvecs, jacobian=True) if jacobian else (rotations(rvecs), None)
    RX = R[:, :, :2] @ views.X                                              # (V, 3, N)
    Xc = RX + tvecs[:, :, None]
    iz = 1.0 / Xc[:, 2]
    x, y = Xc[:, 0] * iz, Xc[:, 1] * iz
    xd, yd, (r2, L, xy2, tx, ty) = distort5(x, y, dist)
    nq, nd = M.shape[1], len(dist_free)
    ng = nq + nd
    J = np.empty((views.shape[0], ng + 7, 2, views.shape[1]))
    r = J[:, -1]
    np.subtract(fx * xd + s * yd + cx, views.m[:, 0], out=r[:, 0])
    np.subtract(fy * yd + cy, views.m[:, 1], out=r[:, 1])
    if views.ragged:
        r *= views.mask[:, None, :]
    if not jacobian:
        return r
    # intrinsics: d u / d (fx, cx, skew) = (x_d, 1, y_d), d v / d (fy, cy) = (y_d, 1), via M
    for c in range(nq):
        mf, mfy, mcx, mcy, ms = M[:, c]
        J[:, c, 0] = mf * xd + ms * yd + mcx
        J[:, c, 1] = mfy * yd + mcy
    # distortion: [[fx, s], [0, fy]] d (x_d, y_d) / d k (seed eqs. 5-6)
    ax, ay = fx * x + s * y, fy * y
    for c, k in enumerate(dist_free):
        if k in (0, 1, 4):                                  # k1, k2, k3: r^2, r^4, r^6
            w = r2 if k == 0 else r2 * r2 if k == 1 else r2 * r2 * r2
            np.multiply(ax, w, out=J[:, nq + c, 0])
            np.multiply(ay, w, out=J[:, nq + c, 1])
        elif k == 2:
            J[:, nq + c, 0] = fx * xy2 + s * ty
            np.multiply(fy, ty, out=J[:, nq + c, 1])
        else:
            J[:, nq + c, 0] = fx * tx + s * xy2
            np.multiply(fy, xy2, out=J[:, nq + c, 1])
    # pose: d (u, v) / d X_c = [[fx, s], [0, fy]] (d x_d / d x) [[1/Z, 0, -x/Z], [0, 1/Z, -y/Z]]
    j00, j01, j11 = distort5_jacobian(x, y, dist, r2, L)
    a = J[:, ng + 3:ng + 6]                                             # d / d t = d / d X_c
    np.multiply(fx * j00 + s * j01, iz, out=a[:, 0, 0])
    np.multiply(fx * j01 + s * j11, iz, out=a[:, 1, 0])
    np.multiply(fy * iz, j01, out=a[:, 0, 1])
    np.multiply(fy * iz, j11, out=a[:, 1, 1])
    a[:, 2] = -(a[:, 0] * x[:, None] + a[:, 1] * y[:, None])
    # rotation: d / d r = -(d / d X_c) [R X]_x J_l(r) = J_l^T (R X x d / d X_c) per row
    p = RX[:, :, None, :]
    c = J[:, ng:ng + 3]
    c[:, 0] = p[:, 1] * a[:, 2] - p[:, 2] * a[:, 1]
    c[:, 1] = p[:, 2] * a[:, 0] - p[:, 0] * a[:, 2]
    c[:, 2] = p[:, 0] * a[:, 1] - p[:, 1] * a[:, 0]
    n_views, n = views.shape
    c[:] = (Jl.transpose(0, 2, 1) @ c.reshape(n_views, 3, 2 * n)).reshape(n_views, 3, 2, n)
    if views.ragged:
        J[:, :-1] *= views.mask[:, None, None, :]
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

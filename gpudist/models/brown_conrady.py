"""Brown-Conrady distortion of normalised points, as OpenCV writes it: rational radial
part, tangential, thin prism, tilted sensor (seed note "Lens Distortion", eqs. 5-6, 15-18;
OpenCV calib3d's 14-coefficient model). Plain float64 numpy maths."""
import numpy as np

from .._checks import as_finite_vector

#: names of the distortion coefficients, in storage (OpenCV) order
DIST_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4",
              "tau_x", "tau_y")
#: the lengths OpenCV writes (and that ``CameraModel.dist`` takes): 5, 8 (rational),
#: 12 (thin prism), 14 (tilted sensor)
DIST_LENGTHS = (5, 8, 12, 14)


def as_dist(dist):
    """(14,) full coefficients and the stored length (the shortest of 5, 8, 12, 14 holding
    every non-zero one)."""
    d = as_finite_vector(() if dist is None else dist, "dist", min_length=0)
    if d.size not in (0, 1, 2, 4) + DIST_LENGTHS:
        raise ValueError(f"dist: expected 4, 5, 8, 12 or 14 values (OpenCV's order k1, k2, p1, "
                         f"p2, k3, k4, k5, k6, s1..s4, tau_x, tau_y), got {d.size} values "
                         f"{d.tolist()}")
    full = np.zeros(14)
    full[:d.size] = d
    nz = np.nonzero(full)[0]
    last = int(nz[-1]) + 1 if nz.size else 0
    return full, next(n for n in DIST_LENGTHS if n >= last)


def full_coefficients(dist):
    """(14,) float64 coefficients in OpenCV's order, the missing ones zero."""
    d = np.asarray(dist, dtype=np.float64).ravel()
    if d.size == 14:
        return d
    out = np.zeros(14)
    out[:d.size] = d
    return out


def tilt_matrix(tau_x, tau_y):
    """OpenCV's tilted-sensor matrix (computeTiltProjectionMatrix): R = R_y(tau_y) R_x(tau_x),
    then the projection back onto z = 1, [[R22, 0, -R02], [0, R22, -R12], [0, 0, 1]] R."""
    cx, sx, cy, sy = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    rx = np.array([[1, 0, 0], [0, cx, sx], [0, -sx, cx]])
    ry = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rxy = ry @ rx
    proj = np.array([[rxy[2, 2], 0, -rxy[0, 2]], [0, rxy[2, 2], -rxy[1, 2]], [0, 0, 1]])
    return proj @ rxy


def lens_terms(xy, d):
    """The radial factor L = (1 + k1 s + k2 s^2 + k3 s^3) / (1 + k4 s + k5 s^2 + k6 s^3),
    its derivative dL/ds (s = r^2) and the undistorted x, y, s."""
    x, y = xy[..., 0], xy[..., 1]
    s = x * x + y * y
    k1, k2, k3, k4, k5, k6 = d[0], d[1], d[4], d[5], d[6], d[7]
    num = 1.0 + s * (k1 + s * (k2 + s * k3))
    den = 1.0 + s * (k4 + s * (k5 + s * k6))
    dnum = k1 + s * (2.0 * k2 + 3.0 * k3 * s)
    dden = k4 + s * (2.0 * k5 + 3.0 * k6 * s)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = num / den
        dl = (dnum * den - num * dden) / (den * den)
    return x, y, s, lr, dl


def distort_normalized(xy, dist):
    """OpenCV's distortion of normalised points (seed eqs. 5-6 extended; calib3d's model).

    x'' = x L + 2 p1 x y + p2 (r^2 + 2 x^2) + s1 r^2 + s2 r^4,
    y'' = y L + p1 (r^2 + 2 y^2) + 2 p2 x y + s3 r^2 + s4 r^4,
    L = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6), then the tilted
    sensor: (x_d, y_d, 1) ~ :func:`tilt_matrix` (x'', y'', 1).

    Parameters
    ----------
    xy : (..., 2) float64, normalised undistorted points
    dist : 5 to 14 coefficients in OpenCV's order (missing ones zero)

    Returns
    -------
    (..., 2) float64, normalised distorted points.
    """
    d = full_coefficients(dist)
    p1, p2, s1, s2, s3, s4 = d[2], d[3], d[8], d[9], d[10], d[11]
    x, y, r2, lr, _ = lens_terms(xy, d)
    xd = x * lr + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + r2 * (s1 + s2 * r2)
    yd = y * lr + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + r2 * (s3 + s4 * r2)
    if d[12] or d[13]:
        H = tilt_matrix(d[12], d[13])
        w = H[2, 0] * xd + H[2, 1] * yd + H[2, 2]
        xd, yd = ((H[0, 0] * xd + H[0, 1] * yd + H[0, 2]) / w,
                  (H[1, 0] * xd + H[1, 1] * yd + H[1, 2]) / w)
    return np.stack([xd, yd], axis=-1)


def distort_jacobian(xy, dist):
    """d(x_d, y_d)/d(x, y) of :func:`distort_normalized`: (..., 2, 2)."""
    d = full_coefficients(dist)
    p1, p2, s1, s2, s3, s4 = d[2], d[3], d[8], d[9], d[10], d[11]
    x, y, r2, lr, dl = lens_terms(xy, d)
    px, py = s1 + 2.0 * s2 * r2, s3 + 2.0 * s4 * r2         # d(prism)/d(r^2)
    jac = np.empty(xy.shape[:-1] + (2, 2))
    jac[..., 0, 0] = lr + 2.0 * x * x * dl + 2.0 * p1 * y + 6.0 * p2 * x + 2.0 * x * px
    jac[..., 0, 1] = 2.0 * x * y * dl + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * y * px
    jac[..., 1, 0] = 2.0 * x * y * dl + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * x * py
    jac[..., 1, 1] = lr + 2.0 * y * y * dl + 6.0 * p1 * y + 2.0 * p2 * x + 2.0 * y * py
    if d[12] or d[13]:
        H = tilt_matrix(d[12], d[13])
        xd = x * lr + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + r2 * (s1 + s2 * r2)
        yd = y * lr + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + r2 * (s3 + s4 * r2)
        w = H[2, 0] * xd + H[2, 1] * yd + H[2, 2]
        u = (H[0, 0] * xd + H[0, 1] * yd + H[0, 2]) / w
        v = (H[1, 0] * xd + H[1, 1] * yd + H[1, 2]) / w
        hj = np.empty(jac.shape)                 # d(u, v)/d(x'', y'') of the homography
        hj[..., 0, 0] = (H[0, 0] - u * H[2, 0]) / w
        hj[..., 0, 1] = (H[0, 1] - u * H[2, 1]) / w
        hj[..., 1, 0] = (H[1, 0] - v * H[2, 0]) / w
        hj[..., 1, 1] = (H[1, 1] - v * H[2, 1]) / w
        jac = hj @ jac
    return jac


def _smallest_positive_root(coef):
    """The smallest positive real root of sum_i coef[i] s^i (inf when none): closed form up to
    degree 2 (the usual k1, k2 model: np.roots costs ~0.1-0.4 ms), np.roots beyond; a root
    counts as real when its imaginary part is within 1e-9 of max(1, |real part|)."""
    nz = np.flatnonzero(coef)
    if nz.size == 0 or nz[-1] == 0:
        return np.inf
    coef = coef[:nz[-1] + 1]
    if coef.size == 2:
        roots = np.array([-coef[0] / coef[1]])
    elif coef.size == 3:
        c, b, a = coef
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            re, im = -b / (2.0 * a), np.sqrt(-disc) / (2.0 * abs(a))
            roots = np.array([re]) if im <= 1e-9 * max(1.0, abs(re)) else np.array([])
        else:           # the stable pair: q = -(b + sign(b) sqrt(disc)) / 2, roots q/a, c/q
            qq = -0.5 * (b + np.copysign(np.sqrt(disc), b))
            roots = np.array([qq / a, c / qq]) if qq != 0.0 else np.array([0.0])
    else:
        roots = np.roots(coef[::-1])
        roots = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))].real
    roots = roots[roots > 0]
    return float(roots.min()) if roots.size else np.inf


def fold_radius2(dist):
    """r^2 of the first fold of the radial part: the smallest positive s = r^2 where
    d(r L)/dr = 0, i.e. N D + 2 s (N' D - N D') = 0 (L = N / D, the rational factor), or where
    D = 0 (a pole); inf when there is none. Beyond it the forward model is no longer one-to-one
    along a ray."""
    d = full_coefficients(dist)
    # coefficients in increasing powers of s, products by convolution (Polynomial objects
    # cost ~1 ms per model, the roots themselves ~50 us)
    n, den = np.array([1.0, d[0], d[1], d[4]]), np.array([1.0, d[5], d[6], d[7]])
    dn, dden = n[1:] * (1.0, 2.0, 3.0), den[1:] * (1.0, 2.0, 3.0)
    q = np.convolve(n, den)
    q[1:] += 2.0 * (np.convolve(dn, den) - np.convolve(n, dden))      # 2 s (N' D - N D')
    best = np.inf
    for coef in (q, den):
        best = min(best, _smallest_positive_root(coef))
    return best

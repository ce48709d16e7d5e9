"""Float64 twins of the map kernels: the radial inverse (kernels/radial_map.cl), the pinhole
and fisheye cameras (kernels/camera_map.cl, kernels/fisheye_map.cl) and lensfun models."""
import numpy as np

from ..models.radial import LAMBDA_MAX


def inverse_factor_roots(model, rhat):
    """lambda(rhat) by the roots of P(lambda) (batched companion-matrix eigenvalues): the
    positive real root nearest to 1 among 0 < lambda <= LAMBDA_MAX, NaN where none.

    polynomial: P(lambda) = 1 - sum_j k_j rhat^j lambda^(j+1)
    division:   P(lambda) = sum_j k_j rhat^j lambda^j - lambda
    """
    rh = np.abs(np.asarray(rhat, dtype=np.float64)).reshape(-1)
    k = model.coeffs
    n = k.size
    powers = rh[:, None] ** np.arange(n)[None, :]           # rhat^j
    if model.kind == "polynomial":
        # coefficients of lambda^0 .. lambda^n
        coef = np.zeros((rh.size, n + 1))
        coef[:, 0] = 1.0
        coef[:, 1:] = -k[None, :] * powers
    else:
        coef = np.zeros((rh.size, max(n, 2)))
        coef[:, :n] = k[None, :] * powers
        coef[:, 1] -= 1.0
    lam = np.full(rh.size, np.nan)
    # group by effective degree (trailing zero coefficients vanish at rhat = 0)
    nz = coef != 0
    degree = np.where(nz.any(axis=1), coef.shape[1] - 1 - np.argmax(nz[:, ::-1], axis=1), 0)
    for deg in np.unique(degree):
        idx = np.nonzero(degree == deg)[0]
        if deg == 0:
            continue
        c = coef[idx, :deg + 1]
        comp = np.zeros((idx.size, deg, deg))
        comp[:, 0, :] = -c[:, deg - 1::-1] / c[:, deg:deg + 1]
        if deg > 1:
            comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))
        cand = np.where(real & (roots.real > 0) & (roots.real <= LAMBDA_MAX), roots.real, np.nan)
        dist = np.abs(cand - 1.0)
        dist[np.isnan(dist)] = np.inf
        best = np.argmin(dist, axis=1)
        pick = cand[np.arange(idx.size), best]
        lam[idx] = pick
    return lam


def radial_map(model, out_size, origin=(0.0, 0.0), step=1.0):
    """(h, w, 2) float64 map of output grid ``origin + step * p`` through the radial model's
    inverse: map[y, x] = c + lambda (xhat - c); NaN where no source."""
    w, h = out_size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    xh = np.stack([origin[0] + step * xs, origin[1] + step * ys], axis=-1)
    d = xh - model.center
    rh = np.hypot(d[..., 0], d[..., 1])
    lam = inverse_factor_roots(model, rh).reshape(h, w)
    k0 = model.coeffs[0]
    centre = rh == 0
    lam[centre] = np.nan if k0 <= 0 else 0.0
    out = model.center + lam[..., None] * d
    return out


# -- camera models: the maps of the pinhole and fisheye cameras (kernels/camera_map.cl,
#    kernels/fisheye_map.cl) ----------------------------------------------------------------
def _output_rays(out_size, N, R):
    """Rays (h, w, 3) of the output grid: q = N^-1 (p, 1), in the camera frame R^T q, and
    the mask q_z > 0."""
    w, h = out_size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    q = np.stack([xs, ys, np.ones_like(xs)], axis=-1) @ np.linalg.inv(N).T
    rays = q if R is None else q @ np.asarray(R, dtype=np.float64)
    return rays, q[..., 2] > 0


def camera_map(model, out_size, new_camera_matrix=None, R=None):
    """(h, w, 2) float64 map of a CameraModel: output pixel p shows the ray (N R)^-1 (p, 1)
    (N the new camera matrix, K when None; R the rectification, identity when None); its
    source is K (d(x), 1), d OpenCV's 14-term distortion written out here (rational radial,
    tangential, thin prism, then the tilt homography). NaN where the ray's third coordinate is
    not positive or r^2 is at or beyond the first fold of the radial part (model.fold_radius2)."""
    N = model.K if new_camera_matrix is None else np.asarray(new_camera_matrix, np.float64)
    hom, _ = _output_rays(out_size, N, R)
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = hom[..., 0] / hom[..., 2], hom[..., 1] / hom[..., 2]
        k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, _, _ = model.dist_full
        r2 = x ** 2 + y ** 2
        radial = (1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3) / (1 + k4 * r2 + k5 * r2 ** 2
                                                               + k6 * r2 ** 3)
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x ** 2) + s1 * r2 + s2 * r2 ** 2
        yd = y * radial + p1 * (r2 + 2 * y ** 2) + 2 * p2 * x * y + s3 * r2 + s4 * r2 ** 2
        pts = np.stack([xd, yd, np.ones_like(xd)], axis=-1)
        if model.tilt is not None:
            pts = pts @ model.tilt.T
            pts = pts / pts[..., 2:3]
    src = pts @ model.K.T
    out = src[..., :2].copy()
    out[~((hom[..., 2] > 0) & (r2 < model.fold_radius2))] = np.nan
    return out


def fisheye_map(model, out_size, new_camera_matrix=None, R=None):
    """(h, w, 2) float64 map of a FisheyeModel: the ray X = R^T N^-1 (p, 1) of output pixel p,
    theta = atan2(|(X, Y)|, Z), theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8), source
    K (theta_d (X, Y) / |(X, Y)|, 1). NaN where N^-1 (p, 1) has a non-positive third
    coordinate or theta >= model.theta_max."""
    N = model.K if new_camera_matrix is None else np.asarray(new_camera_matrix, np.float64)
    rays, front = _output_rays(out_size, N, R)
    rxy = np.hypot(rays[..., 0], rays[..., 1])
    theta = np.arctan2(rxy, rays[..., 2])
    k1, k2, k3, k4 = model.D
    td = theta * (1 + k1 * theta ** 2 + k2 * theta ** 4 + k3 * theta ** 6 + k4 * theta ** 8)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(rxy > 0, td / rxy, 0.0)
    xd, yd = scale * rays[..., 0], scale * rays[..., 1]
    out = np.stack([xd, yd, np.ones_like(xd)], axis=-1) @ model.K.T
    out = out[..., :2].copy()
    out[~(front & (theta < model.theta_max))] = np.nan
    return out


def lensfun_map(model, out_size, origin=(0.0, 0.0), step=1.0):
    """(h, w, 2) float64 map of a LensfunModel: output pixel p shows q = origin + step p;
    source c + (q - c) f(|q - c| / scale) with lensfun's f (poly3 1 - k1 + k1 Ru^2, poly5
    1 + k1 Ru^2 + k2 Ru^4, ptlens a Ru^3 + b Ru^2 + c Ru + 1 - a - b - c) written out here;
    NaN at or beyond the fold (model.max_radius)."""
    w, h = out_size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    d = np.stack([xs, ys], axis=-1) * step + np.asarray(origin) - model.center
    ru = np.hypot(d[..., 0], d[..., 1]) / model.scale
    t = model.terms
    if model.kind == "poly3":
        f = 1 - t[0] + t[0] * ru ** 2
    elif model.kind == "poly5":
        f = 1 + t[0] * ru ** 2 + t[1] * ru ** 4
    else:
        f = t[0] * ru ** 3 + t[1] * ru ** 2 + t[2] * ru + 1 - t[0] - t[1] - t[2]
    out = model.center + d * f[..., None]
    out[ru * model.scale >= model.max_radius] = np.nan
    return out

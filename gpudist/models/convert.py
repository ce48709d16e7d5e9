"""Conversion between model families: a least-squares fit of one family to another over the
frame, with the largest displacement it leaves, in pixels. Plain float64 numpy.

Every source model gives, for a grid of distorted pixels p over the frame, its undistorted
ray: a pinhole model (CameraModel, FisheyeModel) its own ray, a model without a camera
matrix (RadialModel, LensfunModel) the ray K^-1 u of its undistorted pixel u through
K = [[f, 0, c_x], [0, f, c_y], [0, 0, 1]], f the half diagonal, c its centre. The target's
coefficients are then linear in the data (K kept):
  camera (k1, k2, p1, p2, k3):  d(x) - x = x (k1 r^2 + k2 r^4 + k3 r^6) + tangential terms
  fisheye (k1..k4):             x_d - theta n = sum_i k_i theta^(2i+1) n, n = (X, Y) / |(X, Y)|
  radial (polynomial, k0, k2, k4, k6 about the centre): u - c = L(r) (p - c)
The error is the distance, in pixels, between p and the target's image of the source's ray
(radial: between the two undistorted pixels), largest over a denser grid.
"""
from dataclasses import dataclass

import numpy as np

from .._checks import as_size, choice
from .camera import CameraModel
from .fisheye import FisheyeModel
from .pinhole import PinholeModel
from .radial import RadialModel

TARGETS = ("camera", "fisheye", "radial")


@dataclass(frozen=True)
class Conversion:
    """A converted model and the displacements it leaves over the frame (pixels)."""
    model: object
    max_error: float
    rms_error: float


def _grid(size, n):
    w, h = size
    nx, ny = n, max(2, round(n * h / w))
    xs, ys = np.meshgrid(np.linspace(0, w - 1, nx), np.linspace(0, h - 1, ny))
    return np.column_stack([xs.ravel(), ys.ravel()])


def _source(model, size):
    """(K of the rays, function pixels -> (rays (N, 3), valid (N,)))."""
    if isinstance(model, PinholeModel):
        def rays(p):
            r, ok = model.undistort_rays(model.to_normalized(p))
            return r, ok & (r[:, 2] > 0)
        return model.K, rays
    w, h = size
    c = np.asarray(getattr(model, "center"), dtype=np.float64)
    f = float(np.hypot(w - 1, h - 1) / 2)
    K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1]])

    def rays(p):
        u = model.undistort_points(p)
        r = np.column_stack([(u - c) / f, np.ones(len(u))])
        return r, np.isfinite(r).all(axis=1)
    return K, rays


def _design(to, rays, p, K):
    """(A, b) of the linear least-squares problem A k = b of target ``to``."""
    x = rays[:, :2] / rays[:, 2:3]
    xd = np.column_stack([(p[:, 0] - K[0, 2] - K[0, 1] * (p[:, 1] - K[1, 2]) / K[1, 1])
                          / K[0, 0], (p[:, 1] - K[1, 2]) / K[1, 1]])
    if to == "camera":
        r2 = np.sum(x * x, axis=1)
        X, Y = x[:, 0], x[:, 1]
        ax = np.column_stack([X * r2, X * r2 ** 2, 2 * X * Y, r2 + 2 * X * X, X * r2 ** 3])
        ay = np.column_stack([Y * r2, Y * r2 ** 2, r2 + 2 * Y * Y, 2 * X * Y, Y * r2 ** 3])
        return np.vstack([ax, ay]), np.concatenate([xd[:, 0] - X, xd[:, 1] - Y])
    rho = np.hypot(rays[:, 0], rays[:, 1])
    theta = np.arctan2(rho, rays[:, 2])
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(rho[:, None] > 0, rays[:, :2] / rho[:, None], 0.0)
    powers = np.column_stack([theta ** (2 * i + 3) for i in range(4)])
    A = np.vstack([powers * n[:, :1], powers * n[:, 1:]])
    return A, np.concatenate([xd[:, 0] - theta * n[:, 0], xd[:, 1] - theta * n[:, 1]])


def _fit_radial(rays, p, K, size):
    """RadialModel (polynomial, k0, k2, k4, k6) about K's principal point, fitting its
    undistorted pixels to u = K x of the source's rays."""
    u = np.column_stack([K[0, 0] * rays[:, 0] / rays[:, 2] + K[0, 2],
                         K[1, 1] * rays[:, 1] / rays[:, 2] + K[1, 2]])
    c = K[:2, 2]
    d = p - c
    scale = float(np.hypot(*size) / 2)            # radii in units of the half diagonal
    r = np.hypot(d[:, 0], d[:, 1]) / scale
    A = np.vstack([np.column_stack([d[:, i] * r ** j for j in (0, 2, 4, 6)]) for i in (0, 1)])
    b = np.concatenate([u[:, 0] - c[0], u[:, 1] - c[1]])
    k = np.linalg.lstsq(A, b, rcond=None)[0]
    coeffs = np.zeros(7)
    coeffs[[0, 2, 4, 6]] = k / scale ** np.array([0, 2, 4, 6])
    return RadialModel(c, coeffs, kind="polynomial", image_size=size), u


def convert(model, to, size=None, samples=48):
    """Fit a model of family ``to`` ("camera", "fisheye" or "radial") to ``model`` over a
    (w, h) frame (the model's image_size when None).

    Returns
    -------
    Conversion(model, max_error, rms_error): errors in pixels over a grid twice as dense as
    the fit's ``samples`` x (samples h / w) one, on the pixels where the source has a ray.

    Examples
    --------
    A narrow fisheye (52 degrees across the diagonal) is a Brown-Conrady camera to a fraction
    of a pixel; a 100-degree one is not (the fitted camera folds before the corners: inf):

    >>> fe = FisheyeModel([[1500, 0, 639.5], [0, 1500, 359.5], [0, 0, 1]], [0.02, -0.01, 0, 0])
    >>> res = convert(fe, "camera", size=(1280, 720))
    >>> res.max_error < 0.5
    True
    >>> wide = FisheyeModel([[600, 0, 639.5], [0, 600, 359.5], [0, 0, 1]], [0.02, -0.01, 0, 0])
    >>> convert(wide, "camera", size=(1280, 720)).max_error
    inf
    """
    choice(to, "to", TARGETS)
    size = as_size(size if size is not None else getattr(model, "image_size", None) or
                   (None, None), "size")
    K, rays_of = _source(model, size)
    p = _grid(size, samples)
    rays, ok = rays_of(p)
    if ok.sum() < 16:
        raise ValueError(f"model: expected a model with rays over the frame, got {ok.sum()} "
                         "valid samples")
    p, rays = p[ok], rays[ok]
    if to == "radial":
        target, _ = _fit_radial(rays, p, K, size)
    else:
        k = np.linalg.lstsq(*_design(to, rays, p, K), rcond=None)[0]
        target = (CameraModel(K, k, size) if to == "camera" else FisheyeModel(K, k, size))
    q = _grid(size, 2 * samples)
    rq, okq = rays_of(q)
    q, rq = q[okq], rq[okq]
    if to == "radial":
        u = np.column_stack([K[0, 0] * rq[:, 0] / rq[:, 2] + K[0, 2],
                             K[1, 1] * rq[:, 1] / rq[:, 2] + K[1, 2]])
        err = np.hypot(*(target.undistort_points(q) - u).T)
    else:
        err = np.hypot(*(target.to_pixels(target.distort_rays(rq)) - q).T)
    err = np.where(np.isfinite(err), err, np.inf)
    return Conversion(target, float(err.max()), float(np.sqrt(np.mean(err ** 2))))

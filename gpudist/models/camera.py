"""The pinhole camera with OpenCV's full distortion model (seed note "Lens Distortion", eqs. 5-6,
15-18; OpenCV calib3d's 14-coefficient model).

Intrinsics A = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]; distortion (k1, k2, p1, p2, k3, k4, k5,
k6, s1, s2, s3, s4, tau_x, tau_y) acting on normalised coordinates, in OpenCV's order and
meaning: rational radial part, tangential, thin prism, tilted sensor. Plain float64 numpy
maths, no OpenCL.
"""
import numbers

import numpy as np

from .._checks import as_finite_vector, as_points, as_size
from . import _json
from .brown_conrady import (DIST_NAMES, as_dist, distort_jacobian, distort_normalized, fold_radius2,
                            lens_terms, tilt_matrix)
from .pinhole import PinholeModel, as_camera_matrix
from .rotations import rodrigues

__all__ = ["CameraModel", "camera_frame"]


_NEWTON_MAX = 100
_BACKTRACK_MAX = 40


class CameraModel(PinholeModel, _json.JsonModel):
    """A pinhole camera with OpenCV's distortion model (4 to 14 coefficients).

    A pixel u of a 3-D point X (camera frame X_c = R X + t) is (seed eqs. 15-18)
    ``u = A d(x)``, x = (X_c,x / X_c,z, X_c,y / X_c,z), d = :func:`distort_normalized`.

    Parameters
    ----------
    K : (3, 3) float
        Camera matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], pixels.
    dist : sequence of 0, 2, 4, 5, 8, 12 or 14 floats, or None
        (k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tau_x, tau_y) in OpenCV's order;
        missing ones are zero (None: no distortion). :attr:`dist` keeps the shortest of
        OpenCV's lengths 5, 8, 12, 14 holding every non-zero coefficient.
    image_size : (w, h) or None
        Size of the images the camera was calibrated on, when known.

    Examples
    --------
    >>> cam = CameraModel([[800, 0, 320], [0, 800, 240], [0, 0, 1]], [-0.2, 0.05])
    >>> und = cam.undistort_points([[10.0, 20.0]])          # distorted px -> ideal px
    >>> np.allclose(cam.distort_points(und), [[10.0, 20.0]])
    True
    """

    def __init__(self, K, dist=(), image_size=None):
        self.K = as_camera_matrix(K)
        self.dist_full, n = as_dist(dist)
        self.dist = self.dist_full[:n].copy()
        self.image_size = None if image_size is None else as_size(image_size, "image_size")
        for arr in (self.K, self.dist, self.dist_full):
            arr.flags.writeable = False
        self._fold = fold_radius2(self.dist_full)
        tau = self.dist_full[12:]
        self._tilt = tilt_matrix(*tau) if tau.any() else None

    @property
    def fold_radius2(self):
        """Squared normalised radius of the first fold of the radial distortion (inf if none)."""
        return self._fold

    @property
    def tilt(self):
        """The tilted-sensor matrix (:func:`tilt_matrix`), None when tau_x = tau_y = 0."""
        return self._tilt

    @classmethod
    def from_opencv(cls, K, dist, image_size=None):
        """From OpenCV's ``cameraMatrix`` and ``distCoeffs`` (4, 5, 8, 12 or 14 values; None
        for none), of any shape ((5,), (1, 5), (5, 1))."""
        if dist is not None:
            try:
                dist = np.ravel(np.asarray(dist, dtype=np.float64))
            except (TypeError, ValueError):
                raise TypeError(f"dist: expected OpenCV's distCoeffs (numbers), got "
                                f"{dist!r}") from None
        return cls(K, dist, image_size)

    def to_opencv(self):
        """(K (3, 3), dist (5, 8, 12 or 14,)) as OpenCV takes them (OpenCV ignores K's skew)."""
        return self.K.copy(), self.dist.copy()

    # -- the model --------------------------------------------------------------------------
    def distort(self, xy):
        """Normalised undistorted (N, 2) -> normalised distorted (N, 2) (closed form)."""
        return distort_normalized(as_points(xy, "xy"), self.dist_full)

    def distort_rays(self, rays):
        """Rays (N, 3) -> normalised distorted points; NaN behind the camera (z <= 0) and at or
        beyond the first fold (r^2 >= :attr:`fold_radius2`)."""
        rays = np.asarray(rays, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = rays[:, :2] / rays[:, 2:3]
        out = distort_normalized(xy, self.dist_full)
        out[~((rays[:, 2] > 0) & (np.sum(xy * xy, axis=1) < self._fold))] = np.nan
        return out

    def undistort_rays(self, xy_d, tol=1e-10, max_iter=_NEWTON_MAX):
        """Normalised distorted (N, 2) -> rays (x, y, 1) (N, 3) and the converged flag."""
        xy, ok = self.undistort(xy_d, tol=tol, max_iter=max_iter)
        return np.column_stack([xy, np.ones(len(xy))]), ok

    def undistort(self, xy_d, tol=1e-10, max_iter=_NEWTON_MAX):
        """Normalised distorted (N, 2) -> normalised undistorted (N, 2), iteratively.

        Damped Newton on d(x) = x_d (2x2 analytic Jacobian, step halved until the residual
        decreases and the iterate stays inside the first fold, r^2 < :attr:`fold_radius2`)
        from the exact inverse of the tilt and of the radial part alone
        (:meth:`_radial_start`), per point until |d(x) - x_d| <= ``tol`` pixels (the
        normalised residual scaled by max(fx, fy)), or until no step decreases it. A point
        counts as converged only when it met the tolerance on the branch that holds the
        principal point (inside the fold, det J > 0).

        Returns
        -------
        xy : (N, 2) float64 (NaN where not converged)
        converged : (N,) bool
        """
        xd = as_points(xy_d, "xy_d")
        if isinstance(tol, bool) or not (isinstance(tol, numbers.Real) and 0 < tol < np.inf):
            raise ValueError(f"tol: expected a positive number of pixels, got {tol!r}")
        tol_n = float(tol) / max(self.fx, self.fy)
        x = self._radial_start(xd)
        res = distort_normalized(x, self.dist_full) - xd
        err = np.hypot(res[:, 0], res[:, 1])
        active = np.isfinite(err) & (err > tol_n)
        for _ in range(max_iter):
            idx = np.nonzero(active)[0]
            if idx.size == 0:
                break
            x[idx], res[idx], err[idx], stuck = self._newton_step(x[idx], res[idx], err[idx],
                                                                 xd[idx])
            active[idx] = (err[idx] > tol_n) & ~stuck
        r2 = np.sum(x * x, axis=1)
        det = np.linalg.det(distort_jacobian(x, self.dist_full))
        converged = np.isfinite(err) & (err <= tol_n) & (r2 < self._fold) & (det > 0)
        x[~converged] = np.nan
        return x, converged

    def _newton_step(self, xi, ri, ei, xd):
        """One damped Newton step of :meth:`undistort` on the active points: (x, residual,
        |residual|, stuck) with stuck where no step decreased the residual."""
        jac = distort_jacobian(xi, self.dist_full)
        det = jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -np.stack([jac[:, 1, 1] * ri[:, 0] - jac[:, 0, 1] * ri[:, 1],
                              -jac[:, 1, 0] * ri[:, 0] + jac[:, 0, 0] * ri[:, 1]],
                             axis=1) / det[:, None]
        step[~np.isfinite(step)] = 0.0
        lam = np.ones(len(xi))
        pending = np.ones(len(xi), dtype=bool)
        xn, rn, en = xi.copy(), ri.copy(), ei.copy()
        for _ in range(_BACKTRACK_MAX):              # damping: halve until |r| decreases
            p = np.nonzero(pending)[0]
            if p.size == 0:
                break
            trial = xi[p] + lam[p, None] * step[p]
            rt = distort_normalized(trial, self.dist_full) - xd[p]
            et = np.hypot(rt[:, 0], rt[:, 1])
            # iterates stay inside the first fold, on the principal point's branch
            ok = (et < ei[p]) & (np.sum(trial * trial, axis=1) < self._fold)
            xn[p[ok]], rn[p[ok]], en[p[ok]] = trial[ok], rt[ok], et[ok]
            pending[p[ok]] = False
            lam[p[~ok]] *= 0.5
        return xn, rn, en, pending

    def _radial_start(self, xd):
        """Start of the Newton iteration: the tilt undone exactly (a homography), then the
        point scaled to the root r of r L(r^2) = |x''| on the first monotone piece
        (0, sqrt(fold)), by bracketed Newton-bisection (the inverse without the tangential and
        prism terms); just inside the fold where |x''| is beyond its peak."""
        if self._tilt is not None:
            hom = np.column_stack([xd, np.ones(len(xd))]) @ np.linalg.inv(self._tilt).T
            xd = hom[:, :2] / hom[:, 2:3]
        rho = np.hypot(xd[:, 0], xd[:, 1])
        d = self.dist_full

        def g(r):                                    # r L(r^2) and its derivative
            _, _, s, lr, dl = lens_terms(np.stack([r, np.zeros_like(r)], axis=-1), d)
            return r * lr, lr + 2.0 * s * dl

        if np.isfinite(self._fold):
            hi = np.full(rho.shape, np.sqrt(self._fold) * (1 - 1e-9))
        else:
            hi = np.maximum(rho, 1e-300)
            for _ in range(64):
                short = g(hi)[0] < rho
                if not short.any():
                    break
                hi[short] *= 2.0
        lo = np.zeros(rho.shape)
        r = np.minimum(rho, hi)
        for _ in range(60):
            f, df = g(r)
            f -= rho
            lo = np.where(f < 0, r, lo)
            hi = np.where(f < 0, hi, r)
            with np.errstate(divide="ignore", invalid="ignore"):
                rn = r - f / df
            rn = np.where(np.isfinite(rn) & (rn > lo) & (rn < hi), rn, 0.5 * (lo + hi))
            done = np.abs(rn - r) <= 1e-15 * np.maximum(rn, 1e-300)
            r = rn
            if done.all():
                break
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(rho > 0, r / rho, 1.0)
        return xd * scale[:, None]

    def project(self, object_points, R=None, t=None):
        """Pixels of 3-D points (seed eqs. 15-18): u = A d(pi(R X + t)).

        Parameters
        ----------
        object_points : (N, 3) float, or (N, 2) for points on the plane Z = 0
        R : (3, 3) rotation matrix or (3,) rotation vector; identity when None
        t : (3,) translation; zero when None

        Returns
        -------
        (N, 2) float64 pixels.
        """
        Xc = camera_frame(object_points, R, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = Xc[:, :2] / Xc[:, 2:3]
        return self.to_pixels(distort_normalized(xy, self.dist_full))

    def rescaled(self, size):
        """The same lens for images resized to ``size`` (same aspect ratio): K scaled about
        the pixel-edge origin (u' = s (u + 0.5) - 0.5), the distortion unchanged (it acts on
        normalised coordinates)."""
        return CameraModel(self.rescaled_matrix(size), self.dist, as_size(size))

    # -- persistence and comparison ---------------------------------------------------------
    def to_dict(self):
        return {"type": "CameraModel", "K": self.K.tolist(),
                "dist": dict(zip(DIST_NAMES, self.dist.tolist())),
                "image_size": None if self.image_size is None else list(self.image_size)}

    @classmethod
    def from_dict(cls, data):
        data = _json.check_description(data, "CameraModel", ("K", "dist"))
        dist = _json.named_values(data["dist"], DIST_NAMES, "dist")
        return cls(data["K"], dist, data.get("image_size"))


def camera_frame(object_points, R=None, t=None):
    """X_c = R X + t of (N, 3) points, or (N, 2) points on the plane Z = 0; R a (3, 3) matrix
    or a (3,) rotation vector (identity when None), t (3,) (zero when None)."""
    try:
        X = np.array(object_points, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"object_points: expected an (N, 3) or (N, 2) array of numbers, "
                        f"got {type(object_points).__name__}") from None
    if X.ndim != 2 or X.shape[1] not in (2, 3):
        raise ValueError(f"object_points: expected shape (N, 3) or (N, 2), got {X.shape}")
    if X.shape[1] == 2:
        X = np.column_stack([X, np.zeros(len(X))])
    if R is None:
        R = np.eye(3)
    R = np.asarray(R, dtype=np.float64)
    if R.shape == (3,):
        R = rodrigues(R)
    elif R.shape != (3, 3):
        raise ValueError(f"R: expected a (3, 3) rotation matrix or a (3,) rotation vector, "
                         f"got shape {R.shape}")
    t = np.zeros(3) if t is None else as_finite_vector(t, "t", length=3)
    return X @ R.T + t

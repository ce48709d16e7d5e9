"""The seed's radial distortion model (Alvarez, Gomez, Sendra, IPOL) and its inverse.

Polynomial kind: undistorted = c + L(r) (x - c); division kind: c + (x - c) / L(r);
L(r) = sum_j k_j r^j, r = |x - c| the distorted radius in pixels.
"""
import numpy as np

from .._checks import as_finite_vector, as_points, as_size, choice, uniform_scale
from . import _json

KINDS = ("polynomial", "division")

#: Roots of the inverse are sought in 0 < lambda <= LAMBDA_MAX: a distorted point more than
#: LAMBDA_MAX times farther from the centre than its undistorted point counts as no source.
LAMBDA_MAX = 1e3

_NEWTON_MAX = 200


def _polyval(x, c):
    """sum_j c_j x^j for 1-D coefficients ``c``: numpy's polyval's Horner steps in its order
    (the same values) without its argument handling, which costs more than the sum on the
    few radii of the inverse's Newton steps."""
    out = c[-1] + x * 0
    for i in range(2, c.size + 1):
        out = c[-i] + out * x
    return out


class RadialModel(_json.JsonModel):
    """Radial lens distortion about a centre.

    Parameters
    ----------
    center : (2,) float
        Distortion centre c = (cx, cy), pixels.
    coeffs : (N + 1,) float
        k_0 .. k_N of L(r) = sum_j k_j r^j, r in pixels (k_0 is 1 for a model normalised to
        the centre).
    kind : {"polynomial", "division"}
        ``"polynomial"``: undistorted = c + L(r)(x - c) (the seed's model);
        ``"division"``: undistorted = c + (x - c) / L(r).
    image_size : (w, h) or None
        Size of the images the model was estimated on, when known.

    Examples
    --------
    >>> m = RadialModel(center=(320, 240), coeffs=[1, 0, 1e-7])
    >>> m.distort_points(m.undistort_points([[10.0, 20.0]]))  # doctest: +SKIP
    array([[10., 20.]])
    """

    def __init__(self, center, coeffs, kind="polynomial", image_size=None):
        # + 0.0 turns -0.0 into 0.0: equal models hash equal
        self.center = as_finite_vector(center, "center", length=2) + 0.0
        coeffs = as_finite_vector(coeffs, "coeffs", min_length=1) + 0.0
        if not np.any(coeffs):
            raise ValueError(f"coeffs: expected at least one non-zero coefficient, got "
                             f"{coeffs.tolist()}")
        self.coeffs = np.trim_zeros(coeffs, "b")
        self.kind = choice(kind, "kind", KINDS)
        self.image_size = None if image_size is None else as_size(image_size, "image_size")
        if self.kind == "division" and self.coeffs[0] == 0.0:
            raise ValueError("coeffs: the division model needs k_0 != 0 (L(0) = k_0 is a "
                             "divisor), got k_0 = 0")
        self.center.flags.writeable = False
        self.coeffs.flags.writeable = False
        self._intervals = None
        self._dk = None

    # -- the model --------------------------------------------------------------------------
    def factor(self, r):
        """L(r) = sum_j k_j r^j for distorted radii ``r`` (pixels)."""
        return _polyval(np.asarray(r, dtype=np.float64), self.coeffs)

    def undistorted_radius(self, rho):
        """g(rho): the undistorted radius of distorted radius ``rho``: rho L(rho) or
        rho / L(rho)."""
        rho = np.asarray(rho, dtype=np.float64)
        lr = self.factor(rho)
        with np.errstate(divide="ignore", invalid="ignore"):
            return rho * lr if self.kind == "polynomial" else rho / lr

    def _derivative_coeffs(self):
        """The coefficients of L'(r) (numpy's polyder of k, computed once per model)."""
        if self._dk is None:
            self._dk = np.polynomial.polynomial.polyder(self.coeffs)
        return self._dk

    def _g_and_dg(self, rho):
        lr = _polyval(rho, self.coeffs)
        dl = _polyval(rho, self._derivative_coeffs())
        if self.kind == "polynomial":
            return rho * lr, lr + rho * dl
        with np.errstate(divide="ignore", invalid="ignore"):
            return rho / lr, (lr - rho * dl) / (lr * lr)

    def magnification(self, r):
        """F(r) of the correction x_u = c + F(r) (x - c): L (polynomial) or 1 / L (division)
        at distorted radii ``r`` (pixels), the local magnification along the circle of
        radius r."""
        lr = self.factor(r)
        with np.errstate(divide="ignore", invalid="ignore"):
            return lr if self.kind == "polynomial" else 1.0 / lr

    def correction(self, r):
        """F(r) (:meth:`magnification`) and F'(r), at distorted radii ``r`` (pixels)."""
        r = np.asarray(r, dtype=np.float64)
        k = self.coeffs
        lr = _polyval(r, k)
        dl = _polyval(r, self._derivative_coeffs()) if k.size > 1 else np.zeros_like(r)
        if self.kind == "polynomial":
            return lr, dl
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / lr, -dl / (lr * lr)

    def correct(self, points, normals=None, magnification=False):
        """Undistort points and, when given, carry their unit normals through the
        correction's differential.

        For x_u = c + F(r) d, d = x - c, the tangent t = (-ny, nx) maps to
        J t = F t + (F'(r) / r) (d . t) d; the corrected normal is J t turned by -90 degrees,
        normalised.

        Returns
        -------
        (N, 2) undistorted points and (N,) bool, where the correction is defined (finite,
        F > 0); with ``normals``: the points, (N, 2) unit normals and the mask; with
        ``magnification``, F(r) at each point (:meth:`magnification`) after them.
        """
        pts = as_points(points)
        d = pts - self.center
        r = np.hypot(d[:, 0], d[:, 1])
        if normals is None:                  # the points only: no derivative needed
            f = self.magnification(r)
            u, ok = self.center + f[:, None] * d, np.isfinite(f) & (f > 0)
            return (u, ok, f) if magnification else (u, ok)
        f, df = self.correction(r)
        u = self.center + f[:, None] * d
        ok = np.isfinite(f) & (f > 0)
        nrm = np.asarray(normals, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            # F'(r) / r; at r = 0 the (d . t) d term vanishes whatever its factor
            dfr = np.where(r > 0, df / np.where(r > 0, r, 1.0), 0.0)
        t = np.column_stack([-nrm[:, 1], nrm[:, 0]])
        tc = f[:, None] * t + (dfr * np.einsum("ij,ij->i", d, t))[:, None] * d
        nc = np.column_stack([tc[:, 1], -tc[:, 0]])
        norm = np.hypot(nc[:, 0], nc[:, 1])
        ok &= np.isfinite(norm) & (norm > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            nc = nc / norm[:, None]
        return (u, nc, ok, f) if magnification else (u, nc, ok)

    def undistort_points(self, points):
        """Distorted pixel points (N, 2) -> undistorted points (N, 2) (closed form)."""
        return self.correct(points)[0]

    def distort_points(self, points):
        """Undistorted pixel points (N, 2) -> distorted points (N, 2) through the inverse
        model; NaN rows where no source exists (see :meth:`inverse_factor`)."""
        pts = as_points(points)
        d = pts - self.center
        lam = self.inverse_factor(np.hypot(d[:, 0], d[:, 1]))
        out = self.center + lam[:, None] * d
        out[np.isnan(lam)] = np.nan
        return out

    def inverse_factor(self, rhat):
        """lambda(rhat): the distorted point of an undistorted point at radius ``rhat`` is
        c + lambda (xhat - c) (seed section 5.4).

        lambda is the positive real root of P(lambda) = 1 - sum_j k_j rhat^j lambda^(j+1)
        (division: sum_j k_j rhat^j lambda^j - lambda) nearest to 1, among
        0 < lambda <= LAMBDA_MAX; NaN where there is none.
        """
        rh = np.abs(np.asarray(rhat, dtype=np.float64))
        shape = rh.shape
        rh = rh.reshape(-1)
        rho = self._inverse_radius(rh)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = rho / rh
        k0 = self.coeffs[0]
        lam0 = (1.0 / k0 if self.kind == "polynomial" else k0) if k0 > 0 else np.nan
        lam[rh == 0] = lam0
        return lam.reshape(shape)

    # -- the inverse: monotone pieces of g ---------------------------------------------------
    def monotone_intervals(self):
        """(M, 4) float64: the intervals (a, b) of (0, inf) on which g is continuous and
        monotone, with g(a+) and g(b-) (+-inf at a pole); b = inf on the last one.

        The breaks are the positive real roots of g' (polynomial: sum (j+1) k_j rho^j;
        division: the numerator sum (1-j) k_j rho^j) and, for the division kind, of L.
        They do not depend on the undistorted radius, so every pixel shares them.
        """
        if self._intervals is None:
            self._intervals = self._compute_intervals()
        return self._intervals

    def _compute_intervals(self):
        k = self.coeffs
        j = np.arange(k.size)
        if self.kind == "polynomial":
            crit = [(j + 1) * k]
        else:
            crit = [(1 - j) * k, k]
        breaks = []
        for c in crit:
            c = np.trim_zeros(c, "b")
            if c.size < 2:
                continue
            roots = np.roots(c[::-1])
            # generous on the imaginary part: an extra split never hurts, a missing one would
            real = roots[np.abs(roots.imag) <= 1e-6 * np.maximum(1.0, np.abs(roots.real))].real
            breaks.extend(real[real > 0])
        breaks = np.unique(np.asarray(breaks, dtype=np.float64))
        ends = np.concatenate([[0.0], breaks, [np.inf]])
        rows = []
        for a, b in zip(ends[:-1], ends[1:]):
            rows.append((a, b, self._limit(a, +1), self._limit(b, -1)))
        return np.asarray(rows, dtype=np.float64)

    def _limit(self, x, side):
        """g(x+) (side=+1) or g(x-) (side=-1), +-inf at a pole of the division kind."""
        if np.isinf(x):
            return np.nan
        if self.kind == "division":
            lx = self.factor(x)
            if abs(lx) <= 1e-12 * np.sum(np.abs(self.coeffs) * np.maximum(1.0, x) ** np.arange(
                    self.coeffs.size)):
                probe = x + side * 1e-7 * max(1.0, x)
                return np.copysign(np.inf, probe / self.factor(probe))
        return float(self.undistorted_radius(x))

    def _inverse_radius(self, rh):
        """Distorted radius rho nearest to rh with g(rho) = rh, 0 < rho <= LAMBDA_MAX rh;
        NaN where none (vectorised safeguarded Newton on each monotone interval)."""
        best = np.full(rh.shape, np.nan)
        best_dist = np.full(rh.shape, np.inf)
        rho_max = LAMBDA_MAX * rh
        for a, b, ga, gb in self.monotone_intervals():
            cut = b > rho_max
            bb = np.where(cut, rho_max, b)
            with np.errstate(invalid="ignore"):
                gbb = np.where(cut, self.undistorted_radius(bb), gb)
                fa, fb = ga - rh, gbb - rh
                sel = (a < bb) & (((fa <= 0) & (fb >= 0)) | ((fa >= 0) & (fb <= 0)))
            idx = np.nonzero(sel)[0]
            if idx.size == 0:
                continue
            root = self._solve_monotone(rh[idx], a, bb[idx], fa[idx])
            dist = np.abs(root - rh[idx])
            better = (root > 0) & (dist < best_dist[idx])
            best[idx[better]] = root[better]
            best_dist[idx[better]] = dist[better]
        return best

    def _solve_monotone(self, rh, a, b, fa):
        """Root of g(rho) = rh on [a, b] (g monotone there, bracketed); Newton steps, bisection
        whenever a step leaves the bracket; per-point convergence test."""
        a = np.broadcast_to(np.float64(a), rh.shape)
        lo = np.where(fa < 0, a, b).astype(np.float64)
        hi = np.where(fa < 0, b, a).astype(np.float64)
        # start inside (a, b), never at an end: a pole may evaluate with the wrong sign there
        x = np.clip(rh, a + 1e-9 * (b - a), b - 1e-9 * (b - a))
        f_prev = np.full(rh.shape, np.inf)
        active = np.ones(rh.shape, dtype=bool)
        for _ in range(_NEWTON_MAX):
            if not active.any():
                break
            i = np.nonzero(active)[0]
            xi = x[i]
            g, dg = self._g_and_dg(xi)
            f = g - rh[i]
            neg = f < 0
            lo[i] = np.where(neg, xi, lo[i])
            hi[i] = np.where(neg, hi[i], xi)
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = xi - f / dg
                # rtsafe: bisect when Newton leaves the bracket, when |f| does not halve, or
                # when it stalls far from a root (next to a pole the step is tiny, f huge)
                small_f = np.abs(f) <= 1e-9 * np.maximum(1.0, rh[i])
                stalled = ~small_f & (np.abs(xn - xi) <= 1e-13 * np.maximum(1.0, np.abs(xi)))
                newton = (np.isfinite(xn) & ((xn - lo[i]) * (xn - hi[i]) <= 0)
                          & (np.abs(f) <= 0.5 * np.abs(f_prev[i])) & ~stalled)
            xn = np.where(newton, xn, 0.5 * (lo[i] + hi[i]))
            f_prev[i] = f
            tol = 1e-13 * np.maximum(1.0, np.abs(xn))
            done = (f == 0) | (small_f & (np.abs(xn - xi) <= tol)) | (np.abs(hi[i] - lo[i]) <= tol)
            x[i] = xn
            active[i[done]] = False
        return x

    def rescaled(self, size):
        """The same lens for images resized to ``size`` (same aspect ratio as ``image_size``):
        pixel coordinates map as u' = s (u + 0.5) - 0.5, so c' = s (c + 0.5) - 0.5 and
        k'_j = k_j / s^j (L'(r') = L(r' / s))."""
        if self.image_size is None:
            raise ValueError("rescaled: the model has no image_size to scale from")
        s = uniform_scale(self.image_size, size)
        k = self.coeffs / s ** np.arange(self.coeffs.size)
        return RadialModel(s * (self.center + 0.5) - 0.5, k, kind=self.kind,
                           image_size=as_size(size))

    def is_invertible(self, r_max):
        """True when g (r L(r), or r / L(r)) increases strictly on [0, r_max]: every
        undistorted radius up to g(r_max) then has exactly one source."""
        a, b, ga, _ = self.monotone_intervals()[0]
        # g is monotone on the first interval (its end b may be inf): compare at r_max itself
        return bool(b >= r_max and self.undistorted_radius(min(float(r_max), b)) > ga)

    # -- persistence and comparison ---------------------------------------------------------
    def to_dict(self):
        return {"type": "RadialModel", "kind": self.kind, "center": self.center.tolist(),
                "coeffs": self.coeffs.tolist(),
                "image_size": None if self.image_size is None else list(self.image_size)}

    @classmethod
    def from_dict(cls, data):
        data = _json.check_description(data, "RadialModel", ("center", "coeffs"),
                                       optional=("kind", "image_size"))
        return cls(center=data["center"], coeffs=data["coeffs"],
                   kind=data.get("kind", "polynomial"), image_size=data.get("image_size"))

    def __eq__(self, other):
        if not isinstance(other, RadialModel):
            return NotImplemented
        return (self.kind == other.kind and self.image_size == other.image_size
                and np.array_equal(self.center, other.center)
                and np.array_equal(self.coeffs, other.coeffs))

    def __hash__(self):
        return hash((self.kind, self.center.tobytes(), self.coeffs.tobytes(), self.image_size))

    def __repr__(self):
        size = "" if self.image_size is None else f", image_size={self.image_size}"
        return (f"RadialModel(center=({self.center[0]:.6g}, {self.center[1]:.6g}), "
                f"coeffs={[float(f'{c:.9g}') for c in self.coeffs]}, kind={self.kind!r}{size})")

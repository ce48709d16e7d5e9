"""What every central camera model shares: the camera matrix K, rays and pixels, a rectification
rotation R and a new projection P, and the framing of undistorted outputs (new camera matrices).

A subclass (CameraModel, FisheyeModel) supplies the lens: ``distort_rays`` (rays in the camera
frame -> normalised distorted points) and ``undistort_rays`` (the inverse). Plain float64 numpy
maths, no OpenCL.
"""
import math
import numbers

import numpy as np

from .._checks import as_points, as_size, choice, uniform_scale


def as_camera_matrix(K, name="K"):
    try:
        K = np.array(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected a 3x3 array of numbers, got {type(K).__name__}") \
            from None
    if K.shape != (3, 3):
        raise ValueError(f"{name}: expected shape (3, 3), got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name}: expected finite values, got {K.tolist()}")
    if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError(f"{name}: expected an upper-triangular camera matrix with last row "
                         f"(0, 0, 1), got {K.tolist()}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"{name}: expected positive focal lengths fx, fy, got "
                         f"({K[0, 0]}, {K[1, 1]})")
    return K


def _matrix(value, name, shapes, what):
    """``value`` as a finite float64 array of one of ``shapes`` (a copy), else TypeError /
    ValueError naming ``what`` was expected."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected {what}, got {type(value).__name__}") from None
    if arr.shape not in shapes or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected {what} of finite numbers, got shape {arr.shape}")
    return arr


def as_rotation(R, name="R"):
    """A (3, 3) rotation matrix (orthonormal, det +1 to 1e-6), or a (3,) rotation vector
    turned into one; None stays None."""
    if R is None:
        return None
    R = _matrix(R, name, ((3, 3), (3,)), "a (3, 3) rotation matrix or a (3,) rotation vector")
    if R.shape == (3,):
        from .rotations import rodrigues
        R = rodrigues(R)
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: expected a rotation (R R^T = I, det R = 1), got "
                         f"{R.tolist()}")
    return R


def as_projection(P, name="P"):
    """The left (3, 3) block of a (3, 3) or (3, 4) projection (OpenCV's newCameraMatrix or a
    stereo P; the fourth column, a baseline term, does not move a ray's pixel); None stays None."""
    if P is None:
        return None
    P = _matrix(P, name, ((3, 3), (3, 4)), "a (3, 3) or (3, 4) matrix")[:, :3].copy()
    if abs(np.linalg.det(P)) < 1e-300:
        raise ValueError(f"{name}: expected an invertible left 3x3 block, got {P.tolist()}")
    return P


def project_rays(rays, P):
    """Pixels of rays (N, 3) through the (3, 3) projection P; NaN behind it (third coordinate
    of P X not positive)."""
    hom = rays @ P.T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = hom[:, :2] / hom[:, 2:3]
    out[~(hom[:, 2] > 0)] = np.nan
    return out


def _check_alpha(alpha):
    if isinstance(alpha, bool) or not (isinstance(alpha, numbers.Real)
                                       and 0.0 <= float(alpha) <= 1.0):
        raise ValueError(f"alpha: expected a number in [0, 1], got {alpha!r}")
    return float(alpha)


class _Rectified:
    """``distort_points`` of a model seen through a rectification R: ideal pixels of K in the
    rectified frame -> distorted pixels (what :func:`gpudist.framing.grid_is_covered` asks)."""

    def __init__(self, model, R):
        self.model, self.R = model, R

    def distort_points(self, points):
        return self.model.distort_points(points, R=self.R)


class PinholeModel:
    """Base of the central camera models: K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]] (pixels;
    u = fx x_d + skew y_d + cx, v = fy y_d + cy), and everything that follows from the lens's
    ``distort_rays`` / ``undistort_rays``."""

    K: np.ndarray
    image_size: tuple | None
    #: the attribute holding the lens coefficients ("dist", "D"), for equality and hashing
    COEFFS = "dist"

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return (self.image_size == other.image_size and np.array_equal(self.K, other.K)
                and np.array_equal(getattr(self, self.COEFFS), getattr(other, self.COEFFS)))

    def __hash__(self):
        return hash((self.K.tobytes(), getattr(self, self.COEFFS).tobytes(), self.image_size))

    def __repr__(self):
        size = "" if self.image_size is None else f", image_size={self.image_size}"
        coeffs = [float(f"{d:.6g}") for d in getattr(self, self.COEFFS)]
        return (f"{type(self).__name__}(fx={self.fx:.6g}, fy={self.fy:.6g}, "
                f"skew={self.skew:.6g}, c=({self.cx:.6g}, {self.cy:.6g}), "
                f"{self.COEFFS}={coeffs}{size})")

    # -- parameters -------------------------------------------------------------------------
    fx = property(lambda self: float(self.K[0, 0]))
    fy = property(lambda self: float(self.K[1, 1]))
    cx = property(lambda self: float(self.K[0, 2]))
    cy = property(lambda self: float(self.K[1, 2]))
    skew = property(lambda self: float(self.K[0, 1]))

    @property
    def principal_point(self):
        return np.array([self.cx, self.cy])

    # -- normalised <-> pixel ---------------------------------------------------------------
    def to_pixels(self, xy):
        """Normalised (N, 2) -> pixels (N, 2) through K."""
        xy = np.asarray(xy, dtype=np.float64)
        K = self.K
        return np.stack([K[0, 0] * xy[..., 0] + K[0, 1] * xy[..., 1] + K[0, 2],
                         K[1, 1] * xy[..., 1] + K[1, 2]], axis=-1)

    def to_normalized(self, uv):
        """Pixels (N, 2) -> normalised (N, 2) through K^-1."""
        uv = np.asarray(uv, dtype=np.float64)
        K = self.K
        y = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return np.stack([x, y], axis=-1)

    # -- the lens (subclasses) --------------------------------------------------------------
    def distort_rays(self, rays):
        """Rays (N, 3) in the camera frame -> normalised distorted points (N, 2), NaN where
        the model has no image."""
        raise NotImplementedError

    def undistort_rays(self, xy_d, tol=1e-10, max_iter=100):
        """Normalised distorted points (N, 2) -> (rays (N, 3), converged (N,) bool)."""
        raise NotImplementedError

    def undistort(self, xy_d, tol=1e-10, max_iter=100):
        """Normalised distorted (N, 2) -> normalised undistorted (N, 2) and the (N,) flag;
        NaN (not converged) where the ray is not in front of the camera."""
        rays, ok = self.undistort_rays(xy_d, tol=tol, max_iter=max_iter)
        ok = ok & (rays[:, 2] > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = rays[:, :2] / rays[:, 2:3]
        xy[~ok] = np.nan
        return xy, ok

    # -- pixels, with rectification and new projection ---------------------------------------
    def undistort_points(self, points, tol=1e-10, return_converged=False, R=None, P=None):
        """Distorted pixels (N, 2) -> undistorted pixels (N, 2), like OpenCV's undistortPoints.

        The ray of each point is rotated by R (rectification) and projected by P (3x3 or 3x4;
        its left 3x3 block). Unlike OpenCV, P=None means K (ideal pixels of the same camera),
        not normalised coordinates (pass P=np.eye(3) for those). NaN rows where the inverse did
        not converge or the ray falls behind P; with ``return_converged`` also the flag.
        """
        rays, ok = self.undistort_rays(self.to_normalized(as_points(points)), tol=tol)
        R = as_rotation(R)
        if R is not None:
            rays = rays @ R.T
        out = project_rays(rays, self.K if P is None else as_projection(P))
        ok = ok & np.isfinite(out).all(axis=1)
        out[~ok] = np.nan
        return (out, ok) if return_converged else out

    def distort_points(self, points, R=None, P=None):
        """Undistorted pixels (N, 2) of the projection P (K when None), in the frame rotated
        by R, -> distorted pixels (N, 2) (closed form); NaN where the model has no source."""
        pts = as_points(points)
        Pinv = np.linalg.inv(self.K if P is None else as_projection(P))
        rays = np.column_stack([pts, np.ones(len(pts))]) @ Pinv.T
        R = as_rotation(R)
        if R is not None:
            rays = rays @ R                      # R^T ray: back to the camera frame
        return self.to_pixels(self.distort_rays(rays))

    # -- output framing ---------------------------------------------------------------------
    def valid_boundary(self, size=None, per_side=256, edges=True):
        """The boundary of the valid region of a (w, h) frame, undistorted and normalised.

        The frame's outer edge (``edges``: pixel edges, -0.5 .. w - 0.5; else the outer pixel
        centres, 0 .. w - 1), sampled densely; a sample whose inverse does not converge
        (beyond the fold of strong distortion, or behind the camera) is pulled along its ray
        towards the principal point, by bisection, to the last point that converges.

        Returns
        -------
        left, right, top, bottom : four (per_side, 2) float64 arrays of normalised points.
        """
        w, h = self._size(size)
        e = 0.5 if edges else 0.0
        xs = np.linspace(-e, w - 1 + e, per_side)
        ys = np.linspace(-e, h - 1 + e, per_side)
        sides = [np.column_stack([np.full_like(ys, -e), ys]),
                 np.column_stack([np.full_like(ys, w - 1 + e), ys]),
                 np.column_stack([xs, np.full_like(xs, -e)]),
                 np.column_stack([xs, np.full_like(xs, h - 1 + e)])]
        xd = self.to_normalized(np.concatenate(sides))
        und, ok = self.undistort(xd)
        if not ok.all():
            self._pull_inside(xd, und, ok)
        return tuple(und[i * per_side:(i + 1) * per_side] for i in range(4))

    def _pull_inside(self, xd, und, ok):
        """Fill ``und`` where not ``ok``: the last converging point of each ray from the
        principal point (bisection at a loose tolerance, then the full one)."""
        bad = np.nonzero(~ok)[0]
        lo, hi = np.zeros(bad.size), np.ones(bad.size)
        if not self.undistort(np.zeros((1, 2)))[1][0]:
            raise ValueError("the camera model has no valid inverse at the principal point")
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            good = self.undistort(xd[bad] * mid[:, None], tol=1e-4, max_iter=40)[1]
            lo = np.where(good, mid, lo)
            hi = np.where(good, hi, mid)
        for _ in range(100):
            xy, good = self.undistort(xd[bad] * lo[:, None])
            und[bad[good]] = xy[good]
            bad, lo = bad[~good], lo[~good] * 0.999
            if bad.size == 0:
                break

    def _rectangles(self, size, per_side):
        """Inner and outer boxes (x0, y0, x1, y1) of the undistorted valid boundary through the
        outer pixel centres, normalised (OpenCV's icvGetRectangles on a dense boundary)."""
        left, right, top, bottom = self.valid_boundary(size, per_side, edges=False)
        allpts = np.concatenate([left, right, top, bottom])
        outer = (allpts[:, 0].min(), allpts[:, 1].min(), allpts[:, 0].max(), allpts[:, 1].max())
        inner = (left[:, 0].max(), top[:, 1].max(), right[:, 0].min(), bottom[:, 1].min())
        if not (inner[2] > inner[0] and inner[3] > inner[1]):
            raise ValueError("the undistorted valid region has no inner rectangle")
        return np.array(inner), np.array(outer)

    def optimal_new_camera_matrix(self, alpha=0.0, size=None, new_size=None, per_side=256,
                                  center_principal_point=False, return_roi=False):
        """A new camera matrix for undistorted images, like OpenCV's getOptimalNewCameraMatrix.

        alpha = 0: every output pixel has a source (the inner rectangle of the undistorted
        valid boundary); alpha = 1: every valid source pixel is shown (its bounding box);
        in between, linearly interpolated. Computed on :meth:`valid_boundary` (pixel centres
        0 .. w - 1 map onto 0 .. new_w - 1, as OpenCV), so strong distortion does not fail.
        ``center_principal_point``: the principal point at the frame's centre and one
        focal scale s = (1 - alpha) s_inner + alpha s_outer (OpenCV's centred variant;
        principal point at the frame's centre ((new_w - 1) / 2, (new_h - 1) / 2)).

        Returns
        -------
        N : (3, 3) float64 camera matrix (no skew)
        roi : (x, y, w, h) ints, with ``return_roi``: the output pixels whose centres lie in
            the inner rectangle (every one has a source), clipped to the output frame.
        """
        a = _check_alpha(alpha)
        size = self._size(size)
        nw, nh = size if new_size is None else as_size(new_size, "new_size")
        inner, outer = self._rectangles(size, per_side)
        if center_principal_point:
            N = self._centred_matrix(inner, outer, a, nw, nh)
        else:
            def fit(box):                            # box (x0, y0, x1, y1) -> 0 .. new - 1
                fxn, fyn = (nw - 1) / (box[2] - box[0]), (nh - 1) / (box[3] - box[1])
                return np.array([fxn, fyn, -fxn * box[0], -fyn * box[1]])
            fxn, fyn, cxn, cyn = (1 - a) * fit(inner) + a * fit(outer)
            N = np.array([[fxn, 0.0, cxn], [0.0, fyn, cyn], [0.0, 0.0, 1.0]])
        if not return_roi:
            return N
        box = np.array([N[0, 0] * inner[0] + N[0, 2], N[1, 1] * inner[1] + N[1, 2],
                        N[0, 0] * inner[2] + N[0, 2], N[1, 1] * inner[3] + N[1, 2]])
        return N, _roi(box, nw, nh)

    def _centred_matrix(self, inner, outer, a, nw, nh):
        """OpenCV's centred new camera matrix: K's focal lengths scaled by one s, principal
        point ((new_w - 1) / 2, (new_h - 1) / 2), the centre of the frame in our pixel
        convention; the boxes are normalised, OpenCV's are in K's pixels."""
        cx, cy = (nw - 1) * 0.5, (nh - 1) * 0.5
        ki = self.to_pixels(inner.reshape(2, 2)).ravel()
        ko = self.to_pixels(outer.reshape(2, 2)).ravel()
        c0x, c0y = self.cx, self.cy
        s0 = max(cx / (c0x - ki[0]), cy / (c0y - ki[1]), cx / (ki[2] - c0x), cy / (ki[3] - c0y))
        s1 = min(cx / (c0x - ko[0]), cy / (c0y - ko[1]), cx / (ko[2] - c0x), cy / (ko[3] - c0y))
        s = s0 * (1 - a) + s1 * a
        return np.array([[self.fx * s, 0.0, cx], [0.0, self.fy * s, cy], [0.0, 0.0, 1.0]])

    def output_camera_matrix(self, size=None, mode="same", out_size=None, R=None):
        """The new camera matrix N of an undistorted output in an output mode of
        :class:`gpudist.Undistorter`, as an isotropic grid on the ideal pixels K x:

        same: N = K (OpenCV's default for initUndistortRectifyMap; an ``out_size`` other than
        ``size`` shows more or less of the same grid); fit: every valid source pixel is shown
        (bounding box of :meth:`valid_boundary`); crop: the largest scale at which every output
        pixel has a source inside the frame. R: the rectification the output is seen through.
        """
        from ..framing import OUTPUT_MODES, grid_from_boundary, grid_is_covered
        choice(mode, "output", OUTPUT_MODES)
        size = self._size(size)
        out_size = size if out_size is None else as_size(out_size, "out_size")
        if mode == "same":
            return self.K.copy()
        R = as_rotation(R)
        sides = []
        for side in self.valid_boundary(size):
            rays = np.column_stack([side, np.ones(len(side))])
            sides.append(project_rays(rays if R is None else rays @ R.T, self.K))
        if not np.isfinite(np.concatenate(sides)).all():
            raise ValueError(f"output={mode!r}: part of the frame boundary has no image in the "
                             "output (behind it); expected a smaller rotation R")
        view = self if R is None else _Rectified(self, R)
        return self._grid_matrix(*grid_from_boundary(
            sides, out_size, mode,
            lambda origin, step: grid_is_covered(view, out_size, origin, step, size)))

    def _grid_matrix(self, origin, step):
        """N of the grid 'output pixel p shows the ideal pixel origin + step p':
        N = [[1/s, 0, -ox/s], [0, 1/s, -oy/s], [0, 0, 1]] K."""
        S = np.array([[1.0 / step, 0.0, -origin[0] / step], [0.0, 1.0 / step, -origin[1] / step],
                      [0.0, 0.0, 1.0]])
        return S @ self.K

    def grid_of(self, N):
        """(origin, step) describing the new camera matrix N on the ideal pixels: exact for the
        matrices of :meth:`output_camera_matrix`, the nearest isotropic grid otherwise."""
        S = np.asarray(N, dtype=np.float64) @ np.linalg.inv(self.K)
        step = 2.0 / (S[0, 0] + S[1, 1])
        return -S[:2, 2] * step, float(step)

    def _size(self, size):
        if size is None:
            if self.image_size is None:
                raise ValueError("size: expected (w, h) (the model has no image_size), got None")
            return self.image_size
        return as_size(size, "size")

    def rescaled_matrix(self, size):
        """K for images resized to ``size`` (same aspect ratio), scaled about the pixel-edge
        origin (u' = s (u + 0.5) - 0.5)."""
        if self.image_size is None:
            raise ValueError("rescaled: the model has no image_size to scale from")
        s = uniform_scale(self.image_size, size)
        K = self.K.copy()
        K[:2, :2] *= s
        K[:2, 2] = s * (K[:2, 2] + 0.5) - 0.5
        return K


def _roi(box, nw, nh):
    """(x, y, w, h) of the output pixel centres inside box (x0, y0, x1, y1), clipped to the
    (nw, nh) frame; (0, 0, 0, 0) when none."""
    x0, y0 = max(math.ceil(box[0] - 1e-9), 0), max(math.ceil(box[1] - 1e-9), 0)
    x1, y1 = min(math.floor(box[2] + 1e-9), nw - 1), min(math.floor(box[3] + 1e-9), nh - 1)
    if x1 < x0 or y1 < y0:
        return (0, 0, 0, 0)
    return (int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1))

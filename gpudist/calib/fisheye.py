"""Fisheye (Kannala-Brandt, cv::fisheye order) calibration from views of a planar target.

Start: the principal point at the image centre and the equidistant lens theta_d = theta, its
focal length chosen among a geometric grid as the one whose undistorted points each view's
homography fits best; every pose from its homography (Zhang's decomposition with K = I on the
undistorted normalised points). Then every parameter (fx, fy, cx, cy[, skew], k1..k4 and the
poses) jointly by Levenberg-Marquardt on the pixel reprojection errors. The poses are refined
with the intrinsics from the start (OpenCV's fisheye::calibrate needs
CALIB_RECOMPUTE_EXTRINSIC to converge; here there is nothing to recompute).
Host maths only.
"""
import numpy as np
from scipy.optimize import least_squares

from ..models.rotations import rodrigues, rotation_vector
from ..models.fisheye import FisheyeModel
from .homography import apply_homography, find_homography
from .projection import compare_up_to_scale, project_with, projection_matrix
from .result import CalibrationResult
from .zhang import extrinsics_from_homography

#: candidate focal lengths of the start, as fractions of the half diagonal
_FOCAL_GRID = np.geomspace(0.2, 4.0, 32)


def _equidistant_normalised(m, c, f):
    """Normalised undistorted points of pixels m under theta_d = theta (focal f, centre c);
    NaN beyond 85 degrees."""
    d = (m - c) / f
    theta = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(theta > 0, np.tan(theta) / theta, 1.0)
    out = d * scale[:, None]
    out[theta > np.radians(85)] = np.nan
    return out


def _homography_rms(o, x, refine=False):
    """RMS of the plane-to-plane homography fit o -> x (normalised units) and the homography
    (DLT, refined when asked); (inf, None) when fewer than 4 finite points."""
    ok = np.isfinite(x).all(axis=1)
    if ok.sum() < 4:
        return np.inf, None
    H = find_homography(o[ok], x[ok], refine=refine)
    e = apply_homography(H, o[ok]) - x[ok]
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))), H


def _start(planar, imgs, image_size):
    """(K0, rvecs, tvecs, homographies) of the equidistant start."""
    w, h = image_size
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    half = np.hypot(w, h) / 2.0
    best = None
    for frac in _FOCAL_GRID:
        f = frac * half
        fits = [_homography_rms(o, _equidistant_normalised(m, c, f)) for o, m in zip(planar, imgs)]
        score = float(np.median([r * f for r, _ in fits]))
        if best is None or score < best[0]:
            best = (score, f, None)
    _, f, _ = best
    Hs = [_homography_rms(o, _equidistant_normalised(m, c, f), refine=True)[1]
          for o, m in zip(planar, imgs)]
    if any(H is None for H in Hs):
        raise ValueError("fisheye calibration: no equidistant start fits every view; expected "
                         "target points within 85 degrees of the optical axis")
    poses = [extrinsics_from_homography(np.eye(3), H) for H in Hs]
    K0 = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]])
    return (K0, np.array([rotation_vector(R) for R, _ in poses]),
            np.array([t for _, t in poses]), Hs)


def _rotations(rvecs):
    """Rodrigues' formula for (V, 3) rotation vectors at once: (V, 3, 3)."""
    theta = np.linalg.norm(rvecs, axis=1)
    safe = np.where(theta > 1e-300, theta, 1.0)
    k = rvecs / safe[:, None]
    kx = np.zeros((len(rvecs), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(theta)[:, None, None], (1 - np.cos(theta))[:, None, None]
    return np.eye(3) + s * kx + c * (kx @ kx)


def _project(intr, D, Xc):
    """Fisheye projection of camera-frame points Xc (N, 3): pixels (N, 2)."""
    fx, fy, cx, cy, s = intr
    rho = np.hypot(Xc[:, 0], Xc[:, 1])
    theta = np.arctan2(rho, Xc[:, 2])
    t2 = theta * theta
    td = theta * (1 + t2 * (D[0] + t2 * (D[1] + t2 * (D[2] + t2 * D[3]))))
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(rho > 0, td / rho, 0.0)
    xd, yd = k * Xc[:, 0], k * Xc[:, 1]
    return np.column_stack([fx * xd + s * yd + cx, fy * yd + cy])


class _Problem:
    """The parameter vector: free intrinsics (fx[, fy][, cx, cy][, skew]), k1..k4, then
    (rvec, t) per view; residuals: observed - projected, pixels."""

    def __init__(self, planar, imgs, K0, fix_skew, fix_pp, fix_aspect):
        self.X = np.concatenate([np.column_stack([o, np.zeros(len(o))]) for o in planar])
        self.m = np.concatenate(imgs)
        self.view = np.repeat(np.arange(len(imgs)), [len(m) for m in imgs])
        self.K0 = K0
        self.free = [True, not fix_aspect, not fix_pp, not fix_pp, not fix_skew]
        self.ni = sum(self.free) + 4

    def intrinsics(self, p):
        vals = [self.K0[0, 0], None, self.K0[0, 2], self.K0[1, 2], 0.0]
        it = iter(p[:sum(self.free)])
        out = [next(it) if free else vals[i] for i, free in enumerate(self.free)]
        if out[1] is None:
            out[1] = out[0]
        return np.array(out, dtype=np.float64), p[sum(self.free):self.ni]

    def pack(self, rvecs, tvecs):
        intr = [self.K0[0, 0], self.K0[1, 1], self.K0[0, 2], self.K0[1, 2], 0.0]
        head = [v for v, free in zip(intr, self.free) if free]
        return np.concatenate([head, np.zeros(4), np.column_stack([rvecs, tvecs]).ravel()])

    def residuals(self, p):
        intr, D = self.intrinsics(p)
        poses = p[self.ni:].reshape(-1, 6)
        R = _rotations(poses[:, :3])[self.view]
        Xc = np.einsum("nij,nj->ni", R, self.X) + poses[self.view, 3:]
        return (_project(intr, D, Xc) - self.m).ravel()


def calibrate_fisheye(planar, imgs, image_size, names, fix_skew=True,
                      fix_principal_point=False, fix_aspect_ratio=False):
    """Fisheye calibration of checked views (see :func:`gpudist.calibrate`, model="fisheye");
    ``planar`` are (N_i, 2) target points, ``imgs`` (N_i, 2) pixels."""
    K0, rvecs0, tvecs0, Hs = _start(planar, imgs, image_size)
    pb = _Problem(planar, imgs, K0, fix_skew, fix_principal_point, fix_aspect_ratio)
    sol = least_squares(pb.residuals, pb.pack(rvecs0, tvecs0), method="lm", x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=20000)
    intr, D = pb.intrinsics(sol.x)
    fx, fy, cx, cy, s = intr
    camera = FisheyeModel([[fx, s, cx], [0, fy, cy], [0, 0, 1]], D, image_size)
    poses = sol.x[pb.ni:].reshape(-1, 6)
    rvecs, tvecs = poses[:, :3].copy(), poses[:, 3:].copy()
    res = sol.fun.reshape(-1, 2)
    sq = np.sum(res * res, axis=1)
    counts = [len(m) for m in imgs]
    per_view = np.array([np.sqrt(v.mean()) for v in np.split(sq, np.cumsum(counts)[:-1])])
    J = sol.jac
    dof = max(2 * len(sq) - J.shape[1], 1)
    cov = np.linalg.pinv(J.T @ J) * (float(sq.sum()) / dof)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    std = dict.fromkeys(("fx", "fy", "cx", "cy", "skew"), 0.0)
    free_names = [n for n, f in zip(("fx", "fy", "cx", "cy", "skew"), pb.free) if f]
    std.update(zip(free_names, sd[:len(free_names)]))
    if fix_aspect_ratio:
        std["fy"] = std["fx"]
    std.update(zip(("k1", "k2", "k3", "k4"), sd[len(free_names):pb.ni]))
    Rs = np.array([rodrigues(r) for r in rvecs])
    Ps, p_rms, p_dev = [], [], []
    for o, m, R, t in zip(planar, imgs, Rs, tvecs):
        und = camera.undistort_points(m)
        und = np.where(np.isfinite(und), und, m)
        X = np.column_stack([o, np.zeros(len(o))])
        P = projection_matrix(X, und, camera.K)
        Ps.append(P)
        e = project_with(P, X) - und
        p_rms.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
        p_dev.append(compare_up_to_scale(P, camera.K @ np.column_stack([R, t])))
    return CalibrationResult(
        camera=camera, rms=float(np.sqrt(sq.mean())), per_view_rms=per_view, rvecs=rvecs,
        tvecs=tvecs, R=Rs, P=np.array(Ps), projection_rms=np.array(p_rms),
        projection_deviation=np.array(p_dev), std=std,
        std_extrinsics=sd[pb.ni:].reshape(-1, 6), names=list(names), distortion="fisheye",
        fixed={"skew": bool(fix_skew), "principal_point": bool(fix_principal_point),
               "aspect_ratio": bool(fix_aspect_ratio)},
        n_points=int(len(res)), iterations=int(sol.nfev), initial_K=K0,
        covariance_fn=lambda: cov,
        homographies=np.array(Hs))

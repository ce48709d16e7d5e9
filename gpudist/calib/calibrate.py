"""calibrate(): the seed note's calibration from a planar target (Step 1: homographies, Zhang's
closed form, nonlinear refinement of eq. 26) and its projection matrices (Step 2, eq. 27).

Host maths only.
"""
import numpy as np

from .._checks import as_size, choice
from ..models.camera import CameraModel
from ..models.rotations import rotation_vector
from .checks import check_solution, check_views
from .homography import find_homographies
from .projection import compare_up_to_scale_many, planar_projection_matrices
from .refine import DISTORTIONS, INTRINSIC_NAMES, Problem
from .reprojection import distort5, distort5_jacobian, rodrigues_many
from .result import CalibrationResult
from .zhang import extrinsics_from_homographies, focal_from_homographies, \
    intrinsics_from_homographies

MIN_VIEWS = 3
MIN_POINTS = 4


def _view_arrays(points, name, width, names, n_views=None):
    """A list of per-view (N_i, width) float64 arrays (copies) from a list of arrays or one
    (V, N, width) array; a single (N, width) array for ``object_points`` stands for every
    view. Accepts OpenCV's (N, 1, width) layout."""
    try:
        whole = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        whole = None                                    # ragged: one array per view
    if whole is not None and whole.ndim == 2 and n_views is not None:
        points = [whole] * n_views
    elif whole is not None and whole.ndim in (3, 4):
        points = list(whole)
    if not isinstance(points, (list, tuple)):
        raise TypeError(f"{name}: expected a sequence of (N, {width}) arrays (one per view), "
                        f"got {type(points).__name__}")
    out = []
    for i, p in enumerate(points):
        label = names[i] if names is not None and i < len(names) else f"view {i}"
        try:
            arr = np.array(p, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"{name}: {label}: expected an (N, {width}) array of numbers, "
                            f"got {type(p).__name__}") from None
        if arr.ndim == 3 and arr.shape[1] == 1:
            arr = arr[:, 0]
        if arr.ndim != 2 or arr.shape[1] not in ((2, 3) if width == 3 else (2,)):
            raise ValueError(f"{name}: {label}: expected shape (N, {width}), got {arr.shape}")
        out.append(arr)
    if out and len({a.shape[1] for a in out}) == 1 and np.isfinite(np.concatenate(out)).all():
        return out
    for i, arr in enumerate(out):                          # name the first bad view
        bad = np.nonzero(~np.isfinite(arr).all(axis=1))[0]
        if bad.size:
            label = names[i] if names is not None and i < len(names) else f"view {i}"
            raise ValueError(f"{name}: {label}: expected finite points, got non-finite point(s) "
                             f"at index {', '.join(map(str, bad[:5]))}")
    return out


def _check_spread(names, point_sets, what):
    """ValueError naming the first view whose (N_i, 2) points are collinear (or coincident):
    the smaller singular value of the centred points at most 1e-9 of the larger (one batched
    SVD per group of views with the same number of points)."""
    sizes = np.array([len(p) for p in point_sets])
    bad = np.zeros(len(point_sets), dtype=bool)
    for n in np.unique(sizes):
        idx = np.nonzero(sizes == n)[0]
        pts = np.stack([point_sets[i] for i in idx])
        sv = np.linalg.svd(pts - pts.mean(axis=1, keepdims=True), compute_uv=False)
        bad[idx] = ~(sv[:, 1] > 1e-9 * sv[:, 0])
    if bad.any():
        raise ValueError(f"{names[int(np.argmax(bad))]}: expected {what} points spanning a "
                         "plane, got collinear (or coincident) points")


def _initial_intrinsics(homographies, image_size, fix_skew, fix_principal_point,
                        fix_aspect_ratio):
    """Zhang's closed form in a normalised image frame (conditioning), with OpenCV's
    principal-point-at-centre fallback when it degenerates or is asked for."""
    w, h = image_size
    centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    if not fix_principal_point:
        s = 2.0 / (w + h)
        T = np.array([[s, 0.0, -s * centre[0]], [0.0, s, -s * centre[1]], [0.0, 0.0, 1.0]])
        try:
            A = np.linalg.solve(T, intrinsics_from_homographies([T @ H for H in homographies],
                                                                fix_skew))
        except ValueError:
            A = None
        if A is not None and (0 <= A[0, 2] <= w - 1 and 0 <= A[1, 2] <= h - 1):
            if fix_aspect_ratio:
                f = np.sqrt(A[0, 0] * A[1, 1])
                A[0, 0] = A[1, 1] = f
            return A
    return focal_from_homographies(homographies, centre, 1.0 if fix_aspect_ratio else None)


def _undistort_near(camera, points, start=None, iterations=8):
    """Undistorted pixels of points the calibration fitted (inside the lens's well-behaved
    region): plain Newton on d(x) = x_d (:func:`gpudist.calib.reprojection.distort5`),
    vectorised, from ``start`` (normalised (n, 2), e.g. the model's projections of the same
    points) or from x = x_d; the points where it does not reach 1e-10 px fall back to
    CameraModel.undistort_points (and, where that fails too, keep their distorted
    position)."""
    xd = camera.to_normalized(points).T
    x = xd.copy() if start is None else np.array(start, dtype=np.float64).T
    tol = 1e-10 / max(camera.fx, camera.fy)
    dist = camera.dist_full[:5]
    for i in range(iterations + 1):
        u, v, (r2, L, _, _, _) = distort5(x[0], x[1], dist)
        res = np.stack([u, v]) - xd
        if i == iterations or np.abs(res).max() <= 0.01 * tol:
            break
        a, b, c = distort5_jacobian(x[0], x[1], dist, r2, L)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = x - np.stack([c * res[0] - b * res[1], a * res[1] - b * res[0]]) / (a * c - b * b)
    out = camera.to_pixels(x.T)
    bad = ~(np.abs(res).max(axis=0) <= tol)
    if bad.any():
        slow = camera.undistort_points(points[bad])
        out[bad] = np.where(np.isfinite(slow), slow, points[bad])
    return out


def _uncertainties(problem, cov, pose_var):
    """Standard deviations {name: std} of the intrinsics and distortion, (V, 6) of the poses,
    and the (10, 10) covariance of (fx, fy, cx, cy, skew, k1 .. k3), from the covariance of
    the free global parameters (ng, ng) and the variances of the poses (V, 6)."""
    nq, ng = len(problem.q0), problem.ng
    cov_intr = problem.M @ cov[:nq, :nq] @ problem.M.T
    std = dict(zip(INTRINSIC_NAMES, np.sqrt(np.maximum(np.diag(cov_intr), 0.0))))
    std_dist = np.zeros(5)
    std_dist[problem.dist_free] = np.sqrt(np.maximum(np.diag(cov)[nq:ng], 0.0))
    std.update(zip(("k1", "k2", "p1", "p2", "k3"), std_dist))
    std_ext = np.sqrt(np.maximum(pose_var, 0.0))
    T = np.zeros((10, ng))                              # free global parameters -> named
    T[:5, :nq] = problem.M
    T[5 + problem.dist_free, nq + np.arange(len(problem.dist_free))] = 1.0
    return std, std_ext, T @ cov @ T.T


def _projection_matrices(problem, planar, imgs, camera, Rs, tvecs):
    """Step 2: P_i by normalised DLT on the undistorted control points (eq. 27), the
    undistortion and the homographies' refinement started from the calibrated model (its
    projections, K [r1 r2 t]); with their reprojection rms on those points (V,) and their
    deviation from K [R_i t_i] (V,)."""
    Xc = Rs[:, :, :2] @ problem.padded.X + tvecs[:, :, None]
    model = problem.padded.unpad(Xc[:, :2] / Xc[:, 2:3])                  # (n, 2) normalised
    und = np.split(_undistort_near(camera, np.concatenate(imgs), model),
                   np.cumsum(problem.counts)[:-1])
    Q = camera.K @ np.concatenate([Rs, tvecs[:, :, None]], axis=2)        # K [R t]
    Ps = planar_projection_matrices(planar, und, camera.K, start=Q[:, :, [0, 1, 3]])
    q = np.einsum("nij,nj->ni", Ps[problem.view][:, :, [0, 1, 3]],
                  np.column_stack([problem.X[:, :2], np.ones(len(problem.X))]))
    e = q[:, :2] / q[:, 2:3] - np.concatenate(und)
    p_rms = np.sqrt(np.add.reduceat(np.sum(e * e, axis=1), problem.starts) / problem.counts)
    return Ps, p_rms, compare_up_to_scale_many(Ps, Q)


def _planar_views(object_points, image_points, names):
    """The views as (planar target points (N_i, 2), image points (N_i, 2), names), checked:
    at least MIN_VIEWS views of MIN_POINTS points, as many of each, Z = 0."""
    names = None if names is None else [str(n) for n in names]
    imgs = _view_arrays(image_points, "image_points", 2, names)
    n_views = len(imgs)
    if names is not None and len(names) != n_views:
        raise ValueError(f"names: expected {n_views} names (one per view), got {len(names)}")
    names = names or [f"view {i}" for i in range(n_views)]
    if n_views < MIN_VIEWS:
        raise ValueError(f"image_points: expected at least {MIN_VIEWS} views, got {n_views}")
    objs = _view_arrays(object_points, "object_points", 3, names, n_views)
    if len(objs) != n_views:
        raise ValueError(f"object_points: expected {n_views} views (as image_points), got "
                         f"{len(objs)}")
    planar = []
    for name, o, m in zip(names, objs, imgs):
        if len(o) != len(m):
            raise ValueError(f"{name}: expected as many image points as object points "
                             f"({len(o)}), got {len(m)}")
        if len(o) < MIN_POINTS:
            raise ValueError(f"{name}: expected at least {MIN_POINTS} points, got {len(o)}")
        if o.shape[1] == 3:
            if np.any(o[:, 2] != 0):
                raise ValueError(f"{name}: expected a planar target with Z = 0, got |Z| up to "
                                 f"{np.abs(o[:, 2]).max():.3g}")
            o = o[:, :2]
        planar.append(o)
    return planar, imgs, names


def calibrate(object_points, image_points, image_size, distortion="k1k2p1p2k3", fix_skew=True,
              fix_principal_point=False, fix_aspect_ratio=False, names=None, model="camera"):
    """Calibrate a camera from views of a planar target (seed note, Steps 1 and 2).

    Three views of a 9x6 board by a known camera give it back:

    >>> import numpy as np
    >>> from gpudist.models.rotations import rodrigues
    >>> board = np.array([[x, y] for y in range(6) for x in range(9)], float) * 25.0
    >>> cam = CameraModel([[800, 0, 319.5], [0, 800, 239.5], [0, 0, 1]], [-0.1, 0.05])
    >>> poses = [((0.3, 0, 0), (-100, -60, 600)), ((0, 0.3, 0.1), (-100, -60, 650)),
    ...          ((-0.2, -0.25, 0), (-100, -60, 550))]
    >>> views = [cam.project(np.column_stack([board, np.zeros(54)]), rodrigues(r), t)
    ...          for r, t in poses]
    >>> res = calibrate(board, views, image_size=(640, 480), distortion="k1k2")
    >>> np.round(res.K, 3).tolist(), np.round(res.dist[:2], 4).tolist(), res.rms < 1e-6
    ([[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]], [-0.1, 0.05], True)

    Parameters
    ----------
    object_points : (N, 2) or (N, 3) array (the same target in every view), or a sequence of
        such arrays, one per view; target coordinates with Z = 0 (any unit: it sets the unit
        of t).
    image_points : sequence of V (N_i, 2) arrays (or a (V, N, 2) array): the observed pixels.
    image_size : (w, h)
    distortion : {"k1k2", "k1k2p1p2", "k1k2p1p2k3"}
        The distortion coefficients estimated; the others are held at zero.
    fix_skew : bool
        Hold skew at 0 (OpenCV's model); False estimates it (Zhang's).
    fix_principal_point : bool
        Hold the principal point at the image centre ((w - 1) / 2, (h - 1) / 2).
    fix_aspect_ratio : bool
        Hold fx = fy.
    names : sequence of str, optional
        View names used in error messages and the report (default "view i").
    model : {"camera", "fisheye"}
        The pinhole camera with ``distortion``, or the Kannala-Brandt fisheye (cv::fisheye's
        k1..k4; ``distortion`` does not apply; see :mod:`gpudist.calib.fisheye`).

    Returns
    -------
    CalibrationResult
        ``.K``, ``.dist``, ``.rms``, ``.R``, ``.t``, ``.P``, ``.per_view_rms``, ``.std``,
        ``.report()``.

    Raises
    ------
    ValueError
        Fewer than 3 views, mismatched point counts, non-finite points, non-planar or
        degenerate targets; the message names the view.
    """
    image_size = as_size(image_size, "image_size")
    choice(distortion, "distortion", tuple(DISTORTIONS))
    choice(model, "model", ("camera", "fisheye"))
    planar, imgs, names = _planar_views(object_points, image_points, names)
    if model == "fisheye":
        from .fisheye import calibrate_fisheye
        return calibrate_fisheye(planar, imgs, image_size, names, fix_skew, fix_principal_point,
                                 fix_aspect_ratio)

    for what, sets in (("target", planar), ("image", imgs)):
        _check_spread(names, sets, what)
    check_views(imgs, image_size, names)

    # Step 1a: homographies (DLT: a start, the refinement below sees every parameter),
    # closed-form intrinsics, extrinsics (Zhang sec. 3.1)
    Hs = find_homographies(planar, imgs, refine=False)
    K0 = _initial_intrinsics(Hs, image_size, fix_skew, fix_principal_point, fix_aspect_ratio)
    R0, tvecs0 = extrinsics_from_homographies(K0, Hs)
    rvecs0 = np.array([rotation_vector(R) for R in R0])
    # Step 1b: refinement of everything (eq. 26)
    problem = Problem(planar, imgs, K0, np.zeros(5), rvecs0, tvecs0, distortion, fix_skew,
                      fix_principal_point, fix_aspect_ratio)
    sol = problem.solve()
    intr, dist, rvecs, tvecs = problem.unpack(sol.x)
    fx, fy, cx, cy, s = intr
    K = np.array([[fx, s, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    res = sol.fun.reshape(-1, 2)
    sq = np.sum(res * res, axis=1)
    rms = float(np.sqrt(sq.mean()))
    check_solution(K, rms, image_size)
    splits = np.cumsum(problem.counts)[:-1]
    per_view = np.sqrt(np.add.reduceat(sq, problem.starts) / problem.counts)
    sigma2, inv = problem.covariance_blocks(sol.x, sol.normal)
    std, std_ext, cov_named = _uncertainties(
        problem, sigma2 * inv.Sinv, sigma2 * np.einsum("vii->vi", inv.pose_blocks()))
    camera = CameraModel(K, dist, image_size)
    Rs = rodrigues_many(rvecs)
    Ps, p_rms, p_dev = _projection_matrices(problem, planar, imgs, camera, Rs, tvecs)
    return CalibrationResult(
        camera=camera, rms=rms, per_view_rms=per_view, rvecs=rvecs, tvecs=tvecs, R=Rs,
        P=Ps, projection_rms=p_rms, projection_deviation=p_dev,
        std=std, std_extrinsics=std_ext, names=list(names), distortion=distortion,
        fixed={"skew": bool(fix_skew), "principal_point": bool(fix_principal_point),
               "aspect_ratio": bool(fix_aspect_ratio)},
        n_points=int(len(res)), iterations=int(sol.nfev), initial_K=K0,
        covariance_fn=lambda: sigma2 * inv.dense(),
        homographies=np.array(Hs), image_points=imgs, residuals=np.split(res, splits),
        covariance_named=cov_named)


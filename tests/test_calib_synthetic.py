"""Calibration on synthetic cameras and boards: exact recovery without noise, standard
deviations consistent with the scatter under noise, the analytic Jacobian, the steps
(homography, Zhang's closed form, extrinsics, DLT projection matrices) and bad input."""
import numpy as np
import pytest

from calib_synth import DIST_TRUE, K_TRUE, SIZE, dataset
from gpudist.calib import calibrate
from gpudist.calib.homography import apply_homography, find_homography, homography_dlt
from gpudist.calib.projection import compare_up_to_scale, dlt_projection, projection_matrix, \
    refine_projection
from gpudist.calib.refine import Problem
from gpudist.calib.zhang import extrinsics_from_homography, intrinsics_from_homographies
from gpudist.models.camera import CameraModel
from gpudist.models.rotations import rodrigues

OPTIONS = {"k1k2": np.r_[DIST_TRUE[:2], 0, 0, 0], "k1k2p1p2": np.r_[DIST_TRUE[:4], 0],
           "k1k2p1p2k3": DIST_TRUE}


def _rel(a, b, scale):
    return np.max(np.abs(np.asarray(a) - b) / np.maximum(np.abs(b), scale))


@pytest.mark.parametrize("fix_skew", [True, False])
@pytest.mark.parametrize("distortion", list(OPTIONS))
def test_noise_free_recovery(distortion, fix_skew):
    K = K_TRUE.copy()
    if not fix_skew:
        K[0, 1] = 0.7
    dist = OPTIONS[distortion]
    cam, board, views, images = dataset(K=K, dist=dist)
    res = calibrate(board, images, SIZE, distortion=distortion, fix_skew=fix_skew)
    # every parameter to 1e-6 relative (absolute on the scale of the parameter's kind where
    # the true value is zero or small)
    assert _rel(res.K, K, 1.0) < 1e-6
    assert _rel(res.dist, dist, 1e-2) < 1e-6
    for i, (rvec, t, _) in enumerate(views):
        assert _rel(res.rvecs[i], rvec, 1e-2) < 1e-6
        assert _rel(res.t[i], t, 1.0) < 1e-6
        np.testing.assert_allclose(res.R[i], rodrigues(rvec), atol=1e-9)
        # Step 2: P_i ~ A [R_i t_i]
        assert res.projection_deviation[i] < 1e-9
        assert compare_up_to_scale(res.P[i], K @ np.column_stack([rodrigues(rvec), t])) < 1e-9
    assert res.rms < 1e-9 and np.all(res.projection_rms < 1e-9)
    assert res.camera.image_size == SIZE


def test_noise_consistent_with_reported_std():
    """Monte Carlo: the scatter of the estimates over noise draws matches the standard
    deviations reported from the Jacobian (seeded; 40 draws give the sample std to +-11%)."""
    cam, board, views, _ = dataset(seed=7)
    rng = np.random.default_rng(2024)
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    truth = np.r_[cam.fx, cam.fy, cam.cx, cam.cy, cam.dist]
    est, std = [], []
    for _ in range(40):
        noisy = [uv + rng.normal(scale=0.5, size=uv.shape) for _, _, uv in views]
        res = calibrate(board, noisy, SIZE)
        est.append(np.r_[res.camera.fx, res.camera.fy, res.camera.cx, res.camera.cy,
                         res.dist])
        std.append([res.std[n] for n in names])
        assert 0.65 < res.rms < 0.75                 # 2-D rms of sigma = 0.5 per axis: 0.71
    est, std = np.array(est), np.array(std)
    ratio = est.std(axis=0, ddof=1) / std.mean(axis=0)
    assert np.all((ratio > 0.6) & (ratio < 1.5)), dict(zip(names, ratio))
    assert 0.8 < ratio.mean() < 1.25, ratio
    # unbiased: the mean error is within 4 standard errors of zero
    z = (est.mean(axis=0) - truth) / (std.mean(axis=0) / np.sqrt(len(est)))
    assert np.all(np.abs(z) < 4), dict(zip(names, z))


def test_analytic_jacobian_matches_finite_differences():
    cam, board, views, images = dataset(seed=3, n_views=4)
    rv = np.array([v[0] for v in views]) + 0.01
    tv = np.array([v[1] for v in views]) + 1.0
    Kp = K_TRUE.copy()
    Kp[0, 1] = 0.3
    prob = Problem([board] * 4, images, Kp, DIST_TRUE * 0.9, rv, tv, "k1k2p1p2k3",
                   fix_skew=False)
    x = prob.x0
    J = prob.jacobian(x, sparse=True).toarray()
    np.testing.assert_array_equal(J, prob.jacobian(x, sparse=False))
    num = np.empty_like(J)
    for k in range(x.size):
        h = 1e-6 * max(abs(x[k]), 1e-2)
        e = np.zeros_like(x)
        e[k] = h
        num[:, k] = (prob.residuals(x + e) - prob.residuals(x - e)) / (2 * h)
    scale = np.abs(num).max(axis=0) + 1e-12
    assert np.max(np.abs(J - num) / scale) < 1e-5
    # the view blocks are sparse: a point depends on its own view's 6 parameters only
    S = prob.jacobian(x, sparse=True)
    assert S.nnz == J.shape[0] * (prob.ng + 6)


@pytest.mark.parametrize("fix", ["principal_point", "aspect_ratio"])
def test_fixed_principal_point_and_aspect(fix):
    K = K_TRUE.copy()
    if fix == "principal_point":
        K[0, 2], K[1, 2] = (SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2
    else:
        K[1, 1] = K[0, 0]
    cam, board, views, images = dataset(K=K)
    res = calibrate(board, images, SIZE, **{f"fix_{fix}": True})
    assert _rel(res.K, K, 1.0) < 1e-6 and _rel(res.dist, DIST_TRUE, 1e-2) < 1e-6
    if fix == "principal_point":
        assert res.std["cx"] == 0 and res.std["cy"] == 0
        assert res.K[0, 2] == (SIZE[0] - 1) / 2
    else:
        assert res.K[0, 0] == res.K[1, 1]
        assert res.std["fx"] == res.std["fy"] > 0


def test_homography_dlt_and_refinement(rng):
    src = rng.uniform(-50, 50, size=(60, 2))
    H = np.array([[1.2, 0.1, 300.0], [-0.05, 0.9, 200.0], [1e-4, -2e-4, 1.0]])
    dst = apply_homography(H, src)
    for est in (homography_dlt(src, dst), find_homography(src, dst)):
        np.testing.assert_allclose(est / est[2, 2], H, rtol=1e-9, atol=1e-12)
    noisy = dst + rng.normal(scale=0.5, size=dst.shape)
    e_dlt = np.linalg.norm(apply_homography(homography_dlt(src, noisy), src) - noisy)
    e_ref = np.linalg.norm(apply_homography(find_homography(src, noisy), src) - noisy)
    assert e_ref <= e_dlt                            # refinement lowers the geometric error


def test_zhang_closed_form_and_extrinsics():
    K = K_TRUE.copy()
    K[0, 1] = 1.5
    cam, board, views, images = dataset(K=K, dist=np.zeros(5))
    Hs = [find_homography(board, m) for m in images]
    np.testing.assert_allclose(intrinsics_from_homographies(Hs, fix_skew=False), K,
                               rtol=1e-8, atol=1e-6)
    A0 = intrinsics_from_homographies(Hs, fix_skew=True)
    assert A0[0, 1] == 0 and abs(A0[0, 0] / K[0, 0] - 1) < 0.01
    for H, (rvec, t, _) in zip(Hs, views):
        R, tt = extrinsics_from_homography(K, H)
        np.testing.assert_allclose(R, rodrigues(rvec), atol=1e-8)
        np.testing.assert_allclose(tt, t, rtol=1e-8)


def test_dlt_projection_on_a_3d_target(rng):
    """The general (non-planar) DLT of eq. 27 recovers A [R t] up to scale."""
    P = K_TRUE @ np.column_stack([rodrigues([0.2, -0.1, 0.3]), [10.0, -20.0, 600.0]])
    X = rng.uniform(-100, 100, size=(40, 3))
    q = np.column_stack([X, np.ones(40)]) @ P.T
    u = q[:, :2] / q[:, 2:3]
    assert compare_up_to_scale(dlt_projection(X, u), P) < 1e-9
    noisy = u + rng.normal(scale=0.3, size=u.shape)
    Pn = projection_matrix(X, noisy)
    assert compare_up_to_scale(Pn, P) < 1e-2
    assert compare_up_to_scale(refine_projection(Pn, X, noisy), P) < 1e-2
    with pytest.raises(ValueError, match="planar target"):
        projection_matrix(np.column_stack([X[:, :2], np.zeros(40)]), u)


def test_inputs_are_not_modified():
    cam, board, views, images = dataset()
    before = [m.copy() for m in images], board.copy()
    calibrate(board, images, SIZE)
    for a, b in zip(images, before[0]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(board, before[1])


def test_bad_input_names_the_view():
    cam, board, views, images = dataset(n_views=4)
    names = ["a.png", "b.png", "c.png", "d.png"]
    with pytest.raises(ValueError, match="at least 3 views, got 2"):
        calibrate(board, images[:2], SIZE)
    short = [m.copy() for m in images]
    short[2] = short[2][:-1]
    with pytest.raises(ValueError, match=r"c\.png: expected as many image points as object "
                                         r"points \(70\), got 69"):
        calibrate(board, short, SIZE, names=names)
    bad = [m.copy() for m in images]
    bad[1][5, 0] = np.nan
    with pytest.raises(ValueError, match="view 1: expected finite points.*index 5"):
        calibrate(board, bad, SIZE)
    with pytest.raises(ValueError, match="view 0: expected a planar target with Z = 0"):
        calibrate(np.column_stack([board, np.ones(len(board))]), images, SIZE)
    with pytest.raises(ValueError, match=r"view 3: expected shape \(N, 2\)"):
        calibrate(board, images[:3] + [np.zeros((70, 3))], SIZE)
    line = np.column_stack([np.arange(70.0), np.zeros(70)])
    with pytest.raises(ValueError, match="view 0: expected target points spanning a plane"):
        calibrate(line, images, SIZE)
    flat = [m.copy() for m in images]
    flat[2][:, 1] = 0.5 * flat[2][:, 0] + 10.0               # the board seen edge-on, in frame
    with pytest.raises(ValueError, match="c.png: expected image points spanning a plane"):
        calibrate(board, flat, SIZE, names=names)
    with pytest.raises(ValueError, match="view 1: expected image points.*coincident"):
        calibrate(board, [images[0], np.full_like(images[1], 5.0)] + images[2:], SIZE)
    with pytest.raises(ValueError, match="distortion: expected one of"):
        calibrate(board, images, SIZE, distortion="k1k2k3")
    with pytest.raises(TypeError, match="image_size"):
        calibrate(board, images, 640)
    with pytest.raises(ValueError, match="names: expected 4 names"):
        calibrate(board, images, SIZE, names=names[:3])


def test_result_report_and_camera():
    cam, board, views, images = dataset(noise=0.2)
    res = calibrate(board, images, SIZE, names=[f"img{i}.png" for i in range(len(images))])
    text = res.report()
    for needle in ("rms reprojection error", "fx", "k3", "img7.png", "rejected views: none",
                   "+-"):
        assert needle in text
    assert isinstance(res.camera, CameraModel) and res.camera.image_size == SIZE
    assert res.P.shape == (len(images), 3, 4) and res.per_view_rms.shape == (len(images),)
    assert res.rms == pytest.approx(np.sqrt(np.mean(res.per_view_rms ** 2)), rel=1e-12)


def test_public_names():
    """The names outside checks use, exactly as documented."""
    import gpudist
    cam, board, views, images = dataset(seed=5, n_views=5)
    res = gpudist.calibrate(board, images, image_size=SIZE, distortion="k1k2p1p2k3",
                            fix_skew=True)
    assert res.K.shape == (3, 3) and res.dist.shape == (5,) and res.rms < 1e-9
    assert res.P.shape == (5, 3, 4) and len(res.R) == 5 and res.t.shape == (5, 3)
    assert isinstance(res.camera, gpudist.CameraModel)
    assert {"calibrate", "find_chessboard", "CameraModel"} <= set(gpudist.__all__)
    assert gpudist.find_chessboard(np.zeros((60, 80), np.uint8), (4, 3)) is None
    u = gpudist.Undistorter(res.camera, size=SIZE)
    assert u.map.shape == (480, 640, 2)


def test_sparse_solver_path_agrees_with_dense(monkeypatch):
    """Large problems go to least_squares' trust-region solver on the CSR Jacobian; forced
    here on a small one, it reaches the dense Levenberg-Marquardt solution."""
    import gpudist.calib.refine as refine
    cam, board, views, images = dataset(seed=7, noise=0.3)
    dense = calibrate(board, images, SIZE)
    monkeypatch.setattr(refine, "DENSE_LIMIT", 0)
    sparse = calibrate(board, images, SIZE)
    assert sparse.rms == pytest.approx(dense.rms, rel=1e-10)
    np.testing.assert_allclose(sparse.K, dense.K, rtol=1e-7)
    np.testing.assert_allclose(sparse.dist, dense.dist, atol=1e-7)
    exact = calibrate(board, dataset(seed=7)[3], SIZE)
    assert _rel(exact.K, K_TRUE, 1.0) < 1e-6 and _rel(exact.dist, DIST_TRUE, 1e-2) < 1e-6


def test_pose_uncertainties_are_the_dense_covariance_diagonal():
    """The poses' standard deviations come from the Schur blocks alone; the dense covariance,
    assembled on first use, holds the same numbers on its diagonal."""
    _, board, _, images = dataset(seed=3, n_views=6, noise=0.3)
    res = calibrate(board, images, SIZE)
    cov = res.covariance
    ng = cov.shape[0] - 6 * len(images)
    np.testing.assert_allclose(res.std_extrinsics.reshape(-1), np.sqrt(np.diag(cov)[ng:]),
                               rtol=1e-9)
    assert res.covariance is cov
    assert res.std["fx"] == pytest.approx(np.sqrt(cov[0, 0]), rel=1e-9)

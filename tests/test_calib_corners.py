"""Chessboard corners on rendered truth (gpudist.calib.render, gpudist.calib.corners), the
Schur-complement solver against scipy's, the batched homographies, and the report."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from gpudist.calib import board_points, calibrate
from gpudist.calib.corners import refine_corners
from gpudist.calib.homography import find_homographies, find_homography
from gpudist.calib.lm import schur_inverse
from gpudist.calib.refine import Problem
from gpudist.calib.render import _board_coordinates, render_chessboard
from gpudist.models.camera import CameraModel
from gpudist.models.rotations import rodrigues

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calib_synth import SIZE, dataset  # noqa: E402

CAM = CameraModel([[300.0, 0, 161.0], [0, 299.0, 118.5], [0, 0, 1]],
                  (-0.2, 0.05, 0.001, -0.0005, 0.0), (320, 240))
POSES = [((0.35, -0.25, 0.05), (-3.0, -2.0, 11.0)), ((-0.3, 0.4, -0.1), (-2.2, -1.8, 10.0))]


@pytest.fixture(scope="module")
def views():
    return [render_chessboard(CAM, r, t, (6, 4), blur=0.8, noise=2.0, supersample=3, seed=k)
            for k, (r, t) in enumerate(POSES)]


def test_render_is_seeded_and_its_map_exact():
    a = render_chessboard(CAM, *POSES[0], (6, 4), supersample=2, seed=3)
    b = render_chessboard(CAM, *POSES[0], (6, 4), supersample=2, seed=3)
    np.testing.assert_array_equal(a.image, b.image)
    assert a.image.dtype == np.uint8 and a.image.shape == (240, 320)
    np.testing.assert_allclose(a.corners, CAM.project(board_points((6, 4)), *POSES[0]))
    # the bilinear board coordinates agree with the exact ray-plane intersection
    R, t = rodrigues(POSES[0][0]), np.array(POSES[0][1])
    uv, _ = _board_coordinates(CAM, R, t, (320, 240), 3)
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, 240 * 3, 50), rng.integers(0, 320 * 3, 50)
    px = np.column_stack([(j + 0.5) / 3 - 0.5, (i + 0.5) / 3 - 0.5])
    xy, _ = CAM.undistort(CAM.to_normalized(px), tol=1e-12)
    ray = np.column_stack([xy, np.ones(50)]) @ R
    o = -R.T @ t
    exact = o[:2] + (-o[2] / ray[:, 2])[:, None] * ray[:, :2]
    ok = np.isfinite(uv[i, j]).all(axis=1)
    # board units; a square is about 25 px here, so 4e-5 units is 1e-3 px
    assert ok.sum() > 10 and np.abs(uv[i, j][ok] - exact[ok]).max() < 4e-5


def test_fit_beats_opencv_on_truth(views):
    cv2 = pytest.importorskip("cv2")
    ours, csp, sb = [], [], []
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    for v in views:
        found, c = cv2.findChessboardCorners(v.image, (6, 4))
        assert found
        c = c.reshape(-1, 2).astype(np.float64)
        c = c[::-1].copy() if c[0].sum() > c[-1].sum() else c
        fit = refine_corners(v.image, c, (6, 4))
        assert fit.ok.all() and set(fit.reason) == {""}
        ours.append(fit.points - v.corners)
        for half in (2, 5):
            s = cv2.cornerSubPix(v.image, c.astype(np.float32).copy(), (half, half), (-1, -1),
                                 crit).reshape(-1, 2)
            csp.append((half, s - v.corners))
        ok, s = cv2.findChessboardCornersSB(v.image, (6, 4), flags=cv2.CALIB_CB_ACCURACY)
        if ok:
            s = s.reshape(-1, 2)
            sb.append((s[::-1] if s[0].sum() > s[-1].sum() else s) - v.corners)

    def rms(errs):
        return float(np.sqrt(np.mean(np.sum(np.concatenate(errs) ** 2, axis=1))))

    best = min([rms([e for h, e in csp if h == half]) for half in (2, 5)] +
               ([rms(sb)] if sb else []))
    assert rms(ours) < 0.03 and rms(ours) <= 0.8 * best, (rms(ours), best)


def test_fit_rejects_what_is_not_a_corner(views):
    v = views[0]
    start = v.corners.copy()
    start[0] = (5.0, 5.0)                  # background: no X-junction there
    fit = refine_corners(v.image, start, (6, 4))
    assert not fit.ok[0] and fit.reason[0] != ""
    np.testing.assert_array_equal(fit.points[0], start[0])     # left where it was
    assert fit.ok[1:].all()


def test_schur_solver_matches_scipy():
    _, board, _, images = dataset(seed=3, n_views=12, noise=0.3)
    res = calibrate(board, images, SIZE)
    p = Problem([board] * 12, images, res.initial_K, np.zeros(5),
                *[np.array(a) for a in (res.rvecs * 0.98, res.tvecs * 1.01)])
    a, b = p.solve(method="schur"), p.solve(method="scipy")
    ia, da, _, _ = p.unpack(a.x)
    ib, db, _, _ = p.unpack(b.x)
    # both converged: the flattest direction (cx here) is pinned to a few 1e-9 relative
    np.testing.assert_allclose(ia, ib, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(da, db, rtol=0, atol=1e-6)      # k3: std about 0.1
    assert np.sum(a.fun ** 2) <= np.sum(b.fun ** 2) * (1 + 1e-12)
    # the covariance by blocks is the dense inverse
    J = p.jacobian(a.x, sparse=False)
    inv = schur_inverse(*p.normal(a.x)[2:5])
    np.testing.assert_allclose(inv, np.linalg.inv(J.T @ J), rtol=1e-7,
                               atol=1e-9 * np.abs(inv).max())


def test_batched_homographies_match_one_by_one():
    _, board, _, images = dataset(seed=5, n_views=5, noise=0.3)
    srcs, dsts = [board] * 5, list(images)
    srcs[2], dsts[2] = board[7:], images[2][7:]             # a view with fewer points
    got = find_homographies(srcs, dsts)
    for H, s, d in zip(got, srcs, dsts):
        np.testing.assert_allclose(H, find_homography(s, d), atol=1e-8)


def test_report_files_and_numbers(tmp_path, views):
    pytest.importorskip("cv2")
    from gpudist.calib.report import write_report
    _, board, _, images = dataset(seed=7, n_views=6, noise=0.2)
    res = calibrate(board, images, SIZE, names=[f"v{i}.png" for i in range(6)])
    grey = np.zeros((480, 640), np.uint8)
    paths = write_report(res, tmp_path / "rep", images=[grey])
    names = sorted(p.name for p in paths)
    assert names == ["corners_v0.png", "coverage.png", "report.json", "residuals.png",
                     "uncertainty.png"]
    data = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert data["rms_px"] == pytest.approx(res.rms)
    assert [v["rms_px"] for v in data["per_view"]] == pytest.approx(list(res.per_view_rms))
    u = data["projection_uncertainty_px"]
    # corners of the frame are farther from the data than its centre
    assert 0 < u["median"] <= u["image_corner_max"] == u["max"]
    assert 0 < data["coverage_fraction"] < 1
    # an existing report is replaced only when asked, and nothing is written otherwise
    before = (tmp_path / "rep" / "report.json").read_bytes()
    with pytest.raises(FileExistsError, match="got existing residuals.png"):
        write_report(res, tmp_path / "rep")
    assert (tmp_path / "rep" / "report.json").read_bytes() == before
    assert len(write_report(res, tmp_path / "rep", overwrite=True)) == 4


def test_render_docstring_example_runs():
    import doctest

    import gpudist.calib.render as render
    assert doctest.testmod(render).failed == 0

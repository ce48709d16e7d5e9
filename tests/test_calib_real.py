"""Calibration on real data: Zhang's own (published result reproduced) and OpenCV's chessboard
photos (against cv2.calibrateCamera on the same corners); chessboard detection; the automatic
fit of Zhang's photos against his published camera."""
import numpy as np
import pytest

import gpudist
from gpudist import CameraModel
from gpudist.calib import board_points, calibrate, detect_boards, find_chessboard
from gpudist.evaluate import camera_agreement, straightness, unit_zoom

cv2 = pytest.importorskip("cv2")

#: Zhang 1998 (MSR-TR-98-71, section 5.1 / his web page), estimating skew and k1, k2
ZHANG_PUBLISHED = {"fx": 832.5, "fy": 832.53, "skew": 0.204494, "cx": 303.959, "cy": 206.585,
                   "k1": -0.228601, "k2": 0.190353}
#: absolute tolerances: a fraction of the last published digit where ours are that close
ZHANG_TOL = {"fx": 1e-3, "fy": 1e-3, "skew": 1e-5, "cx": 1e-3, "cy": 1e-3, "k1": 2e-6,
             "k2": 2e-6}


def _zhang(folder):
    # Model.txt: 64 lines (squares) x 4 corners (x y) in inches, Z = 0; dataN.txt: the same
    # 256 points observed in view N, same order
    model = np.loadtxt(folder / "Model.txt").reshape(-1, 2)
    views = [np.loadtxt(folder / f"data{i}.txt").reshape(-1, 2) for i in range(1, 6)]
    return model, views


def _zhang_camera():
    z = ZHANG_PUBLISHED
    return CameraModel([[z["fx"], z["skew"], z["cx"]], [0, z["fy"], z["cy"]], [0, 0, 1]],
                       [z["k1"], z["k2"], 0, 0], image_size=(640, 480))


@pytest.mark.slow
def test_automatic_fit_agrees_with_zhangs_published_calibration(shared_data):
    """fit_image on Zhang's five photos alone (no target model, no corners) against his
    published camera: within 1 px where his data lie, the frame's edge within 2 px, and the
    reported corner shift within 3 of its standard errors plus 1 px of his (measured: 0.70,
    1.15 px; 20.47 +- 0.18 against 20.69 px); his corner rows as straight as under his camera."""
    photos = [cv2.imread(str(shared_data / "zhang1998" / f"CalibIm{i}.png")) for i in range(1, 6)]
    res = gpudist.fit_image(photos)
    agree = camera_agreement(res.model, _zhang_camera(), (640, 480))
    assert res.fit.determined, res.fit.message
    assert agree["inside"] < 1.0 and agree["boundary"] < 2.0, agree
    assert abs(res.fit.corner_shift - agree["camera_shift"]) < 3 * res.fit.corner_shift_std + 1.0
    # Zhang's corners, which the fit never saw, lie on the rows and columns of his plane: as
    # straight under the fit as under his camera, made from them (0.104 against 0.108 px)
    model, views = _zhang(shared_data / "zhang1998")
    rows = [v[np.round(model[:, a], 4) == k] for v in views for a in (0, 1)
            for k in np.unique(np.round(model[:, a], 4))]
    unit = unit_zoom(res.model)
    fit_rms, zhang_rms = (straightness(None, [f(p) for p in rows]) for f in (
        unit.undistort_points, _zhang_camera().undistort_points))
    assert fit_rms < 1.05 * zhang_rms, (fit_rms, zhang_rms)


def test_zhang_published_result(shared_data):
    model, views = _zhang(shared_data / "zhang1998")
    assert model.shape == (256, 2) and all(v.shape == (256, 2) for v in views)
    res = calibrate(model, views, image_size=(640, 480), distortion="k1k2", fix_skew=False)
    c = res.camera
    got = {"fx": c.fx, "fy": c.fy, "skew": c.skew, "cx": c.cx, "cy": c.cy, "k1": c.dist[0],
           "k2": c.dist[1]}
    for name, value in ZHANG_PUBLISHED.items():
        assert abs(got[name] - value) <= ZHANG_TOL[name], (name, got[name], value)
    assert np.all(c.dist[2:] == 0)
    assert 0.3 < res.rms < 0.4
    # Step 2 on Zhang's data: P_i by DLT on the undistorted points agrees with A [R_i t_i]
    assert np.all(res.projection_deviation < 1e-3)
    assert np.all(res.projection_rms < 1.0)


def test_zhang_without_skew_matches_opencv(shared_data):
    model, views = _zhang(shared_data / "zhang1998")
    res = calibrate(model, views, (640, 480), distortion="k1k2")
    obj = [np.column_stack([model, np.zeros(256)]).astype(np.float32)] * 5
    flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    rms, K, dist, _, _ = cv2.calibrateCamera(obj, [v.astype(np.float32) for v in views],
                                             (640, 480), None, None, flags=flags,
                                             criteria=(3, 1000, 1e-15))
    assert res.rms == pytest.approx(rms, rel=1e-6)
    np.testing.assert_allclose(res.K, K, rtol=1e-5, atol=1e-6)


@pytest.fixture(scope="module")
def left_boards(shared_data):
    folder = shared_data / "chessboard_opencv"
    # OpenCV's own corner positions: the comparison with cv2.calibrateCamera is of the solvers
    return detect_boards(sorted(folder.glob("left*.jpg")), (9, 6), refine="opencv")


def test_chessboards_against_opencv(left_boards):
    det = left_boards
    assert len(det.names) == 13 and not det.rejected
    obj = board_points((9, 6))
    res = calibrate(obj, det.corners, det.image_size, names=det.names)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        [obj.astype(np.float32)] * 13, [c.astype(np.float32) for c in det.corners],
        det.image_size, None, None,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15))
    assert res.rms == pytest.approx(rms, rel=1e-6)
    np.testing.assert_allclose(res.K, K, rtol=1e-6)
    np.testing.assert_allclose(res.dist, dist.ravel(), rtol=0, atol=1e-5)
    for i in range(13):
        np.testing.assert_allclose(res.rvecs[i], rvecs[i].ravel(), atol=1e-5)
        np.testing.assert_allclose(res.t[i], tvecs[i].ravel(), atol=1e-4)
    assert res.rms < 0.5
    assert np.all(res.projection_deviation < 1e-2)
    assert "left14.jpg" in res.report()


def test_find_chessboard_order_and_refusal(shared_data):
    img = cv2.imread(str(shared_data / "chessboard_opencv" / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    before = img.copy()
    for detectors in (("sb",), ("classic",)):
        pts, name = find_chessboard(img, (9, 6), detectors=detectors, return_detector=True)
        assert name == detectors[0] and pts.shape == (54, 2)
        grid = pts.reshape(6, 9, 2)
        # row-major: steps along a row are alike, starting at the end nearest the top-left
        along = np.diff(grid, axis=1)
        cos = np.sum(along[:, 1:] * along[:, :-1], -1) / (
            np.linalg.norm(along[:, 1:], axis=-1) * np.linalg.norm(along[:, :-1], axis=-1))
        assert cos.min() > 0.95
        assert pts[0].sum() < pts[-1].sum()
    # the two detectors agree to a pixel, typically to a tenth of one
    a = find_chessboard(img, (9, 6), detectors=("sb",))
    b = find_chessboard(img, (9, 6), detectors=("classic",))
    gap = np.hypot(*(a - b).T)
    assert gap.max() < 1.0 and np.median(gap) < 0.2
    np.testing.assert_array_equal(img, before)
    # colour input; a wrong pattern and a blank image are not found
    assert find_chessboard(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), (9, 6)) is not None
    assert find_chessboard(np.full((480, 640), 128, np.uint8), (9, 6)) is None
    assert find_chessboard(img, (7, 7), detectors=("classic",)) is None


def test_detection_rejects_and_bad_input(tmp_path, shared_data):
    blank = np.full((480, 640), 200, np.uint8)
    det = detect_boards([blank, np.zeros((100, 100), np.uint8)], (9, 6),
                        names=["blank.png", "small.png"])
    assert det.names == [] and det.rejected == {
        "blank.png": "no 9x6 chessboard found", "small.png": "size 100x100, expected 640x480"}
    with pytest.raises(ValueError, match="pattern: expected at least 2x2"):
        find_chessboard(blank, (1, 6))
    with pytest.raises(TypeError, match="pattern"):
        find_chessboard(blank, 9)
    with pytest.raises(ValueError, match="detectors"):
        find_chessboard(blank, (9, 6), detectors=("fancy",))
    with pytest.raises(ValueError, match=r"grey image, got shape \(4, 4, 2\)"):
        find_chessboard(np.zeros((4, 4, 2), np.uint8), (9, 6))
    with pytest.raises(ValueError, match=r"grey image, got shape \(0, 5\)"):
        find_chessboard(np.zeros((0, 5), np.uint8), (9, 6))
    with pytest.raises(ValueError, match="finite pixel values"):
        find_chessboard(np.full((40, 40), np.nan, np.float32), (9, 6))
    assert board_points((3, 2), np.int64(25))[-1].tolist() == [50.0, 25.0, 0.0]
    for square in (True, 0, "25", np.nan):
        with pytest.raises(ValueError, match="square: expected a positive size"):
            board_points((3, 2), square)
    with pytest.raises(ValueError, match="x.png: not an image"):
        (tmp_path / "x.png").write_bytes(b"nope")
        detect_boards([tmp_path / "x.png"], (9, 6))


def test_bouguet_board_against_opencv(shared_data):
    """Caltech toolbox images (13x12 inner corners, 30 mm): 6 of the 20, k1 k2 p1 p2."""
    folder = shared_data / "calib_bouguet"
    det = detect_boards([folder / f"Image{i}.tif" for i in range(1, 7)], (13, 12),
                        refine="opencv")
    assert len(det.names) == 6
    obj = board_points((13, 12), 30.0)
    res = calibrate(obj, det.corners, det.image_size, distortion="k1k2p1p2")
    rms, K, dist, _, tvecs = cv2.calibrateCamera(
        [obj.astype(np.float32)] * 6, [c.astype(np.float32) for c in det.corners],
        det.image_size, None, None, flags=cv2.CALIB_FIX_K3,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15))
    assert res.rms == pytest.approx(rms, rel=1e-6)
    np.testing.assert_allclose(res.K, K, rtol=1e-6)
    np.testing.assert_allclose(res.dist, dist.ravel(), atol=1e-5)
    np.testing.assert_allclose(res.t, np.array(tvecs).reshape(6, 3), rtol=1e-5)


#: Bouguet's Caltech toolbox, first calibration example, its published Calib_Results.m
#: (fc, cc; pixel (0, 0) the centre of the top-left pixel)
BOUGUET_K = (657.462902987407233, 657.946729179114413, 303.136648967949213,
             242.569349480213276)


def _opencv_left_k(shared_data):
    """fx, fy, cx, cy of OpenCV's own calibration of left*.jpg (classic detector,
    cornerSubPix winSize (5, 5): avg_reprojection_error 0.196)."""
    fs = cv2.FileStorage(str(shared_data / "lens_profiles" / "opencv" / "left_camera.yml"),
                         cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    return (K[0, 0], K[1, 1], K[0, 2], K[1, 2]), fs.getNode("avg_reprojection_error").real()


@pytest.mark.slow
def test_our_corners_beat_opencv_on_real_sets(shared_data):
    """Issue targets: rms below OpenCV's best detector's, K no farther from the published
    reference than OpenCV's + 0.5 px (OpenCV: 0.03 px on left*.jpg, 1.87 px on Bouguet's)."""
    ref, opencv_rms = _opencv_left_k(shared_data)
    cases = [(sorted((shared_data / "chessboard_opencv").glob("left*.jpg")), (9, 6), 1.0,
              "k1k2p1p2k3", ref, opencv_rms, 0.03 + 0.5, 13),
             ([shared_data / "calib_bouguet" / f"Image{i}.tif" for i in range(1, 21)],
              (13, 12), 30.0, "k1k2p1p2", BOUGUET_K, 0.232, 1.87 + 0.5, 20)]
    for paths, pattern, square, dist, ref, rms_max, k_max, n in cases:
        det = detect_boards(paths, pattern)
        assert len(det.names) == n and not det.rejected
        res = calibrate(det.object_points(pattern, square), det.corners, det.image_size,
                        distortion=dist)
        k = np.array([res.K[0, 0], res.K[1, 1], res.K[0, 2], res.K[1, 2]])
        assert res.rms < rms_max, (paths[0].parent.name, res.rms)
        assert np.abs(k - ref).max() <= k_max, (paths[0].parent.name, k, ref)

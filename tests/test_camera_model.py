"""CameraModel: the Brown-Conrady model against OpenCV, the iterative inverse and its
convergence flag, framing, persistence, bad input."""
import json

import numpy as np
import pytest

from gpudist.models.camera import CameraModel
from gpudist.models.rotations import rodrigues, rotation_vector

cv2 = pytest.importorskip("cv2")

K = np.array([[800.0, 0.0, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.3, 0.12, 0.001, -0.002, -0.02])


@pytest.fixture
def cam():
    return CameraModel(K, DIST, (640, 480))


def test_project_matches_opencv(cam, rng):
    X = rng.normal(size=(200, 3)) + [0, 0, 6]
    rvec, t = np.array([0.1, -0.2, 0.3]), np.array([0.1, 0.2, 0.3])
    ours = cam.project(X, rvec, t)
    theirs = cv2.projectPoints(X, rvec, t, K, DIST)[0].reshape(-1, 2)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    # rotation matrix or vector, and the plane form (N, 2)
    np.testing.assert_array_equal(cam.project(X, rodrigues(rvec), t), ours)
    plane = X[:, :2]
    np.testing.assert_allclose(cam.project(plane, rvec, t),
                               cam.project(np.column_stack([plane, np.zeros(200)]), rvec, t))


def test_skew_enters_the_pixel_map():
    Ks = K.copy()
    Ks[0, 1] = 2.5
    cam = CameraModel(Ks, DIST)
    xy = np.array([[0.1, 0.2]])
    d = cam.distort(xy)
    np.testing.assert_allclose(cam.to_pixels(d), [[800 * d[0, 0] + 2.5 * d[0, 1] + 320,
                                                   790 * d[0, 1] + 240]])
    np.testing.assert_allclose(cam.to_normalized(cam.to_pixels(d)), d, atol=1e-15)


def test_undistort_round_trip_and_opencv(cam, rng):
    pts = rng.uniform([0, 0], [640, 480], size=(2000, 2))
    und, ok = cam.undistort_points(pts, return_converged=True)
    assert ok.all()
    # the convergence test is 1e-10 px on the forward residual
    assert np.abs(cam.distort_points(und) - pts).max() <= 2e-10
    cv = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, DIST, P=K,
                             criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200,
                                       1e-15)).reshape(-1, 2)
    np.testing.assert_allclose(und, cv, rtol=0, atol=1e-7)


def test_undistort_flags_points_beyond_the_fold():
    # strong barrel: the forward radius r L(r) peaks at r^2 = 1/(3*0.4), distorted r ~ 0.61
    cam = CameraModel(K, [-0.4, 0.0, 0, 0, 0])
    assert cam.fold_radius2 == pytest.approx(1 / 1.2)
    rd = np.array([0.1, 0.5, 0.6, 0.7, 1.0])      # normalised distorted radii
    xy, ok = cam.undistort(np.column_stack([rd, np.zeros(5)]))
    np.testing.assert_array_equal(ok, [True, True, True, False, False])
    assert np.isnan(xy[~ok]).all()
    np.testing.assert_allclose(cam.distort(xy[ok]), np.column_stack([rd, np.zeros(5)])[ok],
                               atol=1e-12)
    # beyond the fold distort_points has no source
    pix = cam.to_pixels(np.array([[0.95, 0.0], [0.5, 0.0]]))
    src = cam.distort_points(pix)
    assert np.isnan(src[0]).all() and np.isfinite(src[1]).all()


def test_rotation_vector_round_trip(rng):
    for v in [rng.normal(size=3) for _ in range(20)] + [np.zeros(3), np.array([np.pi, 0, 0]),
                                                        np.array([0, 3.14159, 0.001])]:
        R = rodrigues(v)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(rodrigues(rotation_vector(R)), R, atol=1e-9)
        np.testing.assert_allclose(R, cv2.Rodrigues(v)[0], atol=1e-12)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_optimal_new_camera_matrix_matches_opencv(cam, alpha):
    ours = cam.optimal_new_camera_matrix(alpha)
    theirs = cv2.getOptimalNewCameraMatrix(K, DIST, (640, 480), alpha)[0]
    # OpenCV samples a coarser boundary; the dense one agrees to a small fraction of a pixel
    np.testing.assert_allclose(ours, theirs, rtol=2e-4, atol=0.05)


def test_framing_survives_strong_distortion():
    """Corners beyond the fold: the boundary of the valid region replaces them, no failure."""
    cam = CameraModel([[300, 0, 320], [0, 300, 240], [0, 0, 1]], [-0.45, 0.0, 0, 0, 0],
                      (640, 480))
    xd = cam.to_normalized(np.array([[0.0, 0.0]]))
    assert not cam.undistort(xd)[1][0]             # the corner itself has no inverse
    sides = cam.valid_boundary()
    for side in sides:
        assert np.isfinite(side).all()
        np.testing.assert_array_less(np.sum(side ** 2, axis=1), cam.fold_radius2 + 1e-9)
    for alpha in (0.0, 1.0):
        N = cam.optimal_new_camera_matrix(alpha)
        assert np.isfinite(N).all() and N[0, 0] > 0
    for mode in ("fit", "crop"):
        assert np.isfinite(cam.output_camera_matrix(mode=mode)).all()


def test_json_and_opencv_round_trip(cam, tmp_path):
    path = tmp_path / "camera.json"
    cam.save(path)
    data = json.loads(path.read_text())
    assert data["type"] == "CameraModel" and data["dist"]["k1"] == DIST[0]
    back = CameraModel.load(path)
    assert back == cam and hash(back) == hash(cam)
    Kc, dc = cam.to_opencv()
    assert CameraModel.from_opencv(Kc, dc.reshape(1, 5), (640, 480)) == cam
    # OpenCV's 4- and 8-coefficient forms, zeros beyond k3
    assert CameraModel.from_opencv(K, DIST[:4]).dist[4] == 0
    assert CameraModel.from_opencv(K, np.r_[DIST, 0, 0, 0]).dist.tolist() == DIST.tolist()
    assert not CameraModel.from_opencv(K, None).dist.any()          # OpenCV's "no distortion"
    assert CameraModel.from_opencv(K, DIST.reshape(5, 1)).dist.tolist() == DIST.tolist()
    with pytest.raises(TypeError, match="distCoeffs"):
        CameraModel.from_opencv(K, ["k1"])
    assert not list(tmp_path.glob(".*tmp*"))


def test_inputs_are_not_modified_and_are_read_only(cam):
    pts = np.array([[10.0, 20.0], [30.0, 40.0]])
    before = pts.copy()
    cam.undistort_points(pts)
    cam.distort_points(pts)
    np.testing.assert_array_equal(pts, before)
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0


@pytest.mark.parametrize("K_bad, dist, match", [
    (np.eye(2), DIST, r"K: expected shape \(3, 3\)"),
    ([[800, 0, 320], [0, -790, 240], [0, 0, 1]], DIST, "positive focal"),
    ([[800, 0, 320], [1, 790, 240], [0, 0, 1]], DIST, "upper-triangular"),
    ([[np.nan, 0, 320], [0, 790, 240], [0, 0, 1]], DIST, "finite"),
    (K, [0.1, 0.2, 0.3], "dist: expected"),
    (K, np.r_[DIST, 0.1], "4, 5, 8, 12 or 14 values"),
    (K, [0.1, np.inf], "finite"),
])
def test_bad_parameters(K_bad, dist, match):
    with pytest.raises(ValueError, match=match):
        CameraModel(K_bad, dist)


def test_bad_descriptions(cam):
    with pytest.raises(ValueError, match="type 'CameraModel'"):
        CameraModel.from_dict({"type": "RadialModel"})
    with pytest.raises(ValueError, match="lacks dist"):
        CameraModel.from_dict({"type": "CameraModel", "K": K.tolist()})
    with pytest.raises(ValueError, match="keys among"):
        CameraModel.from_dict({"type": "CameraModel", "K": K.tolist(), "dist": {"k9": 1}})
    for alpha in (1.5, True, "0"):
        with pytest.raises(ValueError, match="alpha"):
            cam.optimal_new_camera_matrix(alpha)
    with pytest.raises(TypeError, match="object_points: expected an"):
        cam.project([[1.0, 2.0, 3.0], [1.0, 2.0]])
    with pytest.raises(ValueError, match="has no image_size"):
        CameraModel(K, DIST).valid_boundary()
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        cam.undistort_points(np.zeros((3, 3)))
    for tol in (0.0, -1e-3, "1e-10", np.nan):
        with pytest.raises(ValueError, match="tol: expected a positive"):
            cam.undistort_points([[10.0, 20.0]], tol=tol)


def test_rescaled_keeps_the_lens(cam):
    big = cam.rescaled((1280, 960))
    assert big.image_size == (1280, 960) and np.array_equal(big.dist, cam.dist)
    X = np.array([[0.1, -0.2, 3.0], [0.5, 0.4, 2.0]])
    # the same ray lands on the same spot of the image, in the pixel-centre convention
    np.testing.assert_allclose(big.project(X), 2 * (cam.project(X) + 0.5) - 0.5, atol=1e-12)
    with pytest.raises(ValueError, match="aspect ratio"):
        cam.rescaled((1280, 720))


def test_load_refuses_other_files(cam, tmp_path):
    """One reader for every model file (gpudist.models.load_model): the wrong model class, a
    binary file and a missing one are refused naming the file."""
    from gpudist.models import RadialModel, load_model
    radial = tmp_path / "radial.json"
    RadialModel((320, 240), [1, 0, 1e-7]).save(radial)
    with pytest.raises(ValueError, match="expected a CameraModel, got a RadialModel"):
        CameraModel.load(radial)
    blob = tmp_path / "blob.json"
    blob.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ValueError, match="blob.json.*not valid JSON"):
        CameraModel.load(blob)
    with pytest.raises(FileNotFoundError, match="none.json"):
        CameraModel.load(tmp_path / "none.json")
    cam.save(tmp_path / "cam.json")
    assert load_model(tmp_path / "cam.json") == cam

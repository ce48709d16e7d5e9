"""CameraModel with OpenCV's 8, 12 and 14 coefficients, a rectification R, a new projection P
(3x3 or 3x4) and an output size of its own: host maths against cv2.projectPoints /
undistortPoints, the map (kernels/camera_map.cl) against its twin and
cv2.initUndistortRectifyMap; the new camera matrix's centred variant and valid ROI."""
import numpy as np
import pytest

from gpudist import CameraModel, Undistorter
from gpudist import reference as ref

cv2 = pytest.importorskip("cv2")

K = np.array([[600.0, 0.0, 640.0], [0.0, 605.0, 360.0], [0.0, 0.0, 1.0]])
D14 = np.array([-0.3, 0.1, 0.001, -0.002, 0.01, 0.02, 0.01, 0.003, 0.001, -0.002, 0.0015,
                0.0005, 0.01, -0.02])
SIZE = (1280, 720)
R = cv2.Rodrigues(np.array([0.02, -0.03, 0.01]))[0]
P = np.array([[500.0, 0, 600, 30], [0, 510, 350, 0], [0, 0, 1, 0]])
CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
LENGTHS = [5, 8, 12, 14]


@pytest.mark.parametrize("n", LENGTHS)
def test_project_and_undistort_points_match_opencv(n, rng):
    d = D14[:n]
    cam = CameraModel(K, d)
    assert cam.dist.tolist() == d.tolist()
    X = rng.normal(size=(300, 3)) * 0.5 + [0, 0, 3]
    rvec, t = np.array([0.1, -0.2, 0.05]), np.array([0.1, 0.0, 0.2])
    theirs = cv2.projectPoints(X, rvec, t, K, d)[0].reshape(-1, 2)
    np.testing.assert_allclose(cam.project(X, rvec, t), theirs, rtol=0, atol=1e-9)
    pts = rng.uniform([150, 80], [1130, 640], size=(1000, 2))
    und, ok = cam.undistort_points(pts, return_converged=True)
    assert ok.all() and np.abs(cam.distort_points(und) - pts).max() < 1e-9
    for kw in ({"P": K}, {"R": R, "P": P}, {"R": R, "P": P[:, :3]}):
        cv = cv2.undistortPoints(pts.reshape(-1, 1, 2), K, d, criteria=CRIT, **kw)
        np.testing.assert_allclose(cam.undistort_points(pts, **kw), cv.reshape(-1, 2),
                                   rtol=0, atol=1e-7)


def test_jacobian_is_exact(rng):
    from gpudist.models.brown_conrady import distort_jacobian, distort_normalized
    xy = rng.uniform(-0.6, 0.6, size=(50, 2))
    jac = distort_jacobian(xy, D14)
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        num = (distort_normalized(xy + e, D14) - distort_normalized(xy - e, D14)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], num, atol=1e-8)


@pytest.mark.parametrize("n", LENGTHS)
def test_map_with_R_P_out_size_matches_twin_and_opencv(n, device):
    cam = CameraModel(K, D14[:n], SIZE)
    out = (1000, 700)
    u = Undistorter(cam, SIZE, R=R, P=P, out_size=out, device=device)
    assert u.map.shape == (700, 1000, 2)
    tw = ref.camera_map(cam, out, P[:, :3], R)
    assert np.array_equal(np.isnan(u.map), np.isnan(tw))
    ok = np.isfinite(tw)
    assert np.all(np.abs(u.map[ok] - tw[ok]) <= 1e-6 * np.abs(tw[ok]) + 1e-6)
    m1, m2 = cv2.initUndistortRectifyMap(K, D14[:n], R, P, out, cv2.CV_32FC1)
    np.testing.assert_allclose(u.map[..., 0], m1, rtol=0, atol=1e-3)
    np.testing.assert_allclose(u.map[..., 1], m2, rtol=0, atol=1e-3)
    frame = np.random.default_rng(3).integers(0, 255, (720, 1280), dtype=np.uint8)
    assert u(frame).shape == (700, 1000)


def test_rational_file_model_fold_and_framing(device):
    """OpenCV's 8-coefficient calibration of its left*.jpg (left_camera_rational.xml): large
    coefficients whose rational radial factor stays monotone over the frame."""
    d = [-5.5419593419684743, 18.611869448771195, 0.0012373407643438293,
         -0.00017861782248658231, -10.530897377958375, -5.2873364109122951,
         17.465403305691485, -7.289476582356329]
    Kr = np.array([[532.38, 0, 342.44], [0, 532.50, 233.90], [0, 0, 1]])
    cam = CameraModel(Kr, d, (640, 480))
    assert cam.dist.size == 8 and cam.fold_radius2 > 0.5
    u = Undistorter(cam, (640, 480), output="crop", device=device)
    m = u.map
    assert np.all((m[..., 0] >= -0.5) & (m[..., 0] <= 639.5) & (m[..., 1] >= -0.5)
                  & (m[..., 1] <= 479.5))


def test_centred_new_camera_matrix_matches_opencv():
    cam = CameraModel([[800.0, 0, 320], [0, 790, 240], [0, 0, 1]],
                      [-0.3, 0.12, 0.001, -0.002, -0.02], (640, 480))
    for alpha in (0.0, 0.5, 1.0):
        N, roi = cam.optimal_new_camera_matrix(alpha, center_principal_point=True,
                                               return_roi=True)
        Nc, roic = cv2.getOptimalNewCameraMatrix(cam.K, cam.dist, (640, 480), alpha,
                                                 centerPrincipalPoint=True)
        np.testing.assert_allclose(N, Nc, rtol=2e-3, atol=1e-9)
        np.testing.assert_allclose(roi, roic, atol=2)


@pytest.mark.parametrize("dist", [[-0.3, 0.12, 0.001, -0.002, -0.02], [-0.3, 0, 0, 0, 0],
                                  [-1.0, 0.3, 0, 0, 0]])
def test_valid_roi_has_a_source_at_every_pixel(dist, device):
    """The ROI is every output pixel with a source; with a fold inside the frame OpenCV's
    9 x 9 sampling fails (k1 = -0.3: fx = 90 and a 144 px wide ROI at alpha = 1; k1 = -1,
    k2 = 0.3: fx = 23366 at alpha = 0 and a 4 x 2 ROI at alpha = 1), ours comes from the dense
    boundary."""
    cam = CameraModel([[400.0, 0, 320], [0, 400, 240], [0, 0, 1]], dist, (640, 480))
    for alpha in (0.0, 0.5, 1.0):
        N, (x, y, w, h) = cam.optimal_new_camera_matrix(alpha, return_roi=True)
        assert w > 400 and h > 250
        m = Undistorter(cam, (640, 480), new_camera_matrix=N, device=device).map
        sub = m[y:y + h, x:x + w]
        assert np.all((sub[..., 0] >= -0.5) & (sub[..., 0] <= 639.5)
                      & (sub[..., 1] >= -0.5) & (sub[..., 1] <= 479.5))
    if dist[0] == -1.0:
        roi = cv2.getOptimalNewCameraMatrix(cam.K, cam.dist, (640, 480), 1.0)[1]
        assert roi[2] * roi[3] < 100                 # OpenCV's, for the record


def test_options_refused_where_they_do_not_apply(device):
    from gpudist import RadialModel
    cam = CameraModel(K, D14[:5], SIZE)
    with pytest.raises(ValueError, match="either P or new_camera_matrix"):
        Undistorter(cam, SIZE, P=K, new_camera_matrix=K, device=device)
    with pytest.raises(ValueError, match="R: expected None for a RadialModel"):
        Undistorter(RadialModel((640, 360), [1.0, 0, 1e-7]), SIZE, R=R, device=device)
    with pytest.raises(ValueError, match="out_size"):
        Undistorter(cam, SIZE, out_size=(1, 5), device=device)

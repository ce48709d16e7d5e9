"""kernels/corners.cl (gpudist.calib.corner_sums) held to its float64 twin HostSums
(gpudist.calib.corners): the per-corner normal equations and costs, and the refined corners
end to end on rendered views and on a real photo."""
import numpy as np
import pytest

from gpudist.calib.corner_sums import CornerSums, erf_table, ERF_WIDTH
from gpudist.calib.corners import (HostSums, RADIUS_FRACTION, _initial, _linear_start,
                                   grid_directions, refine_corners, window_inside)
from gpudist.calib.render import render_chessboard
from gpudist.models.camera import CameraModel

CAM = CameraModel([[300.0, 0, 161.0], [0, 299.0, 118.5], [0, 0, 1]],
                  (-0.2, 0.05, 0.001, -0.0005, 0.0), (320, 240))
POSES = [((0.35, -0.25, 0.05), (-3.0, -2.0, 11.0)), ((-0.3, 0.4, -0.1), (-2.2, -1.8, 10.0))]
#: float64 sums: H and g relative to sqrt(H_aa H_bb) and sqrt(H_aa cost); measured 5e-14
SUM_RTOL = 1e-11
#: refined corners, device against host, pixels (measured 6e-14 in float64, 8e-5 in float32)
POINT_TOL, POINT_TOL_F32 = 1e-4, 1e-3


@pytest.fixture(scope="module")
def views():
    return [render_chessboard(CAM, r, t, (6, 4), blur=0.8, noise=2.0, supersample=3, seed=k)
            for k, (r, t) in enumerate(POSES)]


@pytest.fixture(scope="module")
def engine(device):
    eng = CornerSums(device)
    if not eng.fp64:
        pytest.skip(f"{device.describe()} lacks float64")
    return eng


def _state(view, rng):
    """Fit parameters near the truth, window centres up to half a pixel off, radii."""
    c = view.corners + rng.uniform(-0.7, 0.7, view.corners.shape)
    radius = np.clip(RADIUS_FRACTION * grid_directions(c, (6, 4))[2], 2.5, 8.0)
    theta = _initial(c, (6, 4), radius)
    _linear_start(HostSums(view.image), theta, radius)
    theta[:, 2:5] += rng.normal(0, 0.05, (len(c), 3))
    # a corner at the border: part of its window lies outside the image
    theta[0, :2], radius[0] = (1.5, 2.0), 5.0
    return theta, theta[:, :2] + rng.uniform(-0.5, 0.5, (len(c), 2)), radius


def _assert_sums_agree(got, want, rtol):
    (H1, g1, c1), (H0, g0, c0) = got, want
    sc = np.sqrt(np.einsum("nii->ni", H0))
    np.testing.assert_array_less(np.abs(H1 - H0), rtol * sc[:, :, None] * sc[:, None, :])
    np.testing.assert_array_less(np.abs(g1 - g0), rtol * sc * np.sqrt(c0)[:, None])
    np.testing.assert_allclose(c1, c0, rtol=rtol)


@pytest.mark.parametrize("layout, wg", [("group", 1), ("group", 16), ("item", 8)])
def test_kernel_sums_match_the_float64_twin(views, engine, rng, layout, wg):
    eng = CornerSums(engine.device_info, layout=layout, wg=wg)
    # twice over: a race in the work-group reduction shows up as sums that change
    for v in views + views:
        theta, centre, radius = _state(v, rng)
        host, dev = HostSums(v.image), eng.bind(v.image)
        want = host.normal(theta, centre, radius)
        assert np.all(want[2] > 0) and np.isfinite(want[0]).all()
        _assert_sums_agree(dev.normal(theta, centre, radius), want, SUM_RTOL)
        trial = theta + rng.normal(0, 0.02, theta.shape)
        for a, b in zip(dev.cost(trial, centre, radius), host.cost(trial, centre, radius)):
            np.testing.assert_allclose(a, b, rtol=SUM_RTOL)


def test_refined_corners_match_the_host_path(views, engine):
    for v in views:
        start = v.corners + np.random.default_rng(5).uniform(-0.5, 0.5, v.corners.shape)
        start[0] = (5.0, 5.0)                          # no corner there: rejected by both
        host = refine_corners(v.image, start, (6, 4))
        dev = refine_corners(v.image, start, (6, 4), sums=engine.bind)
        assert host.ok[1:].all() and not host.ok[0]
        np.testing.assert_array_equal(dev.ok, host.ok)
        np.testing.assert_array_equal(dev.reason, host.reason)
        assert np.abs(dev.points - host.points).max() < POINT_TOL
        np.testing.assert_allclose(dev.rms, host.rms, rtol=1e-9)


def test_float32_sums_stay_near_the_float64_corners(views, device):
    v = views[0]
    start = v.corners + 0.3
    host = refine_corners(v.image, start, (6, 4))
    f32 = refine_corners(v.image, start, (6, 4),
                         sums=CornerSums(device, precision="float32").bind)
    both = host.ok & f32.ok
    assert both.sum() >= len(start) - 2
    assert np.abs(f32.points[both] - host.points[both]).max() < POINT_TOL_F32


def test_real_photo_corners_match_the_host_path(shared_data, engine):
    cv2 = pytest.importorskip("cv2")
    from gpudist.calib.targets import _find, _as_gray
    from gpudist.imageio import read_image
    path = shared_data / "chessboard_opencv" / "left01.jpg"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    grey = _as_gray(read_image(path, grey=True))
    start, _, _ = _find(grey, (9, 6), ("classic",), "opencv")
    assert start is not None and cv2 is not None
    host = refine_corners(grey, start, (9, 6))
    dev = refine_corners(grey, start, (9, 6), sums=engine.bind)
    assert host.ok.sum() >= 50
    np.testing.assert_array_equal(dev.ok, host.ok)
    assert np.abs(dev.points - host.points).max() < POINT_TOL


def test_erf_table_is_erf():
    from scipy.special import erf
    x = np.linspace(0, 5.99, 20001)
    tab = erf_table()
    k = (x / ERF_WIDTH).astype(int)
    t = x - (k + 0.5) * ERF_WIDTH
    val = np.polynomial.polynomial.polyval(t, tab[k].T, tensor=False)
    assert np.abs(val - erf(x)).max() < 5e-15


def test_window_inside_is_the_pixelwise_test(rng):
    centre = rng.uniform(-2, 42, (400, 2))
    radius = rng.uniform(2.5, 8.0, 400)
    o = np.arange(-10, 11)
    oy, ox = np.meshgrid(o, o, indexing="ij")
    pos = np.rint(centre)[:, None, :] + np.stack([ox.ravel(), oy.ravel()], -1)[None]
    inside = (pos >= 0).all(-1) & (pos[..., 0] < 40) & (pos[..., 1] < 30)
    near = np.sum((pos - centre[:, None]) ** 2, -1) < radius[:, None] ** 2
    want = np.all(inside | ~near, axis=1)
    assert 0 < want.sum() < 400
    np.testing.assert_array_equal(window_inside(centre, radius, (30, 40)), want)


def test_bad_input_is_refused(views, device):
    img = views[0].image
    with pytest.raises(ValueError, match="expected 24 finite"):
        refine_corners(img, np.zeros((23, 2)), (6, 4))
    with pytest.raises(ValueError, match="real grey image"):
        refine_corners(np.zeros((10, 10, 3)), np.zeros((24, 2)), (6, 4))
    with pytest.raises(ValueError, match="positive window radii"):
        refine_corners(img, views[0].corners, (6, 4), radius=-1.0)
    with pytest.raises(ValueError, match="1 or a power of two"):
        CornerSums(device, wg=3)
    with pytest.raises(ValueError, match="precision: expected one of"):
        CornerSums(device, precision="half")
    with pytest.raises(ValueError, match="layout: expected one of 'group', 'item'"):
        CornerSums(device, layout="warp")
    pytest.importorskip("cv2")
    from gpudist.calib import find_chessboard
    with pytest.raises(ValueError, match="fit_on: expected one of 'auto', 'device', 'host'"):
        find_chessboard(img, (6, 4), fit_on="gpu")


def test_fit_sums_falls_back_to_the_host_only_when_auto(monkeypatch):
    import gpudist.calib.corner_sums as cs
    from gpudist.calib.targets import fit_sums
    from gpudist.errors import DeviceError

    def no_device(device=None):
        raise DeviceError("no OpenCL device")
    monkeypatch.setattr(cs, "corner_sums", no_device)
    assert fit_sums("auto") is HostSums and fit_sums("host") is HostSums
    assert fit_sums("device", refine="opencv") is None
    with pytest.raises(DeviceError, match="no OpenCL device"):
        fit_sums("device")

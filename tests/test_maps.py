"""The map layer (gpudist.maps): DistortionMap as a value the resamplers take, the builders'
eight-pixel work-items at row ends, plane maps, and the families it refuses."""
import numpy as np
import pytest

from gpudist import CameraModel, RadialModel
from gpudist import reference as ref
from gpudist.maps import DistortionMap
from gpudist.undistort import Undistorter

#: a width that is no multiple of the kernels' eight pixels per work-item
SIZE = (61, 23)
C = ((SIZE[0] - 1) / 2 + 1.5, (SIZE[1] - 1) / 2 - 1.0)
RADIAL = {
    "even": RadialModel(C, [1.0, 0.0, 4e-4, 0.0, 1e-7]),
    "odd": RadialModel(C, [1.0, 2e-3, 4e-4]),
    "division": RadialModel(C, [1.0, 0.0, 1e-4], kind="division"),
}
K = np.array([[40.0, 0.0, 31.0], [0.0, 41.0, 11.5], [0.0, 0.0, 1.0]])
CAMERA = {
    "5 terms": CameraModel(K, [-0.3, 0.1, 0.001, -0.002, 0.01], SIZE),
    "14 terms": CameraModel(K, [-0.3, 0.1, 0.001, -0.002, 0.01, 0.02, 0.01, 0.003, 0.001,
                                -0.002, 0.0015, 0.0005, 0.01, -0.02], SIZE),
}


@pytest.mark.parametrize("name", sorted(RADIAL))
def test_radial_map_matches_twin_to_the_last_pixel_of_a_row(name, device):
    model = RADIAL[name]
    m = DistortionMap(model, SIZE, device=device).host()
    twin = ref.radial_map(model, SIZE)
    assert np.array_equal(np.isfinite(m).all(axis=2), np.isfinite(twin).all(axis=2))
    ok = np.isfinite(twin).all(axis=2)
    assert ok[:, -1].any()
    assert np.abs(m[ok] - twin[ok]).max() < 1e-4


def _one_float32_rounding(m, twin, extra_px):
    """|m - twin| within half a float32 spacing of the twin's value plus ``extra_px``."""
    half = np.spacing(np.abs(twin).astype(np.float32)).astype(np.float64) / 2
    return np.abs(m - twin) <= half + extra_px


def _interpolated_map(model, size, device, monkeypatch, groups=None):
    """The map of ``model`` on ``size`` (the solved map refused), its map kernel's label and
    its float64 twin; ``groups`` replaces radial.GROUPS."""
    from gpudist.maps import radial

    def refused(*args):
        raise AssertionError("the solved map was built: some cell was refused")
    monkeypatch.setattr(radial, "build_solved", refused)
    if groups is not None:
        monkeypatch.setattr(radial, "GROUPS", groups)
    dmap = DistortionMap(model, size, device=device, profile=True)
    m = dmap.host()
    twin = ref.radial_map(model, size)
    assert np.isfinite(twin).all() and np.isfinite(m).all()
    return m, dmap.log_profile()[-1][0], twin


@pytest.mark.parametrize("name", sorted(RADIAL))
def test_smooth_radial_maps_are_the_interpolant_within_one_float32_rounding(name, device,
                                                                            monkeypatch):
    """The interpolated map (kernels/radial_map.cl radial_hermite_*) is taken for smooth
    models, and its error (HERMITE_TOL_PX, checked per cell) vanishes under the float32
    store's rounding, at coordinates up to 640 px. These models bend too much over a lane
    group (up to 50 % at the corner) for the widened cells: one cell read per pixel."""
    model = RADIAL[name]
    size = (640, 200)
    scale = SIZE[0] / size[0]          # the same distortion over the wider frame
    big = RadialModel(((size[0] - 1) / 2 + 1.5, (size[1] - 1) / 2 - 1.0),
                      model.coeffs * scale ** np.arange(model.coeffs.size), kind=model.kind)
    m, kernel, twin = _interpolated_map(big, size, device, monkeypatch)
    assert kernel == "radial_hermite_map"
    assert _one_float32_rounding(m, twin, 1e-7).all()


#: 2 % of distortion at the corner of the 640 x 200 frame (diagonal radius 335 px), and 12 %
MILD = {"even": ([1.0, 0.0, 0.014 / 335.0 ** 2, 0.0, 0.006 / 335.0 ** 4], "polynomial"),
        "odd": ([1.0, 0.006 / 335.0, 0.014 / 335.0 ** 2], "polynomial"),
        "division": ([1.0, 0.0, 0.02 / 335.0 ** 2], "division"),
        "even 12 %": ([1.0, 0.0, 0.084 / 335.0 ** 2, 0.0, 0.036 / 335.0 ** 4], "polynomial")}
GROUPED = [(name, groups, kernel) for name in ("division", "even", "odd")
           for groups, kernel in (((8, 4), "radial_hermite_map_grouped GROUP=8"),
                                  ((4,), "radial_hermite_map_grouped GROUP=4"),
                                  ((), "radial_hermite_map"))]


@pytest.mark.parametrize("name, groups, kernel", GROUPED + [
    ("even 12 %", (8, 4), "radial_hermite_map_grouped GROUP=4")])
def test_mild_radial_maps_read_one_cell_per_lane_group(name, groups, kernel, device,
                                                       monkeypatch):
    """A mild model passes the widened cells: each group of 8 (or 4) pixels evaluates one cell
    (radial_hermite_map_grouped), within one float32 rounding + 1e-7 px of the twin, as the
    per-lane kernel. At 12 % the 8-pixel widening is refused (its cubic is checked off the
    cell), the 4-pixel one taken."""
    size = (640, 200)
    coeffs, kind = MILD[name]
    model = RadialModel(((size[0] - 1) / 2 + 1.5, (size[1] - 1) / 2 - 1.0), coeffs, kind=kind)
    m, used, twin = _interpolated_map(model, size, device, monkeypatch, groups)
    assert used == kernel
    assert _one_float32_rounding(m, twin, 1e-7).all()


@pytest.mark.parametrize("even", [True, False])
def test_group_reach_bounds_every_row_group(even):
    """group_reach bounds |s - s_c| (in cells) over every group of 8 and 4 pixels of every row,
    the last group of a row clamped to its last pixel as radial_hermite_map_grouped does, and
    is not loose by more than a few rows' worth (the bound is met near the corners)."""
    from gpudist.maps import radial
    rng = np.random.default_rng(5)
    w, h, step = 83, 31, 1.7
    c = rng.uniform(-10, 10, 2) + (w * step / 2, h * step / 2)
    x = np.arange(w) * step - c[0]
    y = np.arange(h)[:, None] * step - c[1]
    r_max = np.hypot(np.abs(x).max(), np.abs(y).max())
    s = x ** 2 + y ** 2 if even else np.hypot(x, y)
    ds = (r_max ** 2 if even else r_max) / 100
    for group in (8, 4):
        idx = np.minimum(np.arange(-(-w // group) * group).reshape(-1, group), w - 1)
        g = s[:, idx]                                  # (h, groups, group)
        centre = (g[..., 0] + g[..., -1]) / 2
        worst = np.abs(g - centre[..., None]).max() / ds
        reach = radial.group_reach(group, even, step, r_max, ds)
        assert worst <= reach < 3 * worst


def test_a_radial_map_past_a_fold_is_solved_per_pixel(device, monkeypatch):
    """Cells that straddle a fold (no root beyond it) refuse the interpolant: the solved map."""
    from gpudist.maps import radial
    solved = []
    original = radial.build_solved
    monkeypatch.setattr(radial, "build_solved", lambda *a: solved.append(original(*a)))
    model = RadialModel(C, [1.0, 0.0, -4e-3])    # g folds at rh = (2/3) / sqrt(0.012) = 6.1 px
    m = DistortionMap(model, SIZE, device=device).host()
    twin = ref.radial_map(model, SIZE)
    assert solved and 0 < np.isnan(twin).mean() < 1
    assert np.array_equal(np.isfinite(m).all(axis=2), np.isfinite(twin).all(axis=2))


@pytest.mark.parametrize("name", sorted(CAMERA))
def test_camera_map_matches_twin_to_the_last_pixel_of_a_row(name, device):
    model = CAMERA[name]
    dm = DistortionMap(model, SIZE, device=device)
    m, twin = dm.host(), ref.camera_map(model, SIZE, dm.new_camera_matrix)
    assert np.array_equal(np.isnan(m), np.isnan(twin))
    ok = np.isfinite(twin)
    assert np.all(np.abs(m[ok] - twin[ok]) <= 1e-6 * np.abs(twin[ok]) + 1e-6)


def test_camera_map_without_rectification_skips_the_division_bit_for_bit(device, monkeypatch):
    """No R: the output rays' last row is (0, 0, 1), and camera_map builds without the
    projective division (PROJECTIVE=0), the same map bit for bit as the division by w = 1."""
    from gpudist.maps import camera
    model = CAMERA["14 terms"]
    hinv = np.linalg.inv(DistortionMap(model, SIZE, device=device).new_camera_matrix)
    assert camera.cl_defines(model, hinv)["PROJECTIVE"] == 0
    fast = DistortionMap(model, SIZE, device=device).host()
    original = camera.cl_defines
    monkeypatch.setattr(camera, "cl_defines", lambda m, h=None: dict(original(m, h),
                                                                     PROJECTIVE=1))
    slow = DistortionMap(model, SIZE, device=device).host()
    assert fast.tobytes() == slow.tobytes() and np.isfinite(fast).any()


def test_host_map_is_read_only_and_read_once(device):
    dm = DistortionMap(RADIAL["even"], SIZE, device=device)
    m = dm.host()
    assert m is dm.host() and not m.flags.writeable
    assert m.shape == (SIZE[1], SIZE[0], 2) and m.dtype == np.float32
    assert np.array_equal(dm.valid, np.isfinite(m).all(axis=2))


def test_undistorter_is_its_map_and_resampler_on_one_queue(device, rng):
    u = Undistorter(RADIAL["even"], SIZE, interpolation="cubic", fill=7, device=device)
    dm = u.distortion_map
    assert u.map is dm.host() and (u.origin, u.step) == (dm.origin, dm.step)
    assert u.resampler.queue is dm.queue is u.queue
    frame = rng.random((SIZE[1], SIZE[0]), dtype=np.float32) * 255
    expect = ref.remap(frame, u.map.astype(np.float64), "cubic", 7)
    np.testing.assert_allclose(u(frame), expect, atol=2e-3)


def test_plane_map_is_the_twins_scale_map(device):
    dm = DistortionMap(RADIAL["odd"], SIZE, device=device)
    plane = dm.plane((1, 1), (0.0, 0.5))
    assert plane is dm.plane((1, 1), (0.0, 0.5))
    assert plane.size == (31, 12) and plane.src_size == (31, 12)
    twin = ref.scale_map(dm.host().astype(np.float64), plane.size, (2, 2), (0.0, 0.5))
    got = plane.host()
    ok = np.isfinite(twin).all(axis=2)
    assert np.array_equal(np.isfinite(got).all(axis=2), ok)
    assert np.abs(got[ok] - twin[ok]).max() < 1e-3
    assert dm.plane((0, 0)).buffer is dm.buffer


def test_a_model_without_builder_is_refused(device):
    with pytest.raises(TypeError, match="expected one of RadialModel, CameraModel"):
        DistortionMap(object(), SIZE, device=device)


def test_plane_engine_takes_a_distortion_map(device):
    av = pytest.importorskip("av")
    from gpudist.video.planes import PlaneEngine
    model = RADIAL["even"]
    size = (64, 32)
    frame = av.VideoFrame(*size, "yuv420p")
    for p in frame.planes:
        p.update(np.random.default_rng(1).integers(0, 256, p.buffer_size, dtype=np.uint8))
    a = PlaneEngine(DistortionMap(model, size, device=device), "yuv420p", fill=16)(frame)
    b = PlaneEngine(Undistorter(model, size, fill=16, device=device), "yuv420p")(frame)
    for pa, pb in zip(a.planes, b.planes):
        assert bytes(pa) == bytes(pb)

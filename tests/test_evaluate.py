"""Truth metrics (gpudist.evaluate): zero for equal corrections and for zoomed copies, the
expected value for a known perturbation, straightness of points the model did not see."""
import numpy as np
import pytest

from gpudist import CameraModel, RadialModel, read_lines
from gpudist.evaluate import (camera_agreement, center_error, corner_displacement_error,
                              frame_points, frame_radius, lr_error, shape_error, straightness,
                              unit_zoom)

SIZE = (640, 480)
C = np.array([331.0, 229.0])
R = frame_radius(C, SIZE)
POLY = RadialModel(C, [1.0, 0.0, 0.2 / R ** 2])
DIV = RadialModel(C, [1.0, 0.0, -0.3 / R ** 2], kind="division")


def test_frame_radius_is_the_farthest_corner():
    assert frame_radius(C, SIZE) == pytest.approx(np.hypot(331.5, 250.5))
    assert frame_radius((0.0, 0.0), (4, 2)) == pytest.approx(np.hypot(3.5, 1.5))


def test_identity_against_identity_is_zero_whatever_the_centres():
    a, b = RadialModel(C, [1.0]), RadialModel((100.0, 50.0), [1.0])
    for fit in (a, b):
        assert lr_error(fit, a, SIZE) == 0.0
        assert corner_displacement_error(fit, a, SIZE) == 0.0
        assert shape_error(fit, a, SIZE) == 0.0


@pytest.mark.parametrize("true, zoomed", [
    (POLY, RadialModel(C, 1.3 * POLY.coeffs)),
    (DIV, RadialModel(C, DIV.coeffs / 1.3, kind="division"))])
def test_a_uniformly_zoomed_copy_has_no_error(true, zoomed):
    assert lr_error(zoomed, true, SIZE) < 1e-12
    assert corner_displacement_error(zoomed, true, SIZE) < 1e-9
    assert shape_error(zoomed, true, SIZE) < 1e-12
    assert np.allclose(unit_zoom(zoomed).coeffs, unit_zoom(true).coeffs, rtol=1e-14)


def test_known_perturbation_of_the_polynomial_model():
    """k2 -> k2 + d: |dF| = d r^3, relative d r^2 / L(r), both largest at the farthest
    corner (a frame point)."""
    k2, d = POLY.coeffs[2], 0.01 / R ** 2
    fit = RadialModel(C, [1.0, 0.0, k2 + d])
    assert lr_error(fit, POLY, SIZE) == pytest.approx(d * R ** 2 / (1 + k2 * R ** 2), rel=1e-9)
    assert corner_displacement_error(fit, POLY, SIZE) == pytest.approx(d * R ** 3, rel=1e-9)
    assert shape_error(fit, POLY, SIZE) == pytest.approx(d * R ** 2 / (1 + k2 * R ** 2),
                                                         rel=1e-9)


def test_known_perturbation_of_the_division_model():
    """k2 -> k2 + d: relative error |L_true / L_fit - 1| = |d| r^2 / L_fit(r)."""
    k2, d = DIV.coeffs[2], -0.02 / R ** 2
    fit = RadialModel(C, [1.0, 0.0, k2 + d], kind="division")
    expected = abs(d) * R ** 2 / (1 + (k2 + d) * R ** 2)
    assert lr_error(fit, DIV, SIZE) == pytest.approx(expected, rel=1e-9)
    disp = R * abs(1 / (1 + (k2 + d) * R ** 2) - 1 / (1 + k2 * R ** 2))
    assert corner_displacement_error(fit, DIV, SIZE) == pytest.approx(disp, rel=1e-9)


def test_a_centre_shift_shows_in_the_error_not_in_the_shape():
    moved = RadialModel(C + (6.0, -8.0), POLY.coeffs)
    assert center_error(moved, POLY) == pytest.approx(10.0)
    assert shape_error(moved, POLY, SIZE) < 1e-12
    # about |(dG - I) d| at the corner: 0.2 * (1 + 2) * 10 px = 6 px, ~1.5 % of r_max
    assert 3.0 < corner_displacement_error(moved, POLY, SIZE) < 7.0
    assert 0.005 < lr_error(moved, POLY, SIZE) < 0.03


def test_a_model_not_invertible_over_the_frame_is_an_infinite_error():
    pole = RadialModel(C, [1.0, 0.0, -1.5 / R ** 2], kind="division")    # L = 0 inside
    fold = RadialModel(C, [1.0, 0.0, -0.5 / R ** 2])                     # r L(r) folds
    assert lr_error(fold, POLY, SIZE) == float("inf")
    assert lr_error(pole, DIV, SIZE) == float("inf")
    assert corner_displacement_error(pole, DIV, SIZE) == float("inf")


def _lines_through(model):
    """Straight undistorted lines near the frame's edges (three across, two down), seen
    through ``model`` (distorted points)."""
    t = np.linspace(0.0, 1.0, 80)[:, None]
    ends = [((30, y), (610, y)) for y in (40, 240, 440)] + [((x, 30), (x, 450)) for x in (40, 600)]
    return [model.distort_points(np.add(p0, t * np.subtract(p1, p0))) for p0, p1 in ends]


def test_straightness_of_lines_seen_through_the_model():
    lines = _lines_through(POLY)
    assert straightness(POLY, lines) < 1e-6
    assert straightness(None, lines) > 0.5
    zoomed = RadialModel(C, 1.7 * POLY.coeffs)
    assert straightness(zoomed, lines) == pytest.approx(straightness(POLY, lines), abs=1e-9)
    assert straightness(RadialModel(C, [1.0]), lines) == straightness(None, lines)


def test_straightness_measures_weigh_points_or_lines():
    """Points alternately d above and below a line: RMS d. Two lines (offsets 1 px, 100
    points; 3 px, 300 points): per point sqrt((100 + 2700) / 400), per line sqrt(5)."""
    x = np.arange(100.0)
    one = np.column_stack([x, 10 + np.where(x % 2 == 0, 1.0, -1.0)])
    x3 = np.arange(300.0)
    three = np.column_stack([x3, 50 + np.where(x3 % 2 == 0, 3.0, -3.0)])
    assert straightness(None, [one]) == pytest.approx(1.0, rel=1e-3)
    assert straightness(None, [one, three]) == pytest.approx(np.sqrt(2800 / 400), rel=1e-3)
    assert straightness(None, [one, three], "lines") == pytest.approx(np.sqrt(5.0), rel=1e-3)


def test_bad_input():
    with pytest.raises(ValueError, match="k_0 > 0"):
        unit_zoom(RadialModel(C, [0.0, 0.0, 1e-6]))
    with pytest.raises(ValueError, match="N >= 3"):
        straightness(None, [np.zeros((2, 2))])
    with pytest.raises(ValueError, match="'rms' or 'lines'"):
        straightness(None, [np.zeros((3, 2))], "ipol")
    with pytest.raises(ValueError, match="at least one line"):
        straightness(None, [])


def test_straightness_of_ipol_points_uncorrected(shared_data):
    """IPOL 2016/130's edge points of building.png, uncorrected: 16.6 px RMS (issue 9)."""
    lines = read_lines(shared_data / "lines_ipol130" / "building_lines_a.txt")
    assert straightness(None, lines) == pytest.approx(16.61, abs=0.01)


@pytest.mark.parametrize("name,points", [("building", "building_lines_a.txt"),
                                         ("rubiks", "rubiks_lines.txt")])
def test_ipol_points_lie_on_our_edges_once_flipped(shared_data, name, points):
    """IPOL's point files count y up from the bottom row: flipped by ipol_lines_in_image they
    lie on this project's sub-pixel edges (median distance well under a pixel); as read, on
    none."""
    from scipy.spatial import cKDTree

    from gpudist.evaluate import ipol_lines_in_image
    from gpudist.imageio import read_image
    from gpudist.lines import LineDetector
    png = shared_data / "lines_ipol130" / f"{name}.png"
    img = read_image(png)
    edges = LineDetector().edges(img)
    tree = cKDTree(edges.points)
    raw = read_lines(shared_data / "lines_ipol130" / points)
    flipped = np.concatenate(ipol_lines_in_image(raw, img.shape[0]))
    assert np.median(tree.query(flipped)[0]) < 0.4
    assert np.median(tree.query(np.concatenate(raw))[0]) > 1.5


def test_camera_agreement_of_the_identity_and_of_a_zoom():
    """No distortion on either side: nothing differs, whatever the fitted model's zoom; a
    barrel camera against the identity: the edge's sources differ by the camera's own move."""
    K = [[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]]
    flat = CameraModel(K, [0, 0, 0, 0], image_size=(640, 480))
    for k0 in (1.0, 2.0):
        agree = camera_agreement(RadialModel((319.5, 239.5), [k0]), flat, (640, 480))
        assert max(agree.values()) < 1e-9, agree
    barrel = CameraModel(K, [-0.2, 0, 0, 0], image_size=(640, 480))
    agree = camera_agreement(RadialModel((319.5, 239.5), [1.0]), barrel, (640, 480))
    assert agree["camera_shift"] > 10 and agree["inside"] > 1
    assert agree["boundary"] == pytest.approx(agree["camera_shift"], abs=1e-9)


@pytest.mark.parametrize("kind", ["polynomial", "division"])
def test_camera_agreement_of_a_radial_model_fitted_to_the_camera(kind):
    """A radial model least-squares fitted to a barrel camera's own correction (principal point
    off the frame's centre, any zoom) agrees with it to a small fraction of a pixel, inside and
    at the edge; a model 10 px off its centre does not; a camera folding inside the frame gives
    NaN, not a figure."""
    from scipy.optimize import least_squares
    cam = CameraModel([[500.0, 0, 300.0], [0, 500.0, 200.0], [0, 0, 1]], [-0.2, 0.05, 0, 0],
                      image_size=SIZE)
    pts = frame_points(SIZE, 33)
    target = cam.undistort_points(pts)

    def model(x, zoom=1.0):
        k = np.array([1.0, 0, x[2] * 1e-6, 0, x[3] * 1e-12, 0, x[4] * 1e-18])
        return RadialModel(x[:2], k * zoom if kind == "polynomial" else k / zoom, kind=kind)
    x = least_squares(lambda x: (model(x).undistort_points(pts) - target).ravel(),
                      [319.5, 239.5, 0, 0, 0]).x
    agree = camera_agreement(model(x, 1.7), cam, SIZE)
    assert agree["inside"] < 0.1 and agree["boundary"] < 0.1 and agree["camera_shift"] > 30
    off = camera_agreement(model(x + [0, 10, 0, 0, 0]), cam, SIZE)
    assert off["inside"] > 1
    folds = CameraModel([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]], [-1.0, 0, 0, 0],
                        image_size=SIZE)
    assert np.isnan(camera_agreement(model(x), folds, SIZE)["inside"])

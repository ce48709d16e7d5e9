"""Lines and a model from pixels alone: synthetic rendered scenes with a known model, the
"too few lines" answer, overlays, real photos (skipped when ../shared/data is absent)."""
import re

import numpy as np
import pytest

import gpudist
from gpudist import LineSet, RadialModel
from gpudist.fit.fit import CENTER_BOUND
from gpudist.autofit import EXTEND_TOL, fit_image
from gpudist import detect_lines
from gpudist.lines import LineDetector, write_overlay
from gpudist.framing import far_radius
from gpudist.lines.synth import render_edge, render_scene

TRUE = RadialModel((330.0, 228.0), [1.0, 0.0, 1.0e-6, 0.0, 2e-12])
SIZE = (640, 480)


@pytest.fixture(scope="module")
def detector():
    return LineDetector()


@pytest.fixture(scope="module")
def synthetic():
    """A facade rendered in the undistorted domain, seen through TRUE (barrel, off-centre),
    4 x 4 supersampled, with grey noise (sigma 2), 8-bit."""
    img = render_scene(TRUE, SIZE)
    rng = np.random.default_rng(11)
    return np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)


def test_fit_from_pixels_recovers_the_model(synthetic, detector):
    res = fit_image(synthetic, zoom=False, detector=detector)
    r = np.linspace(0, far_radius(TRUE.center, SIZE), 200)
    err = np.max(np.abs(res.model.factor(r) / TRUE.factor(r) - 1))
    assert err < 0.01
    assert np.hypot(*(res.model.center - TRUE.center)) < 2.0
    assert res.fit.rms_after < 0.2 < res.fit.rms_before
    assert res.model is res.fit.model and len(res.lines) >= 10
    assert isinstance(res.lines, LineSet) and res.lines.scores.shape == (len(res.lines),)
    assert "automatic lines" in res.report() and "RMS" in res.report()
    # the last round lengthened the chosen run's lines at their ends
    assert res.rounds[-1]["extended"] == EXTEND_TOL
    assert f"lengthened at their ends within {EXTEND_TOL:g} px" in res.report()


def test_fit_with_zoom_keeps_the_shape(synthetic, detector):
    res = gpudist.fit_image(synthetic, kind="polynomial", optimize_center=True,
                            detector=detector)
    r = np.linspace(0, far_radius(TRUE.center, SIZE), 200)
    shape = res.model.factor(r) / res.model.factor(0.0)
    assert np.max(np.abs(shape / TRUE.factor(r) - 1)) < 0.01


def test_fit_from_pixels_strong_division_model(detector):
    """A strong barrel division model (normalised strength -0.45), fitted as a division model:
    the undistortion factor g(r) / r within 1 % over the image, the centre within 2 px."""
    c = np.array([326.0, 233.0])
    r_max = far_radius(c, SIZE)
    true = RadialModel(c, [1.0, 0.0, -0.45 / r_max ** 2], kind="division")
    rng = np.random.default_rng(2)
    img = np.clip(render_scene(true, SIZE) + rng.normal(0, 2, SIZE[::-1]), 0, 255)
    res = fit_image(img.astype(np.uint8), kind="division", zoom=False, detector=detector)
    assert abs(res.search[0].best + 0.45) <= 0.05          # the Hough already finds it
    r = np.linspace(1.0, r_max, 200)
    factor = res.model.undistorted_radius(r) / true.undistorted_radius(r)
    assert np.max(np.abs(factor - 1)) < 0.01
    assert np.hypot(*(res.model.center - c)) < 2.0


def test_detect_lines_gives_scored_lines(synthetic, detector):
    ls = detect_lines(synthetic, detector=detector)
    assert isinstance(ls, LineSet) and len(ls) >= 10
    assert np.all(ls.scores > 0) and np.all(np.diff(ls.scores) <= 0)
    det = ls.detection
    assert all(len(i) >= detector.min_points_for(SIZE) for i in det.lines)
    # no edge point serves two lines
    allidx = np.concatenate(det.lines)
    assert np.unique(allidx).size == allidx.size
    # under the true model every detected line is straight to a fraction of a pixel
    for pts in ls.lines:
        u = TRUE.undistort_points(pts)
        q = u - u.mean(axis=0)
        assert np.sqrt(np.linalg.eigvalsh(q.T @ q / len(q))[0]) < 0.3
    # the default detector gives the same lines
    assert len(detect_lines(synthetic)) == len(ls)


def test_detect_lines_under_a_given_model(synthetic, detector):
    ls = detect_lines(synthetic, model=TRUE, detector=detector)
    assert ls.detection.search is None and ls.detection.model is TRUE
    assert len(ls) >= 10


def _edge_points(points, normals, size):
    """EdgePoints made by hand: (N, 2) positions and unit normals on a (w, h) frame."""
    from gpudist.lines.edges import EdgePoints
    pts = np.asarray(points, dtype=np.float64)
    pixel = np.rint(pts[:, 1]).astype(np.int64) * size[0] + np.rint(pts[:, 0]).astype(np.int64)
    return EdgePoints(points=pts, normals=np.asarray(normals, dtype=np.float64),
                      magnitude=np.full(len(pts), 50.0), pixel=pixel, size=size, low=1.0,
                      high=2.0, sigma=1.5)


def test_extend_lengthens_lines_at_their_ends_only(detector):
    """An edge that jogs 3 px at its end (the end a model not yet right leaves off the
    line) and a short edge 3 px beside its middle: gathered within 2 px the line holds
    neither; extended within 4 px it takes the jog beyond its end, not the edge beside it
    (grown without the end test it took both), and no line starts."""
    x = np.arange(100.0, 401.0)
    line = np.column_stack([x, np.full_like(x, 100.0)])                 # points 0-300
    jog = np.column_stack([np.arange(401.0, 416.0), np.full(15, 103.0)])  # 301-315
    beside = np.column_stack([np.arange(200.0, 215.0), np.full(15, 97.0)])  # 316-330
    other = np.column_stack([np.full(200, 500.0), np.arange(100.0, 300.0)])  # 331-530
    normals = np.vstack([np.tile([0.0, 1.0], (331, 1)), np.tile([1.0, 0.0], (200, 1))])
    edges = _edge_points(np.vstack([line, jog, beside, other]), normals, SIZE)
    identity = RadialModel((320.0, 240.0), [1.0])
    lines, scores = detector.extract(edges, identity)
    assert [i.tolist() for i in lines] == [list(range(301)), list(range(331, 531))]
    longer, longer_scores = detector.extend(edges, identity, lines, scores, tol=4.0)
    assert [i.tolist() for i in longer] == [list(range(316)), list(range(331, 531))]
    assert longer_scores.tolist() == scores.tolist()
    assert detector.extend(edges, identity, [], np.zeros(0, np.int64), tol=4.0)[0] == []


def test_model_undefined_at_every_point_gives_no_line(synthetic, detector):
    """A model with a pole inside the frame (L = 1 - r^2: negative beyond 1 px) corrects no
    edge point: no line, a clear error from detect_lines, and no NaN on the way (numpy's
    'Mean of empty slice' warning was one)."""
    import warnings
    pole = RadialModel((330.0, 228.0), [1.0, 0.0, -1.0], kind="division")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lines, scores = detector.extract(detector.edges(synthetic), pole)
        assert lines == [] and scores.shape == (0,)
        with pytest.raises(ValueError, match="found no straight lines"):
            detect_lines(synthetic, model=pole, detector=detector)


def test_too_few_lines_is_undetermined(detector):
    # two edges through the centre (a vertical and a horizontal one: quadrants), which no
    # radial model bends: the identity, undetermined, with the reason
    a = render_edge((320, 240), 0.0, 159.5) / 200
    b = render_edge((320, 240), np.pi / 2, 119.5) / 200
    img = 60 + 150 * np.abs(a - b)
    res = fit_image(img.astype(np.float32), detector=detector)
    assert not res.fit.determined and not res.determined
    # whichever test fails first says why
    assert re.search("through the centre|corner correction uncertain", res.fit.message)
    assert "UNDETERMINED" in res.report()
    # half of it: fewer lines than a fit needs, the identity returned
    res = fit_image(img[:, :150].astype(np.float32), detector=detector)
    assert not res.fit.determined and res.lines is None
    assert "found 1 straight line, at least 4 are needed" in res.fit.message
    assert np.array_equal(res.model.coeffs, [1.0]) and "UNDETERMINED" in res.report()
    with pytest.raises(ValueError, match="found no straight lines"):
        detect_lines(np.full((64, 64), 9, np.uint8), detector=detector)


def test_overlay_written(tmp_path, synthetic, detector):
    import cv2
    ls = detect_lines(synthetic, detector=detector)
    path = write_overlay(tmp_path / "overlay.png", synthetic, ls.detection)
    out = cv2.imread(str(path))
    assert out.shape == SIZE[::-1] + (3,)
    # colour only where there are edge points; the picture is grey elsewhere
    colourful = np.ptp(out.astype(int), axis=2) > 60
    assert 0.5 * len(ls.detection.edges) < colourful.sum() <= len(ls.detection.edges)
    assert not list(tmp_path.glob(".*tmp*"))
    with pytest.raises(FileExistsError):      # the CLI's rule: no replacing without --overwrite
        write_overlay(path, synthetic, ls.detection, overwrite=False)


def test_bad_options(synthetic, detector):
    with pytest.raises(ValueError, match="tol"):
        LineDetector(tol=-1)
    with pytest.raises(ValueError, match="min_points"):
        LineDetector(min_points=0)
    with pytest.raises(ValueError, match="kind"):
        fit_image(synthetic, kind="fisheye", detector=detector)
    with pytest.raises(ValueError, match="non-empty"):
        fit_image([], detector=detector)
    with pytest.raises(ValueError, match="one size"):
        fit_image([synthetic, synthetic[:200]], detector=detector)
    with pytest.raises(TypeError, match="numpy array"):
        detect_lines("photo.png", detector=detector)


#: (folder, image, bound on the RMS straightness after the fit (undistorted pixels, k0 = 1),
#: the verdict: True / False, or None where it is not held (chicago: a wrong model; its
#: corrections are judged on IPOL's points by bench/bench_autofit.py))
#: (lines lengthened at their ends, autofit.EXTEND_TOL, reach where two coefficients straighten
#: them less: building_1_1 0.72 -> 1.08 px, chicago 0.97 -> 1.49 px; the others stay below 1)
REAL = [("images_ipol106", name, 1.0, True) for name in
        ("building_2_1.png", "pattern_1.png", "pattern_2.png")]
REAL += [("images_ipol106", "building_1_1.png", 1.2, True),
         ("lines_ipol130", "building.png", 1.0, True), ("lines_ipol130", "rubiks.png", 1.0, True),
         ("lines_ipol130", "chicago.png", 1.6, None),
         ("images_ipol2010", "calibration_pattern.png", 0.2, True)]
# weakly distorted, or lines that a two-coefficient model does not quite straighten: the
# corner correction is known to a few pixels only, and the verdict says so
REAL += [("images_ipol106", "door.png", 1.0, False), ("images_ipol2010", "Marina.png", 1.0, False),
         ("images_ipol2010", "Seminario.png", 1.0, False)]


@pytest.mark.slow
@pytest.mark.parametrize("folder,name,rms_max,verdict", REAL)
def test_real_photo(shared_data, tmp_path, detector, folder, name, rms_max, verdict,
                    record_property):
    import cv2
    path = shared_data / folder / name
    if not path.is_file():
        pytest.skip(f"{path} absent")
    img = cv2.imread(str(path))
    res = fit_image(img, detector=detector)
    n_lines, rms, fit = len(res.lines), res.fit.rms_after, res.fit
    record_property("lines", n_lines)
    record_property("rms_after", rms)
    print(f"{folder}/{name}: {n_lines} lines, {res.lines.n_points} points used, RMS "
          f"{fit.rms_before:.3f} -> {rms:.3f} px, centre {res.model.center}, {fit.message}")
    assert n_lines >= 15 and rms < rms_max and rms < fit.rms_before
    assert fit.heldout_after < 0.8 * fit.heldout_before
    if verdict is not None:
        assert fit.determined is verdict, fit.message
    if fit.determined:
        assert fit.message.startswith("corner moves")
        # how far the lines reach toward the corner: the farthest point's radius
        c = res.model.center
        reach = max(np.hypot(*(a - c).T).max() for a in res.lines.lines) / far_radius(
            c, (img.shape[1], img.shape[0]))
        assert f"lines reach {reach:.0%} of the way" in fit.message
    else:
        assert re.search("corner correction uncertain|depends on its start", fit.message)
        assert fit.corner_shift_std > 1.0 or "depends on its start" in fit.message
    # the centre stays within fit_lines' bound (weakly distorted photos: held at the start)
    h, w = img.shape[:2]
    mid = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    assert np.all(np.abs(res.model.center - mid) <= CENTER_BOUND * np.array([w, h]) + 1e-6)
    out = write_overlay(tmp_path / f"{path.stem}_overlay.png", img, res.detections[0])
    assert cv2.imread(str(out)).shape == img.shape

"""fit_lines on synthetic scenes (straight lines carried into the image through a known model's
inverse): recovery of L(r) and of the centre, noise, division kind, robust loss, degenerate
sets, argument checks."""
import numpy as np
import pytest

import gpudist
from gpudist.fit import LineSet, fit_lines
from gpudist.fit.fit import zoom_factor
from gpudist.fit.synthetic import synthetic_lines
from gpudist.models import RadialModel

SIZE = (1000, 750)
TRUE = RadialModel((510.3, 369.2), [1, 0, 4e-7, 0, 2e-13])
TRUE_DIV = RadialModel((490.3, 380.2), [1, 0, -3e-7, 0, -1e-13], kind="division")
R = np.linspace(0, np.hypot(*SIZE) / 2 + 30, 200)


def _l_err(model, true):
    return float(np.max(np.abs(model.factor(R) - true.factor(R)) / np.abs(true.factor(R))))


@pytest.fixture(scope="module")
def clean():
    return synthetic_lines(TRUE, SIZE, 20, 100, seed=0)


def test_public_names():
    for name in ("LineSet", "read_lines", "write_lines", "fit_lines"):
        assert name in gpudist.__all__ and hasattr(gpudist, name)


def test_noise_free_known_centre(clean):
    res = fit_lines(clean, image_size=SIZE, center=TRUE.center, zoom=False)
    assert res.determined
    assert isinstance(res.model, RadialModel)
    assert _l_err(res.model, TRUE) < 1e-6
    assert _l_err(res.algebraic_model, TRUE) < 1e-6          # E = 0 at the truth: exact
    assert res.rms_after < 1e-5 < res.rms_before         # the moments' precision floor


def test_noise_free_centre_from_image_centre(clean):
    res = fit_lines(LineSet(clean), image_size=SIZE, optimize_center=True, zoom=False)
    assert res.determined, res.message
    assert np.max(np.abs(res.center - TRUE.center)) < 0.01
    assert _l_err(res.model, TRUE) < 1e-6
    assert res.iterations["centres_tried"] > 1


def test_poor_start_centre(clean):
    res = fit_lines(clean, image_size=SIZE, center=(430.0, 300.0), optimize_center=True,
                    zoom=False)
    assert np.max(np.abs(res.center - TRUE.center)) < 0.01


def test_centre_well_determined_has_small_standard_error(clean):
    res = fit_lines(clean, image_size=SIZE, optimize_center=True, zoom=False)
    assert res.center_determined and res.message == "ok"
    assert np.all(res.center_std < 0.05)
    assert "standard error" in res.report() and "WEAKLY" not in res.report()
    fixed = fit_lines(clean, image_size=SIZE, center=TRUE.center, zoom=False)
    assert fixed.center_determined and np.all(np.isnan(fixed.center_std))


def test_weak_distortion_centre_is_held_not_wandering():
    """Nearly straight lines (k2 = 2e-9, 0.5 px noise) barely constrain the centre: unbounded,
    it runs off thousands of pixels; bounded, it runs into the box, so it is held at the start,
    the coefficients refitted there, and the result says the centre is weakly determined.
    The corners move by 0.5 px under the true model; 12 noisy lines give that to about 1 px
    only, so the model is not determined, and the message says so with the figures."""
    true = RadialModel((510.3, 369.2), [1, 0, 2e-9])
    lines = synthetic_lines(true, SIZE, 12, 60, noise=0.5, seed=1)
    free = fit_lines(lines, image_size=SIZE, optimize_center=True, center_bound=None)
    assert np.hypot(*(free.center - true.center)) > 1000 and not free.center_determined
    res = fit_lines(lines, image_size=SIZE, optimize_center=True)
    assert not res.determined and not res.center_determined
    assert "corner correction uncertain" in res.message and res.corner_shift_std >= 1.0
    assert np.allclose(res.center, [499.5, 374.5])
    assert "centre weakly determined" in res.message and "held at the start" in res.message
    assert "WEAKLY DETERMINED" in res.report()
    assert res.rms_after < 0.6


def test_start_outside_the_bound_is_moved_in(clean):
    res = fit_lines(clean, image_size=SIZE, center=(-500.0, -500.0), optimize_center=True,
                    zoom=False)
    assert np.max(np.abs(res.center - TRUE.center)) < 0.01 and res.center_determined
    assert "outside the centre bound" in res.message
    # a larger bound holds a farther start as it is
    res = fit_lines(clean, image_size=SIZE, center=(300.0, 200.0), optimize_center=True,
                    zoom=False, center_bound=0.5)
    assert "outside" not in res.message
    assert np.max(np.abs(res.center - TRUE.center)) < 0.01


def test_local_centre_search_from_a_near_start(clean):
    """center_search="local": no grid, one algebraic solve at the start, then the continuous
    refinement: the same centre and model as the grid search from a start a few pixels off."""
    grid = fit_lines(clean, image_size=SIZE, optimize_center=True, zoom=False)
    res = fit_lines(clean, image_size=SIZE, center=TRUE.center + [6.0, -4.0],
                    optimize_center=True, zoom=False, center_search="local")
    assert res.iterations["centres_tried"] == 1 < grid.iterations["centres_tried"]
    assert np.max(np.abs(res.center - TRUE.center)) < 0.01
    assert _l_err(res.model, TRUE) < 1e-6 and res.center_determined
    # without a free centre the option changes nothing
    a = fit_lines(clean, image_size=SIZE, center_search="local")
    b = fit_lines(clean, image_size=SIZE)
    assert np.array_equal(a.model.coeffs, b.model.coeffs)


def test_zoom_keeps_shape_and_resolution(clean):
    res = fit_lines(clean, image_size=SIZE, optimize_center=True)
    s = res.zoom
    assert 0.5 < s < 1.0                                # barrel: the correction expands
    assert res.model.coeffs[0] == pytest.approx(s)
    # L up to the zoom is the truth
    assert np.max(np.abs(res.model.factor(R) / s - TRUE.factor(R)) / TRUE.factor(R)) < 1e-6
    # the zoomed model maps the image onto about the same radii (least squares)
    assert zoom_factor(res.model, SIZE) == pytest.approx(1.0, abs=1e-9)


def test_noise_level(rng):
    noise = 0.3
    lines = synthetic_lines(TRUE, SIZE, 30, 150, noise=noise, seed=4)
    res = fit_lines(lines, image_size=SIZE, optimize_center=True)
    assert res.determined
    assert 0.8 * noise < res.rms_after < 1.1 * noise
    assert res.rms_before > 4 * noise
    assert _l_err(res.model.__class__(res.model.center, res.model.coeffs / res.zoom), TRUE) < 5e-3
    assert np.max(np.abs(res.center - TRUE.center)) < 3.0
    assert res.energies_after["point"] < res.energies_before["point"]
    assert res.energies_after["algebraic"] < res.energies_before["algebraic"]
    assert res.energies_after["distance"] < res.energies_before["distance"]


def test_division_kind():
    lines = synthetic_lines(TRUE_DIV, SIZE, 20, 100, seed=5)
    res = fit_lines(lines, image_size=SIZE, optimize_center=True, kind="division", zoom=False)
    assert res.model.kind == "division"
    assert _l_err(res.model, TRUE_DIV) < 1e-6
    assert np.max(np.abs(res.center - TRUE_DIV.center)) < 0.01


def test_division_zoom():
    lines = synthetic_lines(TRUE_DIV, SIZE, 20, 100, seed=5)
    res = fit_lines(lines, image_size=SIZE, center=TRUE_DIV.center, kind="division")
    assert res.model.coeffs[0] == pytest.approx(1 / res.zoom)
    assert zoom_factor(res.model, SIZE) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("params", [(2,), (1, 2), (2, 4, 6)])
def test_other_parameter_sets(params):
    coeffs = np.zeros(max(params) + 1)
    coeffs[0] = 1
    vals = {1: 1e-5, 2: 3e-7, 4: 1e-13, 6: 1e-19}
    for e in params:
        coeffs[e] = vals[e]
    true = RadialModel((505.0, 370.0), coeffs)
    lines = synthetic_lines(true, SIZE, 20, 100, seed=6)
    res = fit_lines(lines, image_size=SIZE, center=true.center, params=params, zoom=False)
    assert _l_err(res.model, true) < 1e-6


def test_robust_loss_with_outliers():
    rng = np.random.default_rng(5)
    lines = [a.copy() for a in synthetic_lines(TRUE, SIZE, 20, 100, noise=0.2, seed=3)]
    for a in lines:
        idx = rng.choice(len(a), 5, replace=False)
        a[idx] += rng.normal(0, 30, (5, 2))
    plain = fit_lines(lines, image_size=SIZE, optimize_center=True, zoom=False)
    robust = fit_lines(lines, image_size=SIZE, optimize_center=True, zoom=False, loss="cauchy")
    assert _l_err(robust.model, TRUE) < 5e-3
    assert np.max(np.abs(robust.center - TRUE.center)) < 1.0
    assert _l_err(robust.model, TRUE) < _l_err(plain.model, TRUE)


def test_degenerate_sets_say_undetermined():
    c = np.array([499.5, 374.5])
    t = np.linspace(-300, 300, 50)[:, None]
    radial = [c + t * [[0.6, 0.8]], c + t * [[1.0, 0.0]]]
    res = fit_lines(radial, image_size=SIZE)
    assert not res.determined and "no distortion information" in res.message
    assert np.all(np.isfinite(res.model.coeffs)) and np.array_equal(res.model.coeffs, [1.0])
    # straight lines (all collinear) with a free centre: the centre is undetermined
    flat = [c + t * [[0.6, 0.8]] + [50, -30]] * 3
    res = fit_lines(flat, image_size=SIZE, optimize_center=True)
    assert not res.determined and "centre" in res.message
    assert np.all(np.isfinite(res.model.coeffs)) and np.all(np.isfinite(res.model.center))
    # a single distorted line: a finite model, whatever the status
    one = synthetic_lines(TRUE, SIZE, 1, 100, seed=8)
    res = fit_lines(one, image_size=SIZE, optimize_center=True)
    assert np.all(np.isfinite(res.model.coeffs)) and "status" in res.report()


def test_report_and_result_fields(clean):
    res = fit_lines(clean, image_size=SIZE)
    text = res.report()
    for word in ("RMS straightness", "E_algebraic", "E_distance", "E_point", "centre",
                 "timings", "iterations"):
        assert word in text
    assert res.line_rms_after.shape == (20,) and res.line_rms_before.shape == (20,)
    assert set(res.timings) >= {"algebraic", "refine", "total"}
    assert res.model.image_size == SIZE
    # the report's worst line is the worst of line_rms_after, a number
    assert f"per line max {res.line_rms_after.max():.4f} px" in text


@pytest.mark.parametrize("kw, exc, words", [
    ({"image_size": (0, 10)}, ValueError, "positive"),
    ({"image_size": "big"}, TypeError, "width, height"),
    ({"kind": "fisheye"}, ValueError, "kind"),
    ({"loss": "l2"}, ValueError, "loss"),
    ({"params": (2, 2)}, ValueError, "distinct"),
    ({"params": (0, 2)}, ValueError, "params"),
    ({"params": "k2"}, ValueError, "params"),
    ({"center": (1.0, np.nan)}, ValueError, "finite"),
    ({"optimize_center": "yes"}, TypeError, "optimize_center"),
    ({"zoom": "no"}, TypeError, "zoom"),
    ({"center_bound": 0.0}, ValueError, "center_bound"),
    ({"center_search": "pattern"}, ValueError, "center_search"),
    ({"center_bound": True}, ValueError, "center_bound"),
    ({"center_bound": "wide"}, ValueError, "center_bound"),
])
def test_bad_arguments(clean, kw, exc, words):
    args = {"image_size": SIZE}
    args.update(kw)
    with pytest.raises(exc, match=words):
        fit_lines(clean[:3], **args)


def test_fit_demo_undistorts_the_scene():
    from gpudist.fit.synthetic import fit_demo
    img = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    img[::25] = 200
    printed = []
    res, out = fit_demo(TRUE, SIZE, image=img, n_lines=12, n_points=80, out=printed.append)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert res.rms_after < 0.5 and any("E_point" in p for p in printed)


@pytest.mark.parametrize("kind", ["polynomial", "division"])
def test_warm_start_reaches_the_cold_fit(kind):
    """fit_lines(start=model): the refinement from a given model (no algebraic step, no centre
    search) ends where the cold fit does, for a start a few pixels and per cent off; a start
    of the other kind is refused."""
    true = TRUE if kind == "polynomial" else TRUE_DIV
    lines = synthetic_lines(true, SIZE, 20, 100, noise=0.3, seed=6)
    cold = fit_lines(lines, image_size=SIZE, optimize_center=True, kind=kind, zoom=False)
    coeffs = np.pad(cold.model.coeffs, (0, 5 - cold.model.coeffs.size)) * [1, 1, 1.05, 1, 0.9]
    start = RadialModel(cold.model.center + [3.0, -2.0], coeffs, kind=kind)
    warm = fit_lines(lines, image_size=SIZE, optimize_center=True, kind=kind, zoom=False,
                     start=start)
    assert warm.iterations["algebraic_sweeps"] == 0 < cold.iterations["algebraic_sweeps"]
    assert np.max(np.abs(warm.model.center - cold.model.center)) < 1e-3
    assert _l_err(warm.model, cold.model) < 1e-6
    assert warm.corner_shift_std == pytest.approx(cold.corner_shift_std, rel=1e-3)
    assert warm.determined == cold.determined
    other = RadialModel(start.center, [1.0, 0.0, 1e-7], kind="division" if kind ==
                        "polynomial" else "polynomial")
    with pytest.raises(TypeError, match="start"):
        fit_lines(lines, image_size=SIZE, kind=kind, start=other)

"""RadialModel: validation, forward/inverse round trips, root selection, persistence."""
import json

import numpy as np
import pytest

from gpudist import RadialModel
from gpudist import reference as ref

# Models with several real roots of P, regions without any, and the division kind.
MODELS = {
    "barrel": RadialModel((320.5, 240.25), [1.0, 0.0, 2e-7, 0.0, 1e-13]),
    "pincushion": RadialModel((300, 250), [1.0, 0.0, -1.2e-6]),
    "mixed_k2_k4": RadialModel((160, 120), [1.0, 0.0, 3e-6, 0.0, -2e-11]),  # fold + extra roots
    "odd_terms": RadialModel((330, 230), [1.0, 1e-4, 2e-7, -3e-10]),
    "division": RadialModel((150, 110), [1.0, 0.0, 2e-6], kind="division"),
    "division_k4": RadialModel((150, 110), [1.0, 0.0, -8e-6, 0.0, 2e-10], kind="division"),
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_round_trip_distort_undistort(name, rng):
    model = MODELS[name]
    pts = rng.uniform([0, 0], [320, 240], size=(2000, 2))
    src = model.distort_points(pts)
    ok = np.isfinite(src).all(axis=1)
    assert ok.mean() > 0.5
    back = model.undistort_points(src[ok])
    np.testing.assert_allclose(back, pts[ok], atol=1e-6, rtol=0)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_inverse_is_nearest_positive_root(name, rng):
    """The interval/Newton inverse picks the same root as the companion-matrix reference."""
    model = MODELS[name]
    rh = np.concatenate([rng.uniform(0, 450, 3000), [0.0, 1e-3]])
    lam = model.inverse_factor(rh)
    lam_ref = ref.inverse_factor_roots(model, rh)
    lam_ref[rh == 0] = lam[rh == 0]   # the centre: lambda is 1/k0 by definition
    g, dg = model._g_and_dg(np.where(np.isfinite(lam), lam * rh, 1.0))
    well = np.abs(dg) > 0.05
    assert np.array_equal(np.isnan(lam)[well], np.isnan(lam_ref)[well])
    both = well & np.isfinite(lam)
    np.testing.assert_allclose(lam[both], lam_ref[both], rtol=1e-9)


def test_fold_has_no_source_beyond_it():
    model = MODELS["mixed_k2_k4"]
    first = model.monotone_intervals()[0]
    r_fold, g_fold = first[1], first[3]
    assert model.inverse_factor(g_fold * 0.99) == pytest.approx(
        ref.inverse_factor_roots(model, [g_fold * 0.99])[0], rel=1e-9)
    assert np.isnan(model.inverse_factor(g_fold * 1.01))     # beyond the fold: no source
    assert np.isnan(ref.inverse_factor_roots(model, [g_fold * 1.01])[0])
    assert not model.is_invertible(r_fold * 1.01)
    assert model.is_invertible(r_fold * 0.99)


def test_invertible_without_critical_points():
    # g = r L(r) increasing everywhere: one interval, to infinity
    assert RadialModel((0, 0), [1.0, 0.0, 1e-7]).is_invertible(5000.0)
    assert RadialModel((0, 0), [1.0, 0.0, 2e-6], kind="division").is_invertible(300.0)
    assert not RadialModel((0, 0), [1.0, 0.0, 2e-6], kind="division").is_invertible(800.0)  # fold at 707


def test_several_roots_prefers_nearest_to_one():
    # P has the real roots ~0.927 and ~2.59 at this radius: the nearer to 1 wins
    model = MODELS["mixed_k2_k4"]
    lam = model.inverse_factor(199.2)
    roots = np.roots(np.concatenate([[1.0], -model.coeffs * 199.2 ** np.arange(5)])[::-1])
    real = np.sort(roots[np.abs(roots.imag) < 1e-9].real)
    assert (real > 0).sum() == 2
    assert lam == pytest.approx(real[(real > 0)][np.argmin(np.abs(real[real > 0] - 1))], rel=1e-12)


def test_identity_model_is_identity(rng):
    m = RadialModel((10, 20), [1.0])
    pts = rng.uniform(-100, 100, (50, 2))
    np.testing.assert_allclose(m.distort_points(pts), pts, atol=1e-12)
    np.testing.assert_allclose(m.undistort_points(pts), pts, atol=1e-12)


def test_centre_maps_to_itself():
    m = MODELS["barrel"]
    np.testing.assert_allclose(m.distort_points([m.center]), [m.center])


def test_save_load_round_trip(tmp_path):
    m = RadialModel((321.25, 240.5), [1.0, 0.0, 1e-7, 0.0, 3e-14], kind="division",
                    image_size=(640, 480))
    path = tmp_path / "model.json"
    m.save(path)
    data = json.loads(path.read_text())
    assert data["type"] == "RadialModel" and data["kind"] == "division"
    assert data["image_size"] == [640, 480]
    back = RadialModel.load(path)
    assert back == m and hash(back) == hash(m)
    assert "RadialModel(center=(321.25, 240.5)" in repr(back)
    assert back != RadialModel((321.25, 240.5), [1.0, 0.0, 1e-7])


def test_inputs_are_not_modified(rng):
    m = MODELS["barrel"]
    pts = rng.uniform(0, 300, (10, 2))
    keep = pts.copy()
    m.distort_points(pts)
    m.undistort_points(pts)
    assert np.array_equal(pts, keep)


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(center=(1, 2), coeffs=[]), ValueError, "at least 1"),
    (dict(center=(1, 2), coeffs=[1.0, np.nan]), ValueError, "finite"),
    (dict(center=(1, 2), coeffs=[0.0, 0.0]), ValueError, "non-zero"),
    (dict(center=(1, 2, 3), coeffs=[1.0]), ValueError, "expected 2 values"),
    (dict(center=(1, np.inf), coeffs=[1.0]), ValueError, "finite"),
    (dict(center=(1, 2), coeffs=[1.0], kind="fisheye"), ValueError, "'polynomial', 'division'"),
    (dict(center=(1, 2), coeffs=[0.0, 1.0], kind="division"), ValueError, "k_0"),
    (dict(center=(1, 2), coeffs="abc"), TypeError, "sequence of numbers"),
    (dict(center=(1, 2), coeffs=[1.0], image_size=(0, 5)), ValueError, "positive"),
])
def test_bad_model_arguments(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        RadialModel(**kwargs)


def test_bad_points_shape():
    with pytest.raises(ValueError, match=r"expected shape \(N, 2\)"):
        MODELS["barrel"].distort_points(np.zeros((4, 3)))


def test_load_refuses_other_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"type": "Something"}')
    with pytest.raises(ValueError, match="RadialModel"):
        RadialModel.load(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        RadialModel.load(path)


def test_rescaled_keeps_the_lens(rng):
    """Half-size frames: the same scene point (pixel edges scale, pixel centres shift by
    half a pixel) undistorts to the same, scaled point."""
    m = RadialModel((321.25, 240.5), [1.0, 0.0, 2e-7, 0.0, 1e-13], image_size=(640, 480))
    half = m.rescaled((320, 240))
    assert half.image_size == (320, 240)
    pts = rng.uniform(0, 639, (50, 2))
    scaled = 0.5 * (pts + 0.5) - 0.5
    np.testing.assert_allclose(half.undistort_points(scaled),
                               0.5 * (m.undistort_points(pts) + 0.5) - 0.5, atol=1e-9)
    with pytest.raises(ValueError, match="aspect ratio"):
        m.rescaled((320, 200))
    with pytest.raises(ValueError, match="no image_size"):
        RadialModel((1, 2), [1.0]).rescaled((10, 10))


def test_models_equal_up_to_signed_zeros_hash_equal():
    a = RadialModel((0.0, 10.0), [1.0, 0.0, 1e-7])
    b = RadialModel((-0.0, 10.0), [1.0, -0.0, 1e-7])
    assert a == b
    assert hash(a) == hash(b)
    assert len({a, b}) == 1


def test_polyval_is_numpys_to_the_bit():
    """radial._polyval (the inverse's Newton steps) takes numpy's Horner steps in its order:
    the same values bit for bit, for arrays, numpy scalars and floats."""
    from gpudist.models.radial import _polyval
    rng = np.random.default_rng(7)
    for n in range(1, 8):
        c = rng.normal(size=n) * 10.0 ** rng.integers(-12, 1, size=n)
        x = rng.uniform(0.0, 2000.0, 257)
        assert np.array_equal(_polyval(x, c), np.polynomial.polynomial.polyval(x, c))
        for v in (float(x[0]), np.float64(x[1])):
            assert _polyval(v, c) == np.polynomial.polynomial.polyval(v, c)

"""Figures a zoom cannot change (gpudist.fit.measure) and the corner shift's standard error
(fit_lines), held against known models and repeated noisy fits."""
import numpy as np
import pytest

from gpudist import RadialModel, fit_lines
from gpudist.fit import measure
from gpudist.fit.fit import zoomed
from gpudist.fit.synthetic import synthetic_lines

SIZE = (640, 480)
TRUE = RadialModel((330.0, 228.0), [1.0, 0.0, 8e-7], image_size=SIZE)


def test_unit_model_and_zoom_invariance():
    lines = synthetic_lines(TRUE, SIZE, 12, 80, noise=0.3, seed=2)
    for source in (True, False):
        a = measure.straightness(TRUE, lines, source)
        b = measure.straightness(zoomed(TRUE, 0.6), lines, source)
        assert a == pytest.approx(b, rel=1e-12) and a < 0.4
    assert measure.straightness(None, lines) > 1.0
    assert measure.unit_model(zoomed(TRUE, 0.6)).coeffs[0] == 1.0


def test_corner_shift_of_known_models():
    w, h = SIZE
    identity = RadialModel(((w - 1) / 2, (h - 1) / 2), [1.0])
    assert measure.corner_shift(identity, SIZE) == 0.0
    # barrel correction (expands): the output corner shows the photo's point at the
    # radius rho with rho L(rho) = r_corner
    c = identity.center
    r = np.hypot(w / 2, h / 2)
    k = 0.2 / r ** 2
    barrel = RadialModel(c, [1.0, 0.0, k])
    rho = barrel._inverse_radius(np.array([r]))[0]
    assert measure.corner_shift(barrel, SIZE) == pytest.approx(r - rho, rel=1e-6)
    # pincushion correction (shrinks): the photo's corner moves in by r (1 - L(r))
    pin = RadialModel(c, [1.0, 0.0, -k])
    assert measure.corner_shift(pin, SIZE) == pytest.approx(0.2 * r, rel=1e-6)
    # a zoom changes nothing
    assert measure.corner_shift(zoomed(barrel, 0.7), SIZE) == pytest.approx(r - rho)


def test_corner_shift_error_is_calibrated():
    """Over repeated noisy fits, the reported standard error of the corner shift is of the
    size of the spread of the shifts (within a factor 2.5 either way)."""
    shifts, stds = [], []
    for seed in range(8):
        lines = synthetic_lines(TRUE, SIZE, 10, 60, noise=0.7, seed=seed)
        res = fit_lines(lines, image_size=SIZE, center=TRUE.center, params=(2,))
        shifts.append(res.corner_shift)
        stds.append(res.corner_shift_std)
    spread, typical = np.std(shifts, ddof=1), np.median(stds)
    assert 0.4 < typical / spread < 2.5, (typical, spread)
    assert abs(np.mean(shifts) - measure.corner_shift(TRUE, SIZE)) < 3 * typical


def test_fit_reports_figures_at_unit_magnification():
    lines = synthetic_lines(TRUE, SIZE, 16, 80, noise=0.3, seed=5)
    a = fit_lines(lines, image_size=SIZE, center=TRUE.center, zoom=True)
    b = fit_lines(lines, image_size=SIZE, center=TRUE.center, zoom=False)
    assert a.zoom != 1.0 and b.zoom == 1.0
    for name in ("rms_after", "rms_source", "corner_shift", "corner_shift_std"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-9), name
    assert a.determined and "corner shift" in a.report()


@pytest.mark.parametrize("kind, k2, k4", [("polynomial", 8e-7, 0.0), ("polynomial", -6e-7, 1e-12),
                                          ("division", -8e-7, 0.0), ("division", 5e-7, -1e-12)])
def test_corner_shift_gradient_matches_central_differences(kind, k2, k4):
    """The analytic gradient (implicit-function derivative at the farthest-moving frame
    point) against central differences of corner_shift, for expanding and shrinking models
    of both kinds; a coefficient at zero (trimmed from the model) still gets its derivative."""
    c = np.array([331.0, 226.0])
    model = RadialModel(c, [1.0, 0.0, k2, 0.0, k4], kind=kind)
    shift, g_k, g_c = measure.corner_shift_gradient(model, SIZE, 5)
    assert shift == measure.corner_shift(model, SIZE) and shift > 10.0
    assert g_k.shape == (5,) and g_k[0] == 0.0

    def num(coeffs=model.coeffs, centre=c, j=None, h=None, axis=None):
        up, down = np.pad(coeffs, (0, 5 - coeffs.size)), np.pad(coeffs, (0, 5 - coeffs.size))
        cu, cd = centre.copy(), centre.copy()
        if j is not None:
            up[j] += h
            down[j] -= h
        else:
            cu[axis] += h
            cd[axis] -= h
        f = [measure.corner_shift(RadialModel(x, k, kind=kind), SIZE)
             for x, k in ((cu, up), (cd, down))]
        return (f[0] - f[1]) / (2 * h)

    assert g_k[2] == pytest.approx(num(j=2, h=1e-12), rel=1e-5)
    assert g_k[4] == pytest.approx(num(j=4, h=1e-19), rel=1e-5)
    for axis in (0, 1):
        assert g_c[axis] == pytest.approx(num(axis=axis, h=1e-4), rel=1e-4, abs=1e-7)

"""Steps of fit_image on their own: the over-relaxed next model of the alternation."""
import numpy as np

from gpudist import RadialModel
from gpudist.autofit import RELAX, _relaxed

SIZE = (640, 480)


def test_relaxed_goes_relax_times_the_step():
    a = RadialModel((320.0, 240.0), [1.0, 0.0, 1e-7], image_size=SIZE)
    b = RadialModel((324.0, 238.0), [1.0, 0.0, 2e-7, 0.0, 1e-13], image_size=SIZE)
    out = _relaxed(a, b, SIZE)
    assert np.allclose(out.center, a.center + RELAX * (b.center - a.center))
    assert np.allclose(out.coeffs, [1.0, 0.0, 1e-7 + RELAX * 1e-7, 0.0, RELAX * 1e-13])
    assert out.kind == b.kind


def test_relaxed_keeps_the_fit_across_kinds_and_outside_the_invertible_models():
    start = RadialModel((320.0, 240.0), [1.0, 0.0, -1e-6], kind="division")
    fitted = RadialModel((322.0, 240.0), [1.0, 0.0, 1e-7], image_size=SIZE)
    assert _relaxed(start, fitted, SIZE) is fitted
    # r + k r^3 folds where 1 + 3 k r^2 < 0: k = -2.0e-6 holds over the frame (r = 400),
    # the step made RELAX = 1.5 times (k = -2.2e-6) does not
    a = RadialModel((320.0, 240.0), [1.0, 0.0, -1.6e-6], image_size=SIZE)
    b = RadialModel((320.0, 240.0), [1.0, 0.0, -2.0e-6], image_size=SIZE)
    far = np.hypot(320.0, 240.0)
    assert b.is_invertible(far)
    assert not RadialModel(a.center, [1.0, 0.0, -2.2e-6]).is_invertible(far)
    assert _relaxed(a, b, SIZE, omega=1.5) is b

"""fit_lines on real edge points of straight lines in wide-angle photos (IPOL 130 examples):
the RMS straightness before and after, printed (pytest -s) and checked."""
import time

import numpy as np
import pytest

from gpudist.evaluate import straightness
from gpudist.fit import LineSet, fit_lines, ipol, measure, read_lines
from gpudist.framing import far_radius

FILES = ipol.SIZES


@pytest.mark.parametrize("name", sorted(FILES))
def test_real_lines_straighten(shared_data, name):
    size = FILES[name]
    ls = LineSet(read_lines(shared_data / "lines_ipol130" / name))
    fixed = fit_lines(ls, image_size=size)
    t0 = time.perf_counter()
    res = fit_lines(ls, image_size=size, optimize_center=True)
    ms = (time.perf_counter() - t0) * 1e3
    print(f"\n{name}: {ls.n_points} points, RMS {res.rms_before:.3f} px -> "
          f"{fixed.rms_after:.3f} px (image centre) -> {res.rms_after:.3f} px (centre "
          f"({res.center[0]:.1f}, {res.center[1]:.1f})); source-pixel RMS "
          f"{fixed.rms_source:.3f} -> {res.rms_source:.3f} px; {ms:.0f} ms")
    # the corner correction is known to 1 % of itself on building and rubiks; a polynomial
    # on chicago's lines, or any model at the image centre, leaves it a few px uncertain
    for fit in (res, fixed):
        uncertain = f"corner correction uncertain: {fit.corner_shift:.1f} +- "
        assert fit.determined or fit.message.startswith(uncertain), fit.message
        assert fit.corner_shift_std < 0.1 * fit.corner_shift
    assert res.rms_after < 0.35 * res.rms_before        # k0 = 1: zoom-free
    # the centre is a free parameter of the same objective: it can only do better
    assert res.rms_source <= fixed.rms_source * 1.0001
    w, h = size
    assert abs(res.center[0] - w / 2) < w / 4 and abs(res.center[1] - h / 2) < h / 4
    assert np.all(np.isfinite(res.model.coeffs))


def test_three_coefficients_with_an_odd_power(shared_data):
    """k1, k2, k3 on a real file: E keeps decreasing towards non-invertible models, so the
    algebraic step reaches no strict minimum; its invertible model still starts the
    refinement, which straightens the lines (and decides what is determined)."""
    ls = LineSet(read_lines(shared_data / "lines_ipol130" / "building_lines_a.txt"))
    size = FILES["building_lines_a.txt"]
    res = fit_lines(ls, image_size=size, params=(1, 2, 3))
    # three free coefficients extrapolate to the corners less surely than two
    assert res.corner_shift_std > fit_lines(ls, image_size=size).corner_shift_std
    assert not res.determined and "corner correction uncertain" in res.message
    assert res.rms_after < 0.15 * res.rms_before
    assert res.rms_after < fit_lines(ls, image_size=size, params=(2,)).rms_after


def test_poor_start_stays_in_the_centre_bound(shared_data):
    """From (-500, -500), unbounded, the centre runs off to about (-5400, -4300) (a far centre
    with large coefficients straightens these lines a little better); the bound moves the start
    into the box and the refinement finds the same centre as from the image centre."""
    ls = LineSet(read_lines(shared_data / "lines_ipol130" / "building_lines_a.txt"))
    size = FILES["building_lines_a.txt"]
    ref = fit_lines(ls, image_size=size, optimize_center=True)
    far = fit_lines(ls, image_size=size, center=(-500.0, -500.0), optimize_center=True,
                    center_bound=None)
    assert np.hypot(*(far.center - ref.center)) > 2000
    res = fit_lines(ls, image_size=size, center=(-500.0, -500.0), optimize_center=True)
    assert np.max(np.abs(res.center - ref.center)) < 0.1 and res.center_determined
    assert "outside the centre bound" in res.message
    assert res.corner_shift == pytest.approx(ref.corner_shift, rel=1e-3)


@pytest.mark.parametrize("name", sorted(ipol.PUBLISHED))
def test_straighter_than_ipols_published_models_in_both_measures(shared_data, name):
    """Issue 9 item 7: on the lines IPOL's program found, fit_lines (division, centre free)
    is straighter than the program's own model in IPOL's measure (undistorted pixels, k0 = 1,
    points pooled: FitResult.rms_after) and in source pixels (the refinement's objective)."""
    lines = read_lines(shared_data / "lines_ipol130" / name)
    pub = ipol.published_model(name)
    res = fit_lines(lines, image_size=ipol.SIZES[name], optimize_center=True, kind="division")
    print(f"\n{name}: IPOL measure {res.rms_after:.4f} px (published "
          f"{straightness(pub, lines):.4f}); source pixels "
          f"{measure.straightness(res.model, lines):.4f} px (published "
          f"{measure.straightness(pub, lines):.4f})")
    assert res.rms_after == pytest.approx(straightness(res.model, lines), rel=1e-9)
    assert res.rms_after < straightness(pub, lines)
    assert measure.straightness(res.model, lines) < measure.straightness(pub, lines)
    assert res.model.is_invertible(far_radius(res.model.center, ipol.SIZES[name]))


def test_rubiks_published_model_has_a_pole_in_the_frame(shared_data):
    """Why rubiks was hard: its lines want a stronger correction than any model invertible
    over the frame; the published model has L < 0 at the far corner (a pole inside the
    frame), the least-squares optimum stops with L = 0 there, and only the polish (of the
    models equally straight in source pixels, the straightest in undistorted ones) gets below
    the published figure in IPOL's measure."""
    name = "rubiks_lines.txt"
    size = ipol.SIZES[name]
    pub = ipol.published_model(name)
    assert not pub.is_invertible(far_radius(pub.center, size))
    lines = LineSet(read_lines(shared_data / "lines_ipol130" / name))
    res = fit_lines(lines, image_size=size, optimize_center=True, kind="division", zoom=False)
    k = res.model.coeffs / res.model.coeffs[0]
    r = far_radius(res.model.center, size)
    assert 0 < 1 + k[2] * r ** 2 + k[4] * r ** 4 < 1e-3        # on the edge of the set
    # the least-squares solution alone: best in source pixels, not in IPOL's measure
    plain = fit_lines(lines, image_size=size, optimize_center=True, kind="division",
                      zoom=False, polish=False)
    assert plain.rms_after > straightness(pub, lines) > res.rms_after
    assert plain.rms_source <= res.rms_source <= plain.rms_source * (1 + 5e-4)
    with pytest.raises(TypeError, match="polish: expected a bool"):
        fit_lines(lines, image_size=size, polish="yes")

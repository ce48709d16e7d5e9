"""The algebraic step: the polynomial form of E, resultants, critical points, the minimum."""
import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from gpudist.fit import LineSet
from gpudist.fit.moments import line_moments
from gpudist.fit import algebraic as al
from gpudist.fit.synthetic import synthetic_lines
from gpudist.models import RadialModel


def _outer(f, g):
    """(5, 5) coefficients of f(a) + g(b) for univariate quartics f, g."""
    p = np.zeros((5, 5))
    p[:len(f), 0] += f
    p[0, :len(g)] += g
    return p


def _substitute(p, m):
    """Coefficients of p(m00 x + m01 y, m10 x + m11 y) (a linear change of variables)."""
    out = np.zeros((5, 5))
    ax = np.zeros((2, 2)); ax[1, 0] = m[0, 0]; ax[0, 1] = m[0, 1]     # a = m00 x + m01 y
    bx = np.zeros((2, 2)); bx[1, 0] = m[1, 0]; bx[0, 1] = m[1, 1]

    def mul(u, v):
        r = np.zeros((u.shape[0] + v.shape[0] - 1, u.shape[1] + v.shape[1] - 1))
        for i, j in zip(*np.nonzero(u)):
            r[i:i + v.shape[0], j:j + v.shape[1]] += u[i, j] * v
        return r
    for i in range(5):
        for j in range(5 - i):
            if p[i, j] == 0:
                continue
            term = np.ones((1, 1)) * p[i, j]
            for _ in range(i):
                term = mul(term, ax)
            for _ in range(j):
                term = mul(term, bx)
            out[:term.shape[0], :term.shape[1]] += term[:5, :5]
    return out


def _quartic_with_critical(roots):
    """A quartic whose derivative is 4 prod (x - r): critical points exactly at ``roots``."""
    d = P.polyfromroots(roots) * 4
    return P.polyint(d)


def test_separable_critical_points_exact():
    fa = _quartic_with_critical([-1.5, 0.25, 2.0])
    fb = _quartic_with_critical([-0.7, 0.1, 1.3])
    cp = al.critical_points_2d(_outer(fa, fb))
    want = {(x, y) for x in (-1.5, 0.25, 2.0) for y in (-0.7, 0.1, 1.3)}
    assert len(cp) == 9
    for x, y in cp:
        assert min(abs(x - u) + abs(y - v) for u, v in want) < 1e-10


def test_rotated_critical_points_and_global_minimum():
    """A non-separable quartic (separable one in rotated, scaled variables)."""
    fa = _quartic_with_critical([-1.5, 0.25, 2.0])
    fb = _quartic_with_critical([-0.7, 0.1, 1.3])
    m = np.array([[0.8, 0.3], [-0.4, 0.9]])          # (u, v) = m (x, y)
    p = _substitute(_outer(fa, fb), m)
    cp = al.critical_points_2d(p)
    inv = np.linalg.inv(m)
    want = np.array([inv @ [u, v] for u in (-1.5, 0.25, 2.0) for v in (-0.7, 0.1, 1.3)])
    assert len(cp) == 9
    for w in want:
        assert np.min(np.abs(cp - w).sum(axis=1)) < 1e-9
    vals = al.polyval2(p, cp[:, 0], cp[:, 1])
    best = cp[np.argmin(vals)]
    xs = np.linspace(-4, 4, 801)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    grid = al.polyval2(p, gx, gy)
    assert vals.min() <= grid.min() + 1e-12
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    assert abs(best[0] - xs[i]) < 0.02 and abs(best[1] - xs[j]) < 0.02


def test_badly_scaled_variables():
    """Critical points at 1e-4 and 1e3: the variable scaling keeps the resultant usable."""
    fa = _quartic_with_critical([-2e-4, 1e-4, 3e-4])
    fb = _quartic_with_critical([-1e3, 5e2, 2e3])
    p = _outer(fa, fb)
    p[1, 1] = 1e-3 * abs(p[1, 0]) / 1e3             # a weak coupling term
    cp = al.critical_points_2d(p)
    assert len(cp) == 9
    pa, pb = al._grad_coeffs(p)
    for x, y in cp:
        assert abs(al.polyval2(pa, x, y)) < 1e-8 * np.abs(p).max() * 1e9
    assert np.any(np.isclose(cp[:, 0], 1e-4, rtol=1e-3)) and np.any(np.isclose(cp[:, 1], 2e3,
                                                                              rtol=1e-3))


def test_resultant_of_known_pair():
    # f = b - a, g = b + a - 2: common root at a = 1 -> Res_b is +-2 (a - 1)
    f = np.zeros((2, 2)); f[0, 1] = 1; f[1, 0] = -1
    g = np.zeros((2, 2)); g[0, 1] = 1; g[1, 0] = 1; g[0, 0] = -2
    r = np.trim_zeros(np.round(al.resultant_b(f, g), 12), "b")
    assert np.allclose(r / r[-1], [-1, 1])


def test_univariate_critical_points():
    c = _quartic_with_critical([-1.0, 0.5, 3.0])
    assert np.allclose(np.sort(al.critical_points_1d(c)), [-1.0, 0.5, 3.0], atol=1e-12)


def test_tensor_matches_device_energy():
    """E from the quartic tensor at theta equals the algebraic energy of that model (in
    normalised units, E_pix = A^4 E_norm)."""
    true = RadialModel((400.0, 300.0), [1, 0, 3e-7, 0, 1e-13])
    ls = LineSet(synthetic_lines(true, (800, 600), 8, 60, noise=0.5, seed=1))
    c, a = np.array([400.0, 300.0]), 250.0
    t = al.quartic_tensor(line_moments().basis_covariances(ls, c, a, (0, 2, 4)))
    for th in ([1, 0, 0], [1, 0.05, -0.01], [1, -0.2, 0.3]):
        m = RadialModel(c, [1, 0, th[1] / a ** 2, 0, th[2] / a ** 4])
        assert al.evaluate_tensor(t, th) * a ** 4 == pytest.approx(ls.energy(m, "algebraic"),
                                                                   rel=1e-9)
        p = al.restrict(t, th, 1, 2)
        assert al.polyval2(p, th[1], th[2]) == pytest.approx(al.evaluate_tensor(t, th),
                                                             rel=1e-12)


@pytest.mark.parametrize("params", [(2,), (2, 4), (2, 4, 6)])
def test_minimise_recovers_noise_free_model(params):
    c, a = np.array([400.0, 300.0]), 250.0
    k = {2: 0.04, 4: 0.01, 6: 0.002}
    coeffs = np.zeros(max(params) + 1); coeffs[0] = 1
    for e in params:
        coeffs[e] = k[e] / a ** e
    true = RadialModel(c, coeffs)
    ls = LineSet(synthetic_lines(true, (800, 600), 12, 80, seed=3))
    t = al.quartic_tensor(line_moments().basis_covariances(ls, c, a, (0,) + params))
    res = al.minimise(t)
    assert res.determined
    assert np.allclose(res.theta[1:], [k[e] for e in params], rtol=1e-6, atol=1e-9)
    assert res.energy < 1e-12 * al.evaluate_tensor(t, [1] + [0] * len(params))
    if len(params) > 2:
        assert res.sweeps >= 2


def test_minimise_flat_energy_is_undetermined():
    c = np.array([400.0, 300.0])
    t_ = np.linspace(-200, 200, 40)[:, None]
    radial = [c + t_ * [[0.6, 0.8]], c + t_ * [[1.0, 0.0]]]
    ls = LineSet(radial)
    cov = line_moments().basis_covariances(ls, c, 200.0, (0, 2, 4))
    t = al.quartic_tensor(cov)
    res = al.minimise(t, scale_ref=float(np.mean(np.abs(cov)) ** 2))
    assert not res.determined and "no distortion information" in res.message
    assert np.array_equal(res.theta, [1, 0, 0])


def test_minimise_reports_when_nothing_is_invertible():
    true = RadialModel((400.0, 300.0), [1, 0, 3e-7])
    ls = LineSet(synthetic_lines(true, (800, 600), 8, 60, seed=2))
    t = al.quartic_tensor(line_moments().basis_covariances(ls, (400.0, 300.0), 250.0, (0, 2)))
    res = al.minimise(t, accept=lambda theta: False)
    assert not res.determined and "invertible" in res.message


def _tensor(monomials, nb=3):
    """The symmetric quartic tensor of sum c t_a t_b t_c t_d over {(a, b, c, d): c}."""
    import itertools
    t = np.zeros((nb,) * 4)
    for idx, c in monomials.items():
        t[idx] += c
    return sum(np.transpose(t, perm) for perm in itertools.permutations(range(4))) / 24.0


def test_curvature_tells_flat_saddle_and_minimum():
    theta, free = np.array([1.0, 0.0, 0.0]), [1, 2]
    bowl = _tensor({(0, 0, 0, 0): 1.0, (0, 0, 1, 1): 1.0, (0, 0, 2, 2): 1.0})
    flat = _tensor({(0, 0, 0, 0): 1.0, (1, 1, 1, 1): 1.0, (2, 2, 2, 2): 1.0})
    saddle = _tensor({(0, 0, 0, 0): 1.0, (0, 0, 1, 1): -1.0, (0, 0, 2, 2): 1.0,
                      (1, 1, 1, 1): 1.0})
    assert al._curvature(bowl, theta, free) == "minimum"
    assert al._curvature(flat, theta, free) == "flat"
    assert al._curvature(saddle, theta, free) == "saddle"

"""kernels/moments.cl against its float64 twins in gpudist.reference (PoCL): per-line
covariances of corrected points and of the basis features, and the three energies."""
import numpy as np
import pytest

from gpudist import reference
from gpudist.fit import LineSet
from gpudist.fit.moments import POINTS_PER_ITEM, WG, LineMoments, line_moments
from gpudist.models import RadialModel

MODELS = [RadialModel((500.3, 400.7), [1.0]),
          RadialModel((500.3, 400.7), [1, 0, 1e-7, 0, 1e-13]),
          RadialModel((480.0, 390.0), [1, 2e-5, -1e-7, 3e-11]),
          RadialModel((510.0, 380.0), [1, 0, -2e-7, 0, -1e-13], kind="division")]


def _random_lines(rng, n_lines=12, most=5000):
    # sizes straddling the chunk size so that lines span several work-groups
    chunk = WG * POINTS_PER_ITEM
    sizes = list(rng.integers(3, most, n_lines)) + [3, chunk, chunk + 1, 2 * chunk - 1]
    out = []
    for n in sizes:
        p0, p1 = rng.uniform(0, 1000, 2), rng.uniform(0, 1000, 2)
        t = rng.uniform(0, 1, n)[:, None]
        out.append(p0 + t * (p1 - p0) + rng.normal(0, 2.0, (n, 2)))
    return out


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.kind}{m.coeffs.size}")
def test_covariances_match_reference(rng, model):
    ls = LineSet(_random_lines(rng))
    got = line_moments().covariances(ls, model)
    want = reference.line_covariances(ls.points, ls.offsets, model)
    scale = np.abs(want).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(got - want) <= 1e-12 * scale)


@pytest.mark.parametrize("kind", ["algebraic", "distance", "point"])
@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.kind}{m.coeffs.size}")
def test_energies_match_reference(rng, model, kind):
    ls = LineSet(_random_lines(rng))
    got = ls.energy(model, kind=kind)
    want = reference.line_energy(ls.points, ls.offsets, model, kind)
    assert got == pytest.approx(want, rel=1e-10)


@pytest.mark.parametrize("exponents", [(0, 2), (0, 2, 4), (0, 1, 2, 3), (0, 2, 4, 6)])
def test_basis_covariances_match_reference(rng, exponents):
    ls = LineSet(_random_lines(rng, 6, 3000))
    got = line_moments().basis_covariances(ls, (500.0, 400.0), 350.0, exponents)
    want = reference.basis_covariances(ls.points, ls.offsets, (500.0, 400.0), 350.0, exponents)
    assert got.shape == (len(ls), 2 * len(exponents), 2 * len(exponents))
    scale = np.abs(want).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(got - want) <= 1e-12 * scale)


def test_long_line_far_from_origin_keeps_precision(rng):
    """10^5 points at pixel coordinates ~3000, spread 0.01 px across the line: the shifted
    sums keep the small covariance entries; naive uncentred float64 sums lose them."""
    n = 100_000
    t = rng.uniform(0, 50, n)
    pts = np.column_stack([3000 + t, 3100 + 0.01 * rng.standard_normal(n)])
    ls = LineSet([pts])
    model = RadialModel((0.0, 0.0), [1.0])
    got = line_moments().covariances(ls, model)[0]
    ref = np.cov(pts.T, bias=True)
    assert abs(got[1, 1] - ref[1, 1]) <= 1e-10 * ref[1, 1]
    assert abs(got[0, 1] - ref[0, 1]) <= 1e-8 * np.sqrt(ref[0, 0] * ref[1, 1])
    naive = np.mean(pts[:, 1] ** 2) - np.mean(pts[:, 1]) ** 2
    assert abs(naive - ref[1, 1]) > 1e-7 * ref[1, 1]      # what the shift protects against


def test_buffers_reused_and_inputs_untouched(rng):
    lines = _random_lines(rng, 4, 500)
    copies = [a.copy() for a in lines]
    ls = LineSet(lines)
    e1 = ls.energy(MODELS[1], "point")
    buf = line_moments()._packed[ls].points
    e2 = ls.energy(MODELS[2], "point")
    assert line_moments()._packed[ls].points is buf and e1 != e2
    assert ls.energy(MODELS[1], "point") == e1
    for a, b in zip(lines, copies):
        assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="kind"):
        ls.energy(MODELS[0], kind="area")
    with pytest.raises(TypeError, match="RadialModel"):
        ls.energy("model")


def test_energy_definitions_on_known_lines():
    """Two lines with known spreads: energies by hand."""
    x = np.linspace(-10, 10, 5)
    a = np.column_stack([x, np.array([1, -1, 1, -1, 1]) * 0.5])      # y spread
    b = np.column_stack([np.zeros(3), [0, 3, 6]]) + [[0.2, 0], [-0.2, 0], [0.2, 0]]
    ls = LineSet([a, b])
    m = RadialModel((0, 0), [1.0])
    cov = [np.cov(a.T, bias=True), np.cov(b.T, bias=True)]
    lam = [np.linalg.eigvalsh(c)[0] for c in cov]
    det = [np.linalg.det(c) for c in cov]
    assert ls.energy(m, "algebraic") == pytest.approx(np.mean(det), rel=1e-12)
    assert ls.energy(m, "distance") == pytest.approx(np.mean(lam), rel=1e-12)
    assert ls.energy(m, "point") == pytest.approx((5 * lam[0] + 3 * lam[1]) / 8, rel=1e-12)


def test_basis_covariances_refuse_bad_centre_and_scale(rng):
    ls = LineSet(_random_lines(rng, 2, 100))
    with pytest.raises(ValueError, match="center: expected finite"):
        line_moments().basis_covariances(ls, (np.nan, 0.0), 1.0, (0, 2))
    with pytest.raises(ValueError, match="scale: expected a positive"):
        line_moments().basis_covariances(ls, (0.0, 0.0), np.inf, (0, 2))


def test_work_group_fits_local_memory(rng, monkeypatch):
    """Many coefficients: the reduction buffer (NLANE doubles per work-item) is kept within
    the device's local memory by a smaller work-group, with the same moments."""
    from gpudist.fit import moments as lineset
    assert lineset.work_group_size(27, 48 * 1024) == WG
    assert lineset.work_group_size(119, 48 * 1024) == 32          # 7 basis terms: 119 lanes
    assert lineset.work_group_size(27, 48 * 1024, max_work_group=16) == 16
    ls = LineSet(_random_lines(rng, 4, 3000))
    want = reference.basis_covariances(ls.points, ls.offsets, (500.0, 400.0), 350.0, (0, 2, 4))
    monkeypatch.setattr(lineset, "work_group_size", lambda *a: 8)
    got = line_moments().basis_covariances(ls, (500.0, 400.0), 350.0, (0, 2, 4))
    scale = np.abs(want).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(got - want) <= 1e-12 * scale)


def test_one_engine_per_thread_reused_across_line_sets_and_fits(rng):
    """LineSet is plain data; the moments engine (context, queue, kernels) is made once per
    thread and device, each LineSet uploaded once while it lives."""
    import threading
    from dataclasses import FrozenInstanceError

    from gpudist.fit import fit_lines
    ls = LineSet(_random_lines(rng, 3, 200))
    with pytest.raises(FrozenInstanceError):
        ls.points = None
    assert not ls.points.flags.writeable and not hasattr(ls, "queue")
    eng = line_moments()
    assert isinstance(eng, LineMoments) and line_moments() is eng
    queue = eng.queue
    true = RadialModel((500.0, 400.0), [1, 0, 1e-7])
    from gpudist.fit.synthetic import synthetic_lines
    lines = synthetic_lines(true, (1000, 800), 8, 40, noise=0.1, seed=4)
    for _ in range(2):
        fit_lines(lines, image_size=(1000, 800))
    assert line_moments() is eng and eng.queue is queue
    other = []
    worker = threading.Thread(target=lambda: other.append(line_moments()))
    worker.start()
    worker.join()
    assert other[0] is not eng and other[0].energy(ls, true) == eng.energy(ls, true)

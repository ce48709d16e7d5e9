"""Host maths of the line extraction: corrected orientations, peak suppression, line picking."""
import numpy as np
import pytest

from gpudist import RadialModel
from gpudist.lines import geometry as G


@pytest.mark.parametrize("model", [
    RadialModel((300.0, 200.0), [1.0, 0.0, 1e-6, 0.0, 3e-12]),
    RadialModel((310.0, 190.0), [1.0, 0.0, -1.5e-6], kind="division"),
])
def test_corrected_normals_follow_the_differential(model, rng):
    """The corrected normal is normal to the image of a short segment along the tangent."""
    pts = rng.uniform([0, 0], [640, 480], (200, 2))
    ang = rng.uniform(0, 2 * np.pi, 200)
    nrm = np.column_stack([np.cos(ang), np.sin(ang)])
    u, nc, ok = model.correct(pts, nrm)
    assert ok.all()
    np.testing.assert_allclose(u, model.undistort_points(pts), atol=1e-9)
    t = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    h = 1e-4
    seg = model.undistort_points(pts + h * t) - model.undistort_points(pts - h * t)
    seg /= np.linalg.norm(seg, axis=1)[:, None]
    assert np.max(np.abs(np.sum(seg * nc, axis=1))) < 1e-6
    np.testing.assert_allclose(np.linalg.norm(nc, axis=1), 1.0)


@pytest.mark.parametrize("with_normals", [True, False])
def test_correct_gives_the_magnification_it_used(with_normals, rng):
    """correct(..., magnification=True) appends F(r), the value magnification() gives, and
    leaves the other results as they are without it."""
    model = RadialModel((310.0, 190.0), [1.0, 0.0, -1.5e-6], kind="division")
    pts = rng.uniform([0, 0], [640, 480], (50, 2))
    args = (pts, np.tile([[1.0, 0.0]], (50, 1))) if with_normals else (pts,)
    *plain, f = model.correct(*args, magnification=True)
    np.testing.assert_array_equal(f, model.magnification(np.hypot(*(pts - model.center).T)))
    for a, b in zip(plain, model.correct(*args)):
        np.testing.assert_array_equal(a, b)


def test_centre_point_is_defined():
    m = RadialModel((10.0, 10.0), [1.0, 0.0, 1e-4])
    u, nc, ok = m.correct([[10.0, 10.0]], [[1.0, 0.0]])
    assert ok.all() and np.allclose(u, [[10, 10]]) and np.allclose(np.abs(nc), [[1, 0]])


def test_suppress_peaks():
    peaks = np.array([[10, 20, 50], [11, 21, 40], [30, 5, 45], [179, 33, 44], [0, 30, 43]])
    kept = G.suppress_peaks(peaks, 180, 64)
    assert kept[:, 2].tolist() == [50, 45, 44]      # (11, 21) near (10, 20); (0, 30) wraps
    assert G.suppress_peaks(peaks, 180, 64, limit=2).shape == (2, 3)



def _suppressed_by_distance(peaks, n_theta, n_rho, dj, db, limit):
    """suppress_peaks by its definition: each peak, strongest first, kept unless within (dj,
    db) bins of a kept one (theta wrapping with rho mirrored)."""
    order = sorted(range(len(peaks)), key=lambda m: (-peaks[m][2], peaks[m][0], peaks[m][1]))
    kept = []
    for m in order:
        j, b, _ = peaks[m]
        if any((abs(j - k[0]) <= dj and abs(b - k[1]) <= db)
               or (n_theta - abs(j - k[0]) <= dj and abs(n_rho - 1 - b - k[1]) <= db)
               for k in kept):
            continue
        kept.append(peaks[m])
        if len(kept) >= limit:
            break
    return np.array(kept, dtype=np.int64).reshape(-1, 3)


@pytest.mark.parametrize("n_theta, n_rho, radius_bins", [(180, 300, (3, 3)), (12, 40, (2, 4)),
                                                         (180, 64, (0, 1))])
def test_suppress_peaks_by_definition(n_theta, n_rho, radius_bins):
    rng = np.random.default_rng(n_theta + n_rho)
    cells = rng.choice(n_theta * n_rho, size=min(600, n_theta * n_rho // 2), replace=False)
    peaks = np.column_stack([cells // n_rho, cells % n_rho, rng.integers(10, 40, cells.size)])
    for limit in (None, 25):
        got = G.suppress_peaks(peaks, n_theta, n_rho, radius_bins, limit)
        want = _suppressed_by_distance(peaks.tolist(), n_theta, n_rho, *radius_bins,
                                       limit or len(peaks))
        np.testing.assert_array_equal(got, want)

def test_fit_line():
    t = np.linspace(0, 100, 50)
    p = np.column_stack([t, 0.5 * t + 3])
    n, rho, rms = G.fit_line(p)
    assert rms < 1e-9 and np.allclose(p @ n, rho)


def test_fit_line_weights_count_points(rng):
    """Weight 2 on a point is the point twice; unit weights are no weights."""
    p = rng.normal(size=(30, 2)) * [40.0, 3.0]
    w = np.ones(30)
    w[:10] = 2.0
    twice = G.fit_line(np.concatenate([p, p[:10]]))
    for a, b in zip(G.fit_line(p, w), twice):
        assert np.allclose(abs(np.asarray(a)), abs(np.asarray(b)))
    for a, b in zip(G.fit_line(p, np.ones(30)), G.fit_line(p)):
        assert np.allclose(a, b)


@pytest.mark.parametrize("n_distinct", [50, 2])
def test_parabola_is_the_least_squares_solution(rng, n_distinct):
    """The normal equations give lstsq's answer, the minimum-norm one when s takes too few
    values for a parabola."""
    s = np.linspace(-1, 1, n_distinct)[rng.integers(0, n_distinct, 60)]
    v = 0.3 - 0.2 * s + 0.7 * s * s + rng.normal(scale=0.01, size=60)
    expect = np.linalg.lstsq(np.stack([np.ones_like(s), s, s * s], 1), v, rcond=None)[0]
    assert np.allclose(G._parabola(s, v), expect, atol=1e-9)


def test_extract_and_merge_lines(rng):
    """Two lines with noise and clutter: each line's points come out, clutter stays out; a
    split of one line is merged back."""
    t = rng.uniform(-100, 100, 300)
    a = np.column_stack([t, 0.2 * t + 10 + rng.normal(0, 0.3, 300)])
    b = np.column_stack([0.1 * t - 30 + rng.normal(0, 0.3, 300), t])
    clutter = rng.uniform(-100, 100, (200, 2))
    pts = np.concatenate([a, b, clutter])
    na = np.array([-0.2, 1.0]) / np.hypot(0.2, 1.0)
    nb = np.array([1.0, -0.1]) / np.hypot(0.1, 1.0)
    cang = rng.uniform(0, np.pi, 200)
    normals = np.concatenate([np.tile(na, (300, 1)), np.tile(nb, (300, 1)),
                              np.column_stack([np.cos(cang), np.sin(cang)])])
    n_theta, n_rho, radius = 180, 300, 150.0

    def peak_of(n, rho):
        th = np.arctan2(n[1], n[0]) % np.pi
        if np.arctan2(n[1], n[0]) < 0:
            rho = -rho
        return int(th / np.pi * n_theta), int((rho + radius) * n_rho / (2 * radius)), 100

    peaks = np.array([peak_of(na, na @ [0, 10]), peak_of(nb, nb @ [-30, 0])])
    lines = G.extract_lines(pts, normals, np.ones(len(pts), bool), peaks, n_theta, radius,
                            n_rho, tol=1.5, min_points=50)
    assert len(lines) == 2
    got = [set(i.tolist()) for i, _ in lines]
    assert len(got[0] & set(range(300))) >= 295 and len(got[0] - set(range(300))) < 10
    assert len(got[1] & set(range(300, 600))) >= 295
    half = np.arange(300)
    split = [(half[a[:, 0] < 0], 60), (half[a[:, 0] >= 0], 40)]
    merged = G.merge_lines(pts, split, tol=1.5)
    assert len(merged) == 1 and merged[0][0].size == 300 and merged[0][1] == 100
    assert len(G.merge_lines(pts, [(half, 1), (np.arange(300, 600), 1)])) == 2


def test_grow_lines_follows_a_bent_line():
    """A parabola-shaped run of points (a straight line under a model not yet right) is
    gathered whole from a short straight seed; a parallel line 6 px away is not taken."""
    t = np.linspace(-300, 300, 601)
    bent = np.column_stack([t, 40 + 2e-4 * t ** 2])           # 18 px of bend at the ends
    other = np.column_stack([t, 46 + 2e-4 * t ** 2 + 0 * t])
    u = np.concatenate([bent, other])
    slope = 4e-4 * t
    nrm = np.column_stack([-slope, np.ones_like(t)]) / np.hypot(slope, 1)[:, None]
    nc = np.concatenate([nrm, nrm])
    seed = np.nonzero(np.abs(t) <= 40)[0]
    grown = G.grow_lines(u, nc, np.ones(len(u), bool), [(seed, 50)], 1.5, 3.0, min_points=30,
                         rounds=6)
    assert len(grown) == 1
    idx = grown[0][0]
    assert idx.max() < 601 and idx.size > 550


def test_parabola_solve_matches_lstsq_and_falls_back_when_singular(rng):
    """The plain-float LDL^T solve of the parabola's normal equations agrees with lstsq; with
    only two distinct positions (singular) it gives lstsq's minimum-norm solution."""
    s = rng.uniform(-1, 1, 80)
    v = 0.3 + 0.2 * s - 1.5 * s * s + rng.normal(0, 0.05, 80)
    design = np.column_stack([np.ones_like(s), s, s * s])
    np.testing.assert_allclose(G._parabola(s, v), np.linalg.lstsq(design, v, rcond=None)[0],
                               rtol=0, atol=1e-12)
    s2, v2 = np.array([0.5, 0.5, -1.0, -1.0]), np.array([1.0, 2.0, 3.0, 4.0])
    assert G._solve_spd3([[4.0, -1.0, 2.5], [-1.0, 2.5, -1.75], [2.5, -1.75, 2.125]],
                         [10.0, -5.5, 7.75]) is None
    gram = np.array([[4.0, -1.0, 2.5], [-1.0, 2.5, -1.75], [2.5, -1.75, 2.125]])
    np.testing.assert_allclose(G._parabola(s2, v2), np.linalg.lstsq(
        gram, [10.0, -5.5, 7.75], rcond=None)[0], atol=1e-12)


def test_grow_lines_with_a_tolerance_that_is_not_finite():
    """A point of infinite tolerance may still join and one of NaN tolerance never does; the
    others grow as usual (the distance pre-selection is off)."""
    t = np.linspace(-100, 100, 201)
    u = np.concatenate([np.column_stack([t, np.zeros_like(t)]), [[0.0, 50.0], [5.0, 0.0]]])
    nc = np.tile([0.0, 1.0], (203, 1))
    tol = np.full(203, 1.0)
    tol[-2], tol[-1] = np.inf, np.nan
    grown = G.grow_lines(u, nc, np.ones(203, bool), [(np.arange(60, 141), 5)], tol, 3.0,
                         min_points=30, rounds=4)
    assert len(grown) == 1
    np.testing.assert_array_equal(grown[0][0], np.arange(202))


def test_polarity_runs_and_span():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 200, 201)
    a = np.column_stack([t, np.full_like(t, 10.0)])
    nc = np.concatenate([np.tile([0.0, 1.0], (201, 1)), np.tile([0.0, -1.0], (201, 1))])
    both = np.arange(402)
    split = G.split_polarity(nc, [(both, 9)], min_points=30)
    assert sorted(len(i) for i, _ in split) == [201, 201]
    # scattered points (no run of 8 within 2 px) are no line; a real edge is
    scattered = np.column_stack([np.sort(rng.uniform(0, 600, 60)), np.full(60, 5.0)])
    scattered[:, 0] += np.arange(60) * 10.0
    lines = [(np.arange(60), 1)]
    assert G.with_runs(scattered, lines, 2.0, 8) == []
    assert len(G.with_runs(a, [(np.arange(201), 1)], 2.0, 8)) == 1
    assert G.spanning(a, [(np.arange(201), 1)], 150.0) and not G.spanning(
        a, [(np.arange(201), 1)], 250.0)


def test_smallest_axis_is_eighs_first_eigenpair():
    """The closed-form smaller eigenpair of a 2 x 2 covariance: the value and the signed
    vector np.linalg.eigh gives (fit_line's normal keeps its sign), axis-aligned ones too."""
    rng = np.random.default_rng(3)
    mats = [np.diag([1.0, 2.0]), np.diag([3.0, 2.0]), np.diag([2.0, 2.0])]
    for t in range(300):
        p = rng.normal(size=(20, 2)) * rng.uniform(0.01, 100, 2)
        rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        q = p @ rot - (p @ rot).mean(axis=0)
        mats.append(q.T @ q / len(q))
    for cov in mats:
        w, v = np.linalg.eigh(cov)
        n, lowest = G.smallest_axis(cov)
        assert np.max(np.abs(n - v[:, 0])) < 1e-12
        assert lowest == pytest.approx(w[0], rel=1e-12, abs=1e-12 * w[1])


def test_longest_run_counts_the_longest_of_the_runs():
    rng = np.random.default_rng(11)
    for _ in range(300):
        t = np.round(rng.uniform(0, 40, int(rng.integers(1, 60))), 1)
        gap = float(rng.choice([0.5, 2.0, 5.0]))
        assert G._longest_run(t, gap) == max(r.size for r in G._runs(t, gap))
    assert G._longest_run(np.array([0.0, 1.0, 2.0, 9.0, 10.0]), 2.0) == 3

"""The Hough kernels (kernels/hough.cl) against their float64 twins, and the strength search."""
import numpy as np
import pytest

from gpudist import reference as ref
from gpudist.lines.edges import EdgeDetector
from gpudist.framing import far_radius
from gpudist.lines.geometry import division_model
from gpudist.lines.hough import HoughEngine
from gpudist.lines.synth import render_scene


@pytest.fixture(scope="module")
def hough():
    return HoughEngine(n_theta=180, win=3)


@pytest.fixture(scope="module")
def division_scene():
    """Edges of a facade seen through a division model of normalised strength -0.3."""
    size = (320, 240)
    c = np.array([159.5, 119.5])
    s_true = -0.3
    model = division_model(c, s_true / far_radius(c, size) ** 2)
    img = render_scene(model, size, supersample=3, cells=(7, 5))
    edges = EdgeDetector(sigma=1.0)(img)
    return edges, c, s_true


def test_votes_match_reference(hough, division_scene):
    edges, c, _ = division_scene
    ks = np.array([-0.5, 0.0, 0.25]) / 200.0 ** 2
    radius = np.array([400.0, 200.0, 170.0])
    hough.load(edges.points, edges.normals)
    hough.vote(c, ks, radius, 800)
    dev = hough.accumulator().astype(np.int64)
    want = ref.hough_votes(edges.points, edges.normals, c, ks, radius, 180, 800, 3)
    assert dev.sum() == want.sum() == 7 * len(edges) * 3
    # float32 positions flip a vote into the next bin now and then: each flip costs 2
    assert np.abs(dev - want).sum() <= 2e-3 * want.sum()
    peaks = hough.peaks(5)
    np.testing.assert_array_equal(peaks, ref.hough_peaks(dev, 5))


def test_peaks_on_a_crafted_accumulator(hough):
    """Values are smoothed over three rho bins; plateaus give one maximum; theta wraps across
    0 / pi with rho mirrored."""
    rng = np.random.default_rng(3)
    acc = rng.integers(0, 2, (2, 180, 64)).astype(np.uint32)
    acc[0, 10, 19:23] = 50                        # smoothed: a plateau at b = 20 and 21
    acc[0, 0, 29:32] = 40                         # wraps onto theta bin 179, rho bin 33
    acc[0, 179, 32:35] = 45
    hough.load(np.zeros((1, 2)), np.ones((1, 2)) / np.sqrt(2))
    hough.vote((0.0, 0.0), [0.0, 0.0], [10.0, 10.0], 64)
    import pyopencl as cl
    cl.enqueue_copy(hough.queue, hough._acc, acc)
    peaks = hough.peaks(10)
    want = ref.hough_peaks(acc, 10)
    np.testing.assert_array_equal(peaks, want)
    strong = {tuple(p) for p in peaks[:, :3]}
    assert (0, 10, 20) in strong and (0, 10, 21) not in strong
    assert (0, 179, 33) in strong and (0, 0, 30) not in strong


def test_peaks_across_strip_borders(hough):
    """hough_peaks scans PEAK_STRIP cells per work-item: maxima and plateaus on the borders of
    the strips, and a last strip cut short (n_rho - 4 not a multiple), match the reference."""
    from gpudist.lines.hough import PEAK_STRIP
    rng = np.random.default_rng(5)
    n_rho = 2 * PEAK_STRIP + 23
    acc = rng.integers(0, 12, (3, 180, n_rho)).astype(np.uint32)
    edge = 2 + PEAK_STRIP                         # the first cell of the second strip
    acc[1, 7, edge - 2:edge + 2] = 60             # a plateau over the border
    acc[2, 90, edge - 1:edge + 2] = 70            # a maximum on it
    hough.load(np.zeros((1, 2)), np.ones((1, 2)) / np.sqrt(2))
    hough.vote((0.0, 0.0), [0.0, 0.0, 0.0], [10.0, 10.0, 10.0], n_rho)
    import pyopencl as cl
    cl.enqueue_copy(hough.queue, hough._acc, acc)
    peaks = hough.peaks(20)
    np.testing.assert_array_equal(peaks, ref.hough_peaks(acc, 20))
    strong = {tuple(p) for p in peaks[:, :3]}
    assert (2, 90, edge) in strong and (1, 7, edge - 1) in strong
    assert len(peaks) > 50


def test_search_finds_the_strength(hough, division_scene):
    edges, c, s_true = division_scene
    hough.load(edges.points, edges.normals)
    res = hough.search(c, edges.size)
    assert abs(res.best - s_true) <= 0.03
    assert res.scores.max() > 1.2 * res.scores[np.argmin(np.abs(res.strengths))]
    assert res.k == pytest.approx(res.best / far_radius(c, edges.size) ** 2)


def test_search_keeps_straight_lines_whole(hough):
    """Two straight vertical edges off the centre: any strength but 0 bends each into pieces;
    the score (squared votes) prefers them whole."""
    from gpudist.lines.synth import render_edge
    img = render_edge((320, 240), 0.0, 100.0) - render_edge((320, 240), 0.0, 200.0) + 100
    edges = EdgeDetector(sigma=1.0)(img)
    hough.load(edges.points, edges.normals)
    res = hough.search((159.5, 119.5), edges.size)
    assert abs(res.best) <= 0.05


def test_vertical_lines_vote_in_one_cell_across_the_wrap(hough):
    """A vertical line's normal sits at theta = 0 = pi: its votes either side of the wrap are
    the same line, (theta, rho) ~ (theta - pi, -rho), where the peaks' mirroring expects it."""
    y = np.linspace(-50, 50, 101)
    pts = np.column_stack([np.full_like(y, 30.0), y])
    nrm = np.tile([1.0, 0.0], (101, 1))
    hough.load(pts, nrm)
    hough.vote((0.0, 0.0), [0.0], [100.0], 200)
    acc = hough.accumulator()[0]
    # theta_0 = 0.5 deg: rho = 30 cos + y sin, within a bin or so of 30 (bin 130)
    assert acc[0, 128:133].sum() == 101
    # theta_179 = 179.5 deg: rho = -30 cos + y sin, near -30 (bin 70)
    assert acc[179, 68:73].sum() == 101
    assert len(hough.peaks(50)) == 1            # one line, one maximum


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_theta"):
        HoughEngine(n_theta=3)
    with pytest.raises(ValueError, match="win"):
        HoughEngine(n_theta=16, win=8)
    with pytest.raises(ValueError, match="rho_step"):
        HoughEngine(rho_step=0)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        HoughEngine().load(np.zeros((3, 3)), np.zeros((3, 3)))


def test_non_finite_input_is_refused(hough):
    """A NaN point or centre would give hough_vote a NaN angle, hence a theta bin outside the
    accumulator: refused on the host."""
    pts = np.array([[10.0, 20.0], [np.nan, 5.0]])
    nrm = np.array([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="finite"):
        hough.load(pts, nrm)
    with pytest.raises(ValueError, match="finite"):
        hough.load(pts[:1], np.array([[np.inf, 0.0]]))
    hough.load(pts[:1], nrm[:1])
    with pytest.raises(ValueError, match="center"):
        hough.vote((np.nan, 0.0), [0.0], [100.0], 64)
    with pytest.raises(ValueError, match="ks"):
        hough.vote((0.0, 0.0), [np.nan], [100.0], 64)
    with pytest.raises(ValueError, match="radius"):
        hough.vote((0.0, 0.0), [0.0], [0.0], 64)
    hough.vote((0.0, 0.0), [0.0], [100.0], 64)
    assert hough.accumulator().sum() == 2 * hough.win + 1


def test_search_refuses_strengths_and_steps_it_cannot_use(hough):
    """Strengths all beyond the pole (1 + s <= 0.05), empty, non-finite or not 1-D, and
    refinement steps that are missing or not positive: a ValueError naming them (they used to
    end in numpy's 'need at least one array to concatenate' or a ZeroDivisionError)."""
    from gpudist.lines import LineDetector
    hough.load(np.array([[10.0, 20.0], [30.0, 40.0]]), np.array([[1.0, 0.0], [0.0, 1.0]]))
    for bad in ([-2.0], [], [np.nan], [[0.1, 0.2]], "abc"):
        with pytest.raises(ValueError, match="strengths: expected"):
            hough.search((50.0, 50.0), (100, 100), strengths=bad)
        with pytest.raises(ValueError, match="strengths: expected"):
            LineDetector(strengths=bad)
    for bad in ((), (0.0,), (0.04, -0.01), None):
        with pytest.raises(ValueError, match="refine: expected"):
            hough.search((50.0, 50.0), (100, 100), refine=bad)
    with pytest.raises(ValueError, match="quantile: expected"):
        LineDetector(quantile="high")
    # strengths partly beyond the pole: those are left out, the rest searched
    res = hough.search((50.0, 50.0), (100, 100), strengths=[-2.0, -0.1, 0.0, 0.1],
                       refine=(0.1,))
    np.testing.assert_allclose(res.strengths, [-0.1, 0.0, 0.1])

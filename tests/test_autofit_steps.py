"""Steps of fit_image on their own: the over-relaxed next model of the alternation, the
lines dropped as not straight, the first start's strength, the pick between two starts."""

import numpy as np

from gpudist import RadialModel
from gpudist.autofit import (RELAX, SECOND_START_MIN, START_FACTORS, _dominates, _outliers,
                             _relaxed, _start_strength)
from gpudist.lines.hough import StrengthSearch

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


def _line(rng, a, b, noise=0.05, n=80):
    """``n`` points from ``a`` to ``b`` (pixels), ``noise`` px across the line."""
    t = np.linspace(0.0, 1.0, n)
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.hypot(*(b - a))
    return a + np.outer(t, b - a) + np.outer(rng.normal(0.0, noise, n), [-d[1], d[0]])


def test_a_line_five_times_rougher_than_the_others_is_dropped():
    """On sharp edges (0.05 px of noise) a line at 0.3 px RMS, a straight edge run into a
    curve, is an outlier (below OUTLIER_FLOOR_PX = 0.5 px it was kept); the others are not."""
    rng = np.random.default_rng(1)
    lines = [_line(rng, (20, 20 + 20 * i), (600, 30 + 20 * i)) for i in range(20)]
    lines.append(_line(rng, (20, 450), (600, 460), noise=0.3))
    assert list(_outliers(None, lines)) == [20]


class _Det:
    def __init__(self, n_points):
        self.n_points = n_points


def _run(model, lines, n_points):
    """A run of the alternation as _pick_run sees it: (fit, lines, scores, detections,
    rounds), with only what _dominates reads."""
    class Fit:
        pass
    fit = Fit()
    fit.model = model
    return fit, lines, None, [_Det(n_points)], [{"settled": True}]


def test_a_run_whose_own_lines_are_straighter_dominates():
    """Lines gathered under a wrong model are rougher: a run whose own lines are
    AMBIGUOUS_RATIO times straighter under its model dominates, whatever its point count;
    lines alike, neither does."""
    rng = np.random.default_rng(2)
    smooth = [_line(rng, (20, 20 + 20 * i), (600, 30 + 20 * i), noise=0.3) for i in range(10)]
    rough = [_line(rng, (20, 20 + 20 * i), (600, 30 + 20 * i), noise=0.6) for i in range(10)]
    ident = RadialModel((320.0, 240.0), [1.0], image_size=SIZE)
    assert _dominates(_run(ident, smooth, 800), _run(ident, rough, 900))
    assert not _dominates(_run(ident, rough, 1000), _run(ident, smooth, 900))
    assert not _dominates(_run(ident, smooth, 1000), _run(ident, smooth, 900))


def test_the_second_start_has_at_most_second_start_rounds(monkeypatch):
    """A strong lens gets two starts; the second, a check on the first, runs at most
    SECOND_START_ROUNDS rounds of extraction and fit."""
    import gpudist
    from gpudist import autofit
    from gpudist.lines.suite import suite
    case = next(c for c in suite("tests") if c.name.startswith("windows div s=-0.35"))
    calls = []
    real = autofit._alternate

    def spy(*args):
        state, n_found = real(*args)
        calls.append((args[8], None if state is None else len(state[4])))
        return state, n_found
    monkeypatch.setattr(autofit, "_alternate", spy)
    gpudist.fit_image(case.render(), kind=case.kind)
    assert len(calls) == 2 and calls[0][0] == 8
    assert calls[1][0] == autofit.SECOND_START_ROUNDS < 8 and calls[1][1] <= calls[1][0]


class _Extractor:
    """A detector whose extraction under a division model of strength k gives lines of
    ``sizes[round(k / k_hough, 2)]`` points (one frame)."""
    def __init__(self, k_hough, sizes):
        self.k_hough, self.sizes, self.calls = k_hough, sizes, 0

    def extract(self, edges, model):
        self.calls += 1
        f = round(float(model.coeffs[2] / self.k_hough), 2)
        return [np.arange(n) for n in self.sizes[f]], np.ones(len(self.sizes[f]), int)


def test_the_first_start_is_the_strength_whose_whole_lines_score_highest():
    """Of START_FACTORS times the Hough's strength, the one whose lines have the largest sum
    of squared point counts (one long line beats two of half its length), with its
    extraction; the Hough's own on a tie; a weak Hough best is kept and nothing extracted."""
    assert START_FACTORS[0] == 1.0
    search = StrengthSearch(strengths=np.array([-0.5]), scores=np.array([1.0]), best=-0.5,
                            r_max=400.0, center=np.array([320.0, 240.0]))
    # sums of squared sizes 20000, 14400, 24100, 8100
    sizes = {1.0: [100, 100], 1.25: [120], 0.8: [150, 40], 0.6: [90]}
    det = _Extractor(search.k, sizes)
    k, found = _start_strength(det, [None], search)
    assert k == 0.8 * search.k and det.calls == len(START_FACTORS)
    assert [i.size for i in found[0][0]] == [150, 40]
    sizes[0.8] = [140]                                           # 19600 against 20000
    assert _start_strength(det, [None], search)[0] == search.k
    sizes[0.6] = [100, 100]                                      # a tie: the Hough's
    assert _start_strength(det, [None], search)[0] == search.k
    weak = StrengthSearch(strengths=np.array([0.0]), scores=np.array([1.0]),
                          best=0.5 * SECOND_START_MIN, r_max=400.0, center=search.center)
    det.calls = 0
    assert _start_strength(det, [None], weak) == (weak.k, None) and det.calls == 0

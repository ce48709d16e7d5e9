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
    fit.corner_shift_std = 0.1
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


def test_a_second_start_beaten_after_its_first_rounds_stops_else_goes_on(monkeypatch):
    """_first_wins: the first run beats a second that bends its lines (a model that
    straightens the other's lines AMBIGUOUS_RATIO times better) or agrees with it; the
    second, when it is the better one, is not beaten. In fit_image the second start of a
    strong lens runs SECOND_START_ROUNDS rounds first, and more only when not beaten."""
    import gpudist
    from gpudist import autofit
    from gpudist.lines.suite import suite
    rng = np.random.default_rng(3)
    straight = [_line(rng, (20, 20 + 40 * i), (600, 30 + 40 * i), noise=0.2) for i in range(10)]
    ident = RadialModel((320.0, 240.0), [1.0], image_size=SIZE)
    bending = RadialModel((320.0, 240.0), [1.0, 0.0, 2e-6], image_size=SIZE)
    good, bad = _run(ident, straight, 900), _run(bending, straight, 900)
    assert autofit._first_wins(good, bad, SIZE)
    assert not autofit._first_wins(bad, good, SIZE)
    assert autofit._first_wins(good, _run(ident, straight, 800), SIZE)      # they agree
    bad[4][-1].update(settled=False, beaten=True)       # as fit_image marks it
    run, note = autofit._pick_run([good, bad], SIZE)
    assert run is good and "stopped after 1 rounds" in note["text"]
    assert "only one settled" not in note["text"] and not note["ambiguous"]

    case = next(c for c in suite("tests") if c.name.startswith("windows div s=-0.35"))
    calls = []
    real = autofit._alternate

    def spy(*args, **kw):
        state, n_found = real(*args, **kw)
        calls.append((args[8], "resume" in kw))
        return state, n_found
    monkeypatch.setattr(autofit, "_alternate", spy)
    gpudist.fit_image(case.render(), kind=case.kind)
    assert calls[:2] == [(8, False), (autofit.SECOND_START_ROUNDS, False)]
    assert calls[2:] in ([], [(8, True)])


def test_resumed_alternation_is_the_uninterrupted_one(shared_data):
    """_alternate stopped after two rounds and resumed ends where one call of the same
    rounds ends, bit for bit (the second start of rubiks, fitted as polynomial: it moves for
    many rounds)."""
    import cv2
    import pytest

    from gpudist import autofit
    from gpudist.lines import geometry
    from gpudist.lines.detect import LineDetector
    path = shared_data / "lines_ipol130" / "rubiks.png"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    det = LineDetector()
    edges = [det.edges(cv2.imread(str(path)))]
    search = det.search(edges)
    fitter = autofit._Fitter(edges[0].size, "polynomial", True, "linear", autofit.MIN_LINES)
    start = geometry.division_model(search.center, 0.5 * search.k)

    def alternate(rounds, resume=None):
        return autofit._alternate(det, edges, start, search, fitter, (2, 4), None, "grid",
                                  rounds, 5000, 100, autofit.MIN_LINES, {}, resume=resume)[0]
    whole = alternate(4)
    part = alternate(2)
    assert len(part[4]) == 2 and not part[4][-1]["settled"]
    resumed = alternate(4, resume=part)
    assert len(resumed[4]) == len(whole[4]) > 2
    assert np.array_equal(resumed[0].model.coeffs, whole[0].model.coeffs)
    assert np.array_equal(resumed[0].model.center, whole[0].model.center)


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

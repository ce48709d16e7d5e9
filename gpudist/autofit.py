"""fit_image: a radial model from a photo (or frames of one camera) alone, and a verdict on
whether the photo determines it.

The lines are found (:mod:`gpudist.lines`) and fitted (:func:`gpudist.fit.fit_lines`) in turn
until they agree: each round gathers every edge point on one straight scene line under the
current model (across gaps, along its bend while the model is still wrong), drops the lines
that are far less straight than the others (arches, foliage, text), and refits. The model order
is chosen on held-out lines, and the verdict asks whether the lines are enough, whether the
model straightens lines it did not see, and how well the correction at the corners is known.
"""
import functools
import time
from dataclasses import dataclass, field

import numpy as np

from ._checks import as_finite_vector, choice, positive
from .fit import LineSet, fit_lines
from .fit import measure
from .fit.fit import SHIFT_STD_MAX, SHIFT_STD_REL
from .fit.result import undetermined_result
from .framing import far_radius
from .lines import geometry
from .lines.detect import Detection, LineDetector, thin
from .models.radial import KINDS, RadialModel

#: default fewest lines a fit accepts
MIN_LINES = 4
#: fewest points per line handed to the fit
MIN_FIT_POINTS = 20
#: the alternation stops when the model moves the frame's edge by less than this (pixels) or
#: than the standard error of its corner shift
CONVERGED_PX = 0.25
#: ... (this many standard errors; 0, CONVERGED_PX alone, measured with join_lines: no run
#: settles within 8 rounds, IPOL's points 1.50 -> 1.51 px building, 2.80 -> 2.77 rubiks,
#: 6.78 -> 6.73 chicago (still undetermined), at 8 rounds' cost)
SETTLE_STD = 1.0
#: a line is dropped when its RMS straightness (source pixels) exceeds the median by more than
#: OUTLIER_MADS robust standard deviations (1.4826 MAD) and OUTLIER_FLOOR_PX (on a photo,
#: where the median is 0.4 to 0.8 px, twice the median below is the larger limit; on sharp
#: edges, median 0.06 px, a line holding a piece of a circle at 0.3 px is dropped: at 0.5 px
#: it moved the model 0.86 px)
OUTLIER_MADS = 3.0
OUTLIER_FLOOR_PX = 0.15
#: ... twice the median too, and at most this share of the lines at a time
OUTLIER_SHARE = 0.2
#: the model orders tried (powers of the free coefficients), simplest first
ORDERS = ((2,), (2, 4))
#: the order of the centre's grid search (the full order is refined from its best centre)
GRID_ORDER = (2,)
#: folds of lines for the held-out straightness; a higher order must gain ORDER_GAIN on it
FOLDS = 5
ORDER_GAIN = 0.03
#: a Hough strength |s| above this gets a second start at half of it, a check on the first:
#: after SECOND_START_ROUNDS rounds it stops when the first already beats it by the tests
#: below that do not ask which run settled (building's took 6 rounds, 40 % of the fit's
#: time, to lose; it is beaten after 3), else it goes on to max_rounds. One run's model is
#: preferred when it straightens the other's lines AMBIGUOUS_RATIO times better than the
#: other does its; when neither does and both bend the other's lines AMBIGUOUS_BEND times
#: more than their own, the photo does not choose between them
SECOND_START_MIN = 0.1
SECOND_START_ROUNDS = 3
#: the first start's strength: of these multiples of a strong Hough best (|s| above
#: SECOND_START_MIN), the one whose extracted lines (grown and joined) score highest, the
#: Hough's own score on whole lines (the sum of their squared point counts); the first wins
#: ties. The Hough sums the votes of its 20 strongest maxima, pieces of lines, and can
#: overshoot: on chicago (IPOL 2016/130) it gives s = -0.83 where IPOL's points ask -0.53,
#: and the alternation settles near where it starts (from IPOL's own model it stays there,
#: 4.70 px on IPOL's points); rescored, s = -0.50. On IPOL's points: chicago 6.79 -> 5.03 px
#: (division; still undetermined: the second start settles 126 px apart) and 16.9 -> 4.96
#: (polynomial), rubiks 2.82 -> 2.80 (division, s x 1.25) and 3.00 -> 2.82 (polynomial),
#: building unchanged; every rendered scene of bench_autofit keeps its verdict and targets
#: (9 of 22 start elsewhere, not always nearer their lens: on clean lines the alternation
#: settles from any of these), and so do the slow photo tests. (1, 0.8, 0.6) alone: the same
#: but rubiks 2.82 (division) and 3.00 (polynomial). Cost: three more extractions, about
#: 25 % of building's fit (interleaved, 1.77 -> 2.21 s while the machine ran slow)
START_FACTORS = (1.0, 1.25, 0.8, 0.6)
AMBIGUOUS_RATIO = 1.2
AMBIGUOUS_BEND = 2.0
#: over-relaxation of the alternation: each round's extraction model goes RELAX times the
#: step its predecessor's fit made (1: none, the default). Measured before the 0.15 px
#: outlier floor: 1.5 took rubiks (division) from 3.07 to 2.77 px on IPOL's points and the
#: circles distractor from 0.86 to 0.50 px, but settled a second start 12 px from the first
#: on rubiks fitted as polynomial (verdict: corner uncertain), so it is off
RELAX = 1.0
#: ... while the model moves more than RELAX_ABOVE times its standard error (or CONVERGED_PX)
RELAX_ABOVE = 3.0
#: once the chosen run has settled, its lines are lengthened at their ends within
#: EXTEND_TOL distorted pixels (the detector's ``tol`` is 2; :meth:`LineDetector.extend`)
#: and refitted: a line is gathered where the model makes it straight to ``tol``, so it
#: ends where the model is still wrong by more, and the fit never sees those ends
#: (building's roof line stopped 50 px short of where the edge goes on, 2-5 px off its
#: fitted line there). IPOL's points on building: 1.50 -> 1.42 px (3 px: 1.45, 6 px gathered
#: from scratch: 1.40 with the corner known to +- 4.3 px only); IPOL 2014/106's
#: building_1_1 and building_2_1 (one demo's photos, one size; building_2_1 is building)
#: move their corners 214.6 and 214.2 px, against 222.8 and 213.4 without this step.
#: Gathered from scratch within 4 px instead (new lines too, points beside a line), arcs
#: of the circles distractor moved the model 1.18 px. None: no such step
EXTEND_TOL = 4.0
#: the verdict: held-out straightness at most HELDOUT_GAIN of the uncorrected one
HELDOUT_GAIN = 0.8
#: ... lines reaching at least MIN_REACH of the centre-to-corner radius
MIN_REACH = 0.5
#: ... and at least min_lines lines passing farther than OFF_CENTER of it from the centre
OFF_CENTER = 0.05


@dataclass
class ImageFit:
    """The result of :func:`fit_image`.

    Attributes
    ----------
    model : RadialModel
        The fitted model (``fit.model``).
    fit : FitResult
        The final :func:`gpudist.fit.fit_lines` result; ``fit.determined`` and ``fit.message``
        carry the verdict, ``fit.heldout_before`` / ``fit.heldout_after`` the held-out
        straightness (source pixels, without and with the correction).
    lines : LineSet or None
        The lines of the final fit (all frames pooled), with ``.scores``; None when too few
        were found to fit.
    detections : list of Detection
        Per frame: the edge points and the line indices of the last extraction.
    rounds : list of dict
        Per round: lines, points, dropped lines, straightness (source pixels), how far the
        model moved the map (pixels).
    orders : dict
        Held-out straightness (source pixels) of each model order tried.
    search : list of StrengthSearch
    start : float or None
        Normalised strength s = k r_max^2 of the first start (the Hough's best, or the
        multiple of it that :data:`START_FACTORS` chose).
    timings : dict
        Milliseconds per stage.
    """
    model: RadialModel
    fit: object
    lines: object
    detections: list
    rounds: list = field(default_factory=list)
    orders: dict = field(default_factory=dict)
    search: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    start: float = None

    @property
    def determined(self):
        return bool(self.fit.determined)

    def all_lines(self):
        """Every point of every line found in the last extraction: a list of (N_i, 2)."""
        return [a for d in self.detections for a in d.point_arrays()]

    def report(self):
        n_edges = sum(len(d.edges) for d in self.detections)
        n_lines, n_points = (0, 0) if self.lines is None else (len(self.lines),
                                                               self.lines.n_points)
        head = [f"automatic lines: {n_lines} lines, {n_points} points from "
                f"{len(self.detections)} image(s), {n_edges} edge points"]
        for s in self.search:
            head.append(f"  Hough: best division strength s = k r_max^2 = {s.best:.4f} "
                        f"(k = {s.k:.6g} px^-2)"
                        + (", the start" if self.start is None or self.start == s.best else
                           f"; the start, rescored on whole lines: s = {self.start:.4f}"))
        for i, r in enumerate(self.rounds):
            head.append(f"  round {i}: {r['lines']} lines ({r['dropped']} dropped as not "
                        f"straight), {r['points']} points, RMS {r['rms']:.4f} source px, "
                        f"model moved {r['moved']:.2f} px"
                        + (f"; lines lengthened at their ends within {r['extended']:g} px"
                           if r.get("extended") else ""))
        for order, v in self.orders.items():
            head.append(f"  order k{', k'.join(map(str, order))}: held-out RMS {v:.4f} "
                        f"source px")
        f = self.fit
        if self.lines is not None:
            head.append(f"  held-out lines: RMS {f.heldout_before:.4f} px without correction "
                        f"-> {f.heldout_after:.4f} px (source pixels)")
        head.append("  timings: " + ", ".join(f"{k} {v:.0f} ms" for k, v in self.timings.items()))
        return "\n".join(head) + "\n" + f.report()


def _frames(image):
    if image is None or isinstance(image, (str, bytes)):
        got = "None" if image is None else f"a {type(image).__name__}"
        raise TypeError(f"image: expected an image array or a sequence of frames, got {got}")
    frames = [image] if isinstance(image, np.ndarray) else list(image)
    if not frames:
        raise ValueError("image: expected an image or a non-empty sequence of frames, got none")
    return frames


def _pooled(detections, fit_points, most):
    """The fit's points: each line thinned to an even spread of at most ``most`` points,
    about ``fit_points`` in all, at least MIN_FIT_POINTS per line."""
    n_lines = sum(len(d.lines) for d in detections)
    per_line = min(most, max(MIN_FIT_POINTS, fit_points // max(n_lines, 1)))
    arrays, scores = [], []
    for d in detections:
        for idx, v in zip(d.lines, d.scores):
            arrays.append(d.edges.points[thin(idx, d.edges.points, per_line)])
            scores.append(v)
    return arrays, np.asarray(scores)


def _outliers(model, arrays):
    """Indices of the lines far less straight than the others under ``model``."""
    # np.mean's sum and division without its overhead (lines are never empty)
    line_rms = np.array([np.sqrt(np.add.reduce(d * d) / d.size)
                         for d in measure.line_distances(model, arrays, source=True)])
    med = np.median(line_rms)
    mad = 1.4826 * np.median(np.abs(line_rms - med))
    limit = max(med + OUTLIER_MADS * mad, med + OUTLIER_FLOOR_PX, 2.0 * med)
    out = np.nonzero(~(line_rms <= limit))[0]
    # the worst OUTLIER_SHARE at most: more would be a change of model, not of lines
    worst = out[np.argsort(-line_rms[out])]
    return np.sort(worst[:int(OUTLIER_SHARE * line_rms.size)])


def model_distance(a, b, size):
    """How far apart two models put the partners (:func:`gpudist.fit.measure.partners`) of
    the points of the frame's edge, pixels of the photo; inf where either has none."""
    pts = measure.frame_boundary_points(size, 17)
    d = np.hypot(*(measure.partners(a, pts) - measure.partners(b, pts)).T)
    return float(np.max(d)) if np.all(np.isfinite(d)) else float("inf")


class _Fitter:
    """fit_lines with the options of one fit_image call, and the outlying lines dropped."""

    def __init__(self, size, kind, optimize_center, loss, min_lines):
        self.size, self.kind, self.free, self.loss = size, kind, optimize_center, loss
        self.min_lines = min_lines

    def __call__(self, arrays, center, params, search="local", zoom=False, free=None,
                 start=None):
        # unpolished: the rounds, folds and starts are compared with one another, and the
        # polish moves the model along what the lines leave loose
        return fit_lines(arrays, image_size=self.size, center=center,
                         optimize_center=self.free if free is None else free, kind=self.kind,
                         params=params, zoom=zoom, loss=self.loss, center_search=search,
                         polish=False, start=start)

    def robust(self, arrays, scores, center, params, search="local", start=None):
        """Fit, drop the outlying lines, refit (twice at most). Returns (fit, arrays, scores,
        number dropped). The grid search of the centre runs with k2 alone (GRID_ORDER: one
        algebraic unknown, several times cheaper), the full order refined from its centre.
        ``start``: a warm start (a model fitted to nearly these lines) for the first fit;
        the refits start from the fit before them."""
        if search == "grid" and self.free and tuple(params) != GRID_ORDER:
            center = self(arrays, center, GRID_ORDER, "grid").model.center
            search = "local"
        fit = self(arrays, center, params, search, start=start)
        dropped = 0
        for _ in range(2):
            out = _outliers(fit.model, arrays)
            if out.size == 0 or len(arrays) - out.size < self.min_lines:
                break
            keep = np.setdiff1d(np.arange(len(arrays)), out)
            arrays = [arrays[i] for i in keep]
            scores = scores[keep]
            dropped += out.size
            fit = self(arrays, fit.model.center, params, start=fit.model)
        return fit, arrays, scores, dropped


def _folds(n_lines, folds=FOLDS):
    """Line indices of each fold (every line held out once; seeded, so reproducible)."""
    order = np.random.default_rng(0).permutation(n_lines)
    return [np.sort(order[i::folds]) for i in range(min(folds, n_lines))]


def heldout(fitter, arrays, center, params, start=None):
    """Straightness (source pixels) of each fold's lines under the model fitted to the
    others, the centre held at ``center``: (RMS with the correction, RMS without).
    ``start``: a model fitted to all the lines, the folds' warm start (its centre replaced
    by ``center``)."""
    after, before = [], []
    if start is not None:
        start = RadialModel(center, start.coeffs, kind=start.kind)
    for test in _folds(len(arrays)):
        train = np.setdiff1d(np.arange(len(arrays)), test)
        if train.size < 2:
            continue
        fit = fitter([arrays[i] for i in train], center, params, free=False, start=start)
        lines = [arrays[i] for i in test]
        after += measure.line_distances(fit.model, lines, source=True)
        before += measure.line_distances(None, lines, source=True)
    return measure.rms(after), measure.rms(before)


def _verdict(fit, arrays, heldout_after, heldout_before, size, min_lines):
    """(determined, reason): whether the lines determine the model, in words."""
    c = fit.model.center
    r_max = far_radius(c, size)
    unit = measure.unit_model(fit.model)
    reach = max(float(np.max(np.hypot(*(a - c).T))) for a in arrays) / r_max
    off = 0
    for a in arrays:
        n, rho, _ = geometry.fit_line(unit.undistort_points(a))
        off += abs(rho - n @ c) > OFF_CENTER * r_max
    shift, std = fit.corner_shift, fit.corner_shift_std
    if len(arrays) < min_lines:
        return False, f"found {len(arrays)} straight lines, at least {min_lines} are needed"
    if off < min_lines:
        return False, (f"lines only through the centre ({off} of {len(arrays)} pass off it; "
                       f"at least {min_lines} are needed)")
    if reach < MIN_REACH:
        return False, (f"lines only near the centre (they reach {reach:.0%} of the "
                       f"centre-to-corner radius)")
    if not std < max(SHIFT_STD_MAX, SHIFT_STD_REL * shift):
        return False, f"corner correction uncertain: {shift:.1f} +- {std:.1f} px"
    # the lines end short of the corner: the corner figure extrapolates the model beyond them
    # by (1 - reach) of the radius, which its standard error (the lines' noise) cannot show
    corner = f"corner moves {shift:.1f} +- {std:.1f} px, lines reach {reach:.0%} of the way"
    if shift + 2.0 * std < SHIFT_STD_MAX:
        return True, f"no measurable distortion: {corner}"
    if not heldout_after <= HELDOUT_GAIN * heldout_before:
        return False, (f"no improvement on held-out lines ({heldout_before:.2f} px without "
                       f"correction, {heldout_after:.2f} px with it)")
    if not fit.determined:
        return False, fit.message
    return True, (f"{corner}; held-out lines {heldout_before:.2f} -> {heldout_after:.2f} px")


def fit_image(image, kind="polynomial", optimize_center=True, params=None, zoom=True,
              loss="linear", center=None, min_lines=MIN_LINES, max_rounds=8, fit_points=5000,
              fit_points_per_line=100, detector=None, **options):
    """Fit a radial model to one photo (or several frames of one camera) from the pixels
    alone, and say whether the photo determines it.

    >>> res = gpudist.fit_image(cv2.imread("building.png"))           # doctest: +SKIP
    >>> res.model, res.fit.determined, res.fit.message                # doctest: +SKIP

    The Hough strength search gives the start (a one-parameter division model); then, round
    after round, the lines straight under the current model are gathered and fitted, the
    lines far less straight than the others dropped, until the model moves the frame's edge
    by less than CONVERGED_PX or its own standard error (while it moves more than
    RELAX_ABOVE times that, each round's extraction model goes RELAX times the step of the
    previous fit: :func:`_relaxed`); the chosen run's lines are then lengthened at their
    ends within EXTEND_TOL and refitted (:func:`_extended`). The model order (``params``
    None: k2 alone, or k2 and k4) is chosen by the straightness of held-out lines
    (FOLDS-fold, by line), and the final fit is judged (:attr:`FitResult.determined`, with
    the reason in ``message``): enough lines off the centre and reaching out, held-out
    lines straighter than without correction by a clear margin, and the corner correction
    known to SHIFT_STD_MAX px (or SHIFT_STD_REL of it).

    Parameters
    ----------
    image : array or sequence of arrays
        One image, or frames of one camera (same size): their lines are pooled.
    kind : {"polynomial", "division"}
    optimize_center : bool
        Estimate the distortion centre too.
    params : sequence of int or None
        Powers of the free coefficients; None: chosen among ORDERS on held-out lines.
    zoom, loss
        Passed to :func:`gpudist.fit.fit_lines` (the zoom only scales the returned model).
    center : (x, y) or None
        Distortion centre (pixels): the start; None: the image centre.
    min_lines : int
        Fewest lines a determined model needs.
    max_rounds : int
        Most rounds of extraction and fit of each start (the second stops after
        SECOND_START_ROUNDS where the first already beats it: :func:`_first_wins`).
    fit_points, fit_points_per_line : int
        Points handed to each fit: about ``fit_points`` in all, at most
        ``fit_points_per_line`` (and at least MIN_FIT_POINTS) per line, evenly along it.
    detector : LineDetector or None; ``options`` build one otherwise.

    Returns
    -------
    ImageFit
    """
    kind = choice(kind, "kind", KINDS)
    min_lines = int(positive(min_lines, "min_lines", integer=True))
    max_rounds = int(positive(max_rounds, "max_rounds", integer=True))
    most = int(positive(fit_points_per_line, "fit_points_per_line", integer=True))
    fit_points = int(positive(fit_points, "fit_points", integer=True))
    frames = _frames(image)
    if center is not None:
        center = as_finite_vector(center, "center", length=2)
    det = detector if detector is not None else LineDetector(**options)
    timings = {}
    t0 = time.perf_counter()
    edge_sets = [det.edges(f) for f in frames]
    sizes = {e.size for e in edge_sets}
    if len(sizes) != 1:
        raise ValueError(f"image: expected frames of one size, got {sorted(sizes)}")
    size = sizes.pop()
    search = det.search(edge_sets, center)
    model = geometry.division_model(search.center, search.k)
    timings["search"] = (time.perf_counter() - t0) * 1e3
    t1 = time.perf_counter()
    k0, found = _start_strength(det, edge_sets, search)
    timings["start"] = (time.perf_counter() - t1) * 1e3
    fitter = _Fitter(size, kind, optimize_center, loss, min_lines)
    full = ORDERS[-1] if params is None else params
    runs = []
    for k in _starts(search, k0):
        start = geometry.division_model(search.center, k)
        # a second start begins at the centre the first found (a local search: no grid)
        first = center if not runs else runs[0][0].model.center
        alternate = functools.partial(_alternate, det, edge_sets, start, search, fitter, full,
                                      first, "local" if runs else "grid")
        rest = (fit_points, most, min_lines, timings)
        state, n_found = alternate(min(max_rounds, SECOND_START_ROUNDS) if runs else
                                   max_rounds, *rest, found=None if runs else found)
        if state is None:
            break
        if runs and not state[4][-1]["settled"]:
            if _first_wins(runs[0], state, size):
                state[4][-1]["beaten"] = True   # stopped: the check is done
            else:                               # not beaten: on to max_rounds in all
                state, n_found = alternate(max_rounds, *rest, resume=state)
        runs.append(state)
    if not runs:
        return _no_lines(edge_sets, model, search, size, kind, n_found, min_lines, timings, t0)
    (fit, arrays, scores, dets, rounds), starts_note = _pick_run(runs, size)
    if EXTEND_TOL is not None and EXTEND_TOL > det.tol:
        fit, arrays, scores, dets = _extended(det, edge_sets, search, fitter, full,
                                              (fit, arrays, scores, dets, rounds), fit_points,
                                              most, min_lines, timings)
    t1 = time.perf_counter()
    chosen, orders = _choose_order(fitter, arrays, fit.model.center, params, fit.model)
    h_after, h_before = orders[chosen]
    timings["held-out"] = (time.perf_counter() - t1) * 1e3
    t1 = time.perf_counter()
    final = fitter(arrays, fit.model.center, chosen, zoom=zoom, start=fit.model)
    timings["final fit"] = (time.perf_counter() - t1) * 1e3
    final.heldout_after, final.heldout_before = h_after, h_before
    # equivalent runs that put the corners apart: the corner is known no better than that
    final.corner_shift_std = max(final.corner_shift_std, 0.5 * starts_note["apart"])
    final.determined, final.message = _verdict(final, arrays, h_after, h_before, size,
                                               min_lines)
    final.starts = starts_note
    if starts_note["ambiguous"]:
        final.determined = False
        final.message = (f"the fit depends on its start: {starts_note['text']}")
    timings["total"] = (time.perf_counter() - t0) * 1e3
    return ImageFit(model=final.model, fit=final, lines=LineSet(arrays, scores=scores),
                    detections=dets, rounds=rounds,
                    orders={k: v[0] for k, v in orders.items()}, search=[search],
                    timings=timings,
                    start=search.best if k0 == search.k else k0 * search.r_max ** 2)


def _choose_order(fitter, arrays, center, params, start=None):
    """The model order (``params``, or the one of ORDERS with the straightest held-out
    lines; a higher order must gain ORDER_GAIN) and {order: (held-out RMS with it, without
    correction)} of those tried. ``start``: the folds' warm start (:func:`heldout`)."""
    if params is not None:
        return tuple(params), {tuple(params): heldout(fitter, arrays, center, params, start)}
    orders = {order: heldout(fitter, arrays, center, order, start) for order in ORDERS}
    chosen = ORDERS[0]
    for order in ORDERS[1:]:
        if orders[order][0] < (1.0 - ORDER_GAIN) * orders[chosen][0]:
            chosen = order
    return chosen, orders


def _start_strength(det, edge_sets, search):
    """(k, lines): the division strength of the first start (:data:`START_FACTORS`: the
    Hough's best k, or the multiple of it whose extracted lines score highest) and the
    extraction under it (per frame: (index arrays, scores); None for the Hough's own when
    not rescored)."""
    if abs(search.best) < SECOND_START_MIN:
        return search.k, None
    best = None
    for f in START_FACTORS:
        model = geometry.division_model(search.center, f * search.k)
        found = [det.extract(e, model) for e in edge_sets]
        # the Hough's score on whole lines: squared point counts, long lines count most
        score = sum(int(i.size) ** 2 for lines, _ in found for i in lines)
        if best is None or score > best[0]:
            best = (score, f * search.k, found)
    return best[1], best[2]


def _starts(search, k=None):
    """Division strengths to start the alternation from: ``k`` (default the Hough's best)
    and, for a strong Hough best, half of ``k`` (a fit settles near where it starts when
    the lines it gathers there are fragments; two starts show when that happened)."""
    k = search.k if k is None else k
    if abs(search.best) < SECOND_START_MIN:
        return [k]
    return [k, 0.5 * k]


def _pick_run(runs, size):
    """The run whose model straightens the other run's lines best (a model found on
    fragments of lines bends the whole lines another run gathered; the right one straightens
    both), and a note: {"ambiguous": bool, "apart": px, "text": str}. A run that was still
    moving when it stopped loses to one that settled; a second start that fit_image stopped
    as beaten after its first rounds (``"beaten"`` in its last round: :func:`_first_wins`)
    loses by the tests of :func:`_decisive`. Ambiguous: neither model straightens
    the other's lines (both bend them AMBIGUOUS_BEND times more than their own). Runs that
    straighten each other's lines alike are equivalent: ``apart`` (how far apart they put
    the frame's edge) is then a lower bound on the corner correction's uncertainty."""
    if len(runs) == 1:
        return runs[0], {"ambiguous": False, "apart": 0.0, "text": "one start"}
    a, b = runs
    cross = _cross(a, b, size)
    if b[4][-1].get("beaten"):              # stopped after its first rounds (_first_wins)
        run, note = _decisive(cross, a, b)
        note["text"] += (f"; the second start, still moving, stopped after "
                         f"{len(b[4])} rounds")
        return run, note
    if not cross["agree"]:
        settled = [r for r in runs if r[4][-1]["settled"]]
        if len(settled) == 1:               # the other was still moving when it stopped
            return settled[0], {"ambiguous": False, "apart": 0.0,
                                "text": cross["text"] + "; only one settled"}
    decided = _decisive(cross, a, b)
    if decided is not None:
        return decided
    on_a, on_b, own = cross["on_a"], cross["on_b"], cross["own"]
    ambiguous = min(on_a, on_b) > AMBIGUOUS_BEND * own
    return cross["best"], {"ambiguous": ambiguous, "apart": cross["apart"],
                           "text": cross["text"]}


def _cross(a, b, size):
    """What :func:`_pick_run` compares of runs ``a`` and ``b``: {"apart", "agree", and unless
    they agree "on_a" (b's model on a's lines), "on_b", "own" (the rougher run's own lines
    under its model), "best" (the run whose model straightens the other's lines better),
    "text"}."""
    apart = model_distance(a[0].model, b[0].model, size)
    spread = max(CONVERGED_PX, a[0].corner_shift_std + b[0].corner_shift_std)
    cross = {"apart": apart, "agree": apart <= 2.0 * spread}
    if cross["agree"]:
        return cross
    on_b = measure.straightness(a[0].model, b[1])       # a's model on b's lines
    on_a = measure.straightness(b[0].model, a[1])
    own = max(measure.straightness(a[0].model, a[1]), measure.straightness(b[0].model, b[1]))
    text = (f"two starts {apart:.1f} px apart at the frame's edge; each run's lines under "
            f"the other's model: {on_a:.2f} and {on_b:.2f} px, under their own {own:.2f} px")
    cross.update(on_a=on_a, on_b=on_b, own=own, best=a if on_b <= on_a else b, text=text)
    return cross


def _decisive(cross, a, b):
    """(run, note) that the lines choose of ``a`` and ``b`` (:func:`_cross`) without asking
    which settled: ``a`` when the two agree; the better when it straightens the other's
    lines AMBIGUOUS_RATIO times better, or when it dominates (:func:`_dominates`); else
    None."""
    if cross["agree"]:
        return a, {"ambiguous": False, "apart": 0.0,
                   "text": f"two starts agree to {cross['apart']:.1f} px"}
    best, text = cross["best"], cross["text"]
    if max(cross["on_a"], cross["on_b"]) >= AMBIGUOUS_RATIO * min(cross["on_a"], cross["on_b"]):
        return best, {"ambiguous": False, "apart": 0.0, "text": text}
    if _dominates(best, b if best is a else a):
        return best, {"ambiguous": False, "apart": 0.0,
                      "text": text + "; the one that straightens the other's lines better "
                                     f"makes its own {AMBIGUOUS_RATIO:g} times straighter"}
    return None


def _first_wins(first, second, size):
    """Whether ``first`` (a settled or finished run) beats ``second`` (a second start stopped
    after SECOND_START_ROUNDS, still moving) by :func:`_decisive`'s tests: the check is then
    done; otherwise the second goes on (its being on the move is no evidence against it
    until it has had the rounds the first had)."""
    decided = _decisive(_cross(first, second, size), first, second)
    return decided is not None and decided[0] is first


def _dominates(run, other):
    """Whether ``run``'s model is the better one on its own ground too: its own lines are
    AMBIGUOUS_RATIO times straighter under it than ``other``'s under theirs (lines gathered
    under a wrong model hold pieces of several scene lines, or bent ones: they are rougher).
    Its edge points on lines are not asked: with the pieces of a line joined, a wrong model
    can gather as many (building_1_1 of IPOL 2014/106: 9,894 against 9,702, own lines 0.76
    against 0.55 px, the other run the right one)."""
    own = [measure.straightness(r[0].model, r[1]) for r in (run, other)]
    return own[1] >= AMBIGUOUS_RATIO * own[0]


def _alternate(det, edge_sets, model, search, fitter, params, center, first_search,
               max_rounds, fit_points, most, min_lines, timings, found=None, resume=None):
    """Extraction and fit in turn from ``model`` until the model settles (the first fit's
    centre search: ``first_search``, from ``center``), at most ``max_rounds`` rounds. Returns
    ((fit, arrays, scores, detections, rounds) of the last round, or None when even the
    first extraction gives fewer than ``min_lines`` lines; the number of lines it gave).
    ``found``: the first extraction, per frame, when already made under ``model``.
    ``resume``: such a state of an earlier call, which its rounds continue (as one call
    would have, RELAX being 1; its rounds list is extended)."""
    t_ext = t_fit = 0.0
    n_found = 0
    rounds, state = [], None
    if resume is not None:
        state, rounds, model = resume, resume[4], resume[0].model
        n_found = len(resume[1])
    size = edge_sets[0].size
    for rnd in range(len(rounds), max_rounds):
        t1 = time.perf_counter()
        ext = found if rnd == 0 and found is not None else [det.extract(e, model)
                                                              for e in edge_sets]
        dets = [Detection(e, model, *x, search=search) for e, x in zip(edge_sets, ext)]
        arrays, scores = _pooled(dets, fit_points, most)
        t_ext += time.perf_counter() - t1
        n_found = n_found or len(arrays)
        if len(arrays) < min_lines:
            break
        t1 = time.perf_counter()
        # from the second round on, the fit starts from the model the lines were gathered
        # under (warm: the lines barely change between rounds)
        start = center if rnd == 0 else model.center
        fit, arrays, scores, dropped = fitter.robust(arrays, scores, start, params,
                                                     first_search if rnd == 0 else "local",
                                                     start=None if rnd == 0 else model)
        t_fit += time.perf_counter() - t1
        if not np.all(np.isfinite(fit.model.coeffs)):
            break
        moved = model_distance(model, fit.model, size)
        # settled: the model moves less than the lines know it (or CONVERGED_PX)
        settled = moved < max(CONVERGED_PX, SETTLE_STD * fit.corner_shift_std)
        rounds.append({"lines": len(arrays), "dropped": dropped,
                       "points": sum(d.n_points for d in dets),
                       "rms": fit.rms_source if fit.rms_source is not None else np.nan,
                       "moved": moved, "settled": settled})
        state = (fit, arrays, scores, dets, rounds)
        if settled:
            break
        # over-relaxed while the model still drifts; near the fixed point the moves are the
        # noise of the line sets, which relaxation would amplify
        drifting = (RELAX != 1.0 and rnd
                    and moved > RELAX_ABOVE * max(CONVERGED_PX, fit.corner_shift_std))
        model = _relaxed(model, fit.model, size) if drifting else fit.model
    timings["extract"] = timings.get("extract", 0.0) + t_ext * 1e3
    timings["fit"] = timings.get("fit", 0.0) + t_fit * 1e3
    return state, n_found


def _extended(det, edge_sets, search, fitter, params, run, fit_points, most, min_lines,
              timings):
    """(fit, arrays, scores, detections) of ``run`` (the chosen run of :func:`_alternate`)
    after one more round: the lines of its last extraction grown within EXTEND_TOL under
    its model (:meth:`LineDetector.extend`) and refitted; the run's own when that leaves
    fewer than ``min_lines`` lines or no finite model. The round is appended to its rounds."""
    fit, arrays, scores, dets, rounds = run
    model = fit.model
    t1 = time.perf_counter()
    grown = [Detection(e, model, *det.extend(e, model, d.lines, d.scores, EXTEND_TOL),
                       search=search) for e, d in zip(edge_sets, dets)]
    g_arrays, g_scores = _pooled(grown, fit_points, most)
    timings["extract"] = timings.get("extract", 0.0) + (time.perf_counter() - t1) * 1e3
    if len(g_arrays) < min_lines:
        return fit, arrays, scores, dets
    t1 = time.perf_counter()
    g_fit, g_arrays, g_scores, dropped = fitter.robust(g_arrays, g_scores, model.center,
                                                       params, start=model)
    timings["fit"] = timings.get("fit", 0.0) + (time.perf_counter() - t1) * 1e3
    if not np.all(np.isfinite(g_fit.model.coeffs)):
        return fit, arrays, scores, dets
    moved = model_distance(model, g_fit.model, edge_sets[0].size)
    rounds.append({"lines": len(g_arrays), "dropped": dropped,
                   "points": sum(d.n_points for d in grown),
                   "rms": g_fit.rms_source if g_fit.rms_source is not None else np.nan,
                   "moved": moved, "extended": EXTEND_TOL,
                   "settled": moved < max(CONVERGED_PX, SETTLE_STD * g_fit.corner_shift_std)})
    return g_fit, g_arrays, g_scores, grown


def _relaxed(model, fitted, size, omega=None):
    """The next round's extraction model: ``omega`` (RELAX) times the step from ``model``
    (this round's) to ``fitted`` (its fit), coefficients and centre (over-relaxation of the
    fixed-point iteration; a fit to the lines gathered under a model moves only part of the
    way from it, since the lines are gathered near it). ``fitted`` itself when the step is
    not of one kind or leaves the invertible models."""
    omega = RELAX if omega is None else omega
    if model.kind != fitted.kind:
        return fitted
    n = max(model.coeffs.size, fitted.coeffs.size)
    a, b = (np.pad(m.coeffs, (0, n - m.coeffs.size)) for m in (model, fitted))
    try:
        out = RadialModel(model.center + omega * (fitted.center - model.center),
                          a + omega * (b - a), kind=fitted.kind, image_size=size)
        if out.is_invertible(far_radius(out.center, size)):
            return out
    except ValueError:
        pass
    return fitted


def _no_lines(edge_sets, model, search, size, kind, n_found, min_lines, timings, t0):
    """The ImageFit of a photo with too few straight lines: the identity, undetermined."""
    dets = [Detection(e, model, [], np.zeros(0, dtype=np.int64), search=search)
            for e in edge_sets]
    fit = undetermined_result(size, kind, f"found {n_found} straight "
                                          f"line{'s' if n_found != 1 else ''}, at least "
                                          f"{min_lines} are needed")
    timings["total"] = (time.perf_counter() - t0) * 1e3
    return ImageFit(model=fit.model, fit=fit, lines=None, detections=dets, search=[search],
                    timings=timings)


def detect_lines(image, model=None, detector=None, **options):
    """Straight lines of a photo, from its pixels alone.

    >>> lines = gpudist.detect_lines(cv2.imread("building.png"))     # doctest: +SKIP
    >>> len(lines), lines.scores[:3]                                  # doctest: +SKIP

    Parameters
    ----------
    image : (h, w) or (h, w, C) uint8, uint16 or float32
    model : RadialModel or None
        Extract the lines straight under this model; None: the Hough strength search chooses
        a one-parameter division model.
    detector : LineDetector or None
        Reuse its engines; otherwise one is built from ``options`` (see :class:`LineDetector`).

    Returns
    -------
    LineSet
        Distorted edge points of each line, strongest first, with ``.scores`` (Hough votes per
        line) and ``.detection`` (the :class:`Detection`).
    """
    det = detector if detector is not None else LineDetector(**options)
    found = det.detect(image, model)
    if not found.lines:
        raise ValueError("found no straight lines in the image; expected edges on at least one "
                         "straight scene line (try a lower sigma, thresholds or min_points)")
    return LineSet(found.point_arrays(), scores=np.asarray(found.scores), detection=found)

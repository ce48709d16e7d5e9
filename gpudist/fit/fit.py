"""fit_lines: the radial model from points on straight lines -- normalisation, the algebraic
step, the centre search, least-squares refinement and its polish, the zoom factor -- and its
result.
"""
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from .._checks import as_finite_vector, as_size, choice, points_in_frame
from ..framing import far_radius
from ..models.radial import KINDS, RadialModel
from . import algebraic
from .lineset import LineSet
from .measure import corner_shift, corner_shift_gradient, unit_model
from .moments import line_moments
from .refine import LOSSES, distances_px, refine, refine_polished, robust_cost, rowdot
from .result import FitResult

#: the coarse centre search: a GRID x GRID pattern of algebraic solves, spacing min(w, h) / 16
CENTER_GRID = 5
#: how many of the best grid centres are refined
CENTER_REFINED = 2
#: ways of searching a free centre: the coarse grid of algebraic solves first, or the
#: continuous refinement from the start alone
CENTER_SEARCHES = ("grid", "local")
#: a free centre is confined to the image centre +- CENTER_BOUND (w, h): lenses are centred to
#: a few per cent, and where the lines barely constrain the centre (weak distortion) the
#: objective is flat enough for it to wander thousands of pixels off for a tiny gain
CENTER_BOUND = 0.2
#: a refined centre whose standard error exceeds this fraction of the smaller image side is
#: reported as weakly determined
CENTER_STD_WEAK = 0.05
#: the zoom factor is measured over a ZOOM_SAMPLES x ZOOM_SAMPLES grid of image points
ZOOM_SAMPLES = 32
#: a model whose corner shift has a standard error above SHIFT_STD_MAX pixels and above
#: SHIFT_STD_REL of the shift is not determined (a strong lens moves its corners by hundreds
#: of pixels, beyond the farthest line: 2 % of that is the least its lines can tell)
SHIFT_STD_MAX = 1.0
SHIFT_STD_REL = 0.02
#: relative tolerances of the refinement (scipy's xtol, ftol, gtol): cold, and from a warm
#: start (fit_lines' ``start``: a model already within the noise of the optimum, for which
#: 1e-10 moves the centre by < 1e-3 px against 1e-13 and saves a quarter of the evaluations)
REFINE_TOL = 1e-13
WARM_TOL = 1e-10


def _params(params):
    try:
        vals = tuple(params)
    except TypeError:
        vals = (params,)
    if not vals or not all(isinstance(v, numbers.Integral) and not isinstance(v, bool)
                           and v >= 1 for v in vals):
        raise ValueError(f"params: expected the powers j >= 1 of the free coefficients k_j "
                         f"(e.g. (2, 4)), got {params!r}")
    if len(set(vals)) != len(vals):
        raise ValueError(f"params: expected distinct powers, got {params!r}")
    return tuple(sorted(int(v) for v in vals))


def _pixel_coeffs(exponents, k_norm, scale):
    """k_j = k'_j / A^j (seed section 5): the coefficient vector k_0 .. k_max, k_0 = 1."""
    coeffs = np.zeros(max(exponents) + 1)
    coeffs[0] = 1.0
    for e, k in zip(exponents, k_norm):
        coeffs[e] = k / scale ** e
    return coeffs


def zoom_grid(image_size, samples=ZOOM_SAMPLES):
    """(samples^2, 2) pixel points evenly covering the image: where s_min is measured."""
    w, h = image_size
    xs, ys = np.meshgrid(np.linspace(-0.5, w - 0.5, samples), np.linspace(-0.5, h - 0.5, samples))
    return np.column_stack([xs.ravel(), ys.ravel()])


def zoom_factor(model, image_size, samples=ZOOM_SAMPLES):
    """s_min: the zoom s minimising sum |s g(r) - r|^2 over a grid of image points, g the
    undistorted radius (seed section 5.1): the zoomed undistorted image keeps about the
    source's resolution. Returns s (1.0 when undefined)."""
    grid = zoom_grid(image_size, samples)
    r = np.hypot(grid[:, 0] - model.center[0], grid[:, 1] - model.center[1])
    g = model.undistorted_radius(r)
    ok = np.isfinite(g)
    den = float(np.sum(g[ok] ** 2))
    s = float(np.sum(r[ok] * g[ok])) / den if den > 0 else 1.0
    return s if np.isfinite(s) and s > 0 else 1.0


def zoomed(model, s):
    """The model whose undistorted points are s times farther from the centre."""
    k = np.asarray(model.coeffs) * s if model.kind == "polynomial" else np.asarray(
        model.coeffs) / s
    return RadialModel(model.center, k, kind=model.kind, image_size=model.image_size)


def division_from_polynomial(model, r_max, exponents, samples=256):
    """Division coefficients (normalised by nothing: pixels) whose 1 / L_div approximates the
    polynomial L over [0, r_max] (least squares on L_div = 1 / L_poly, k_0 = 1): the start of
    the division fit."""
    r = np.linspace(0.0, r_max, samples)
    target = 1.0 / model.factor(r) - 1.0
    basis = np.stack([r ** e for e in exponents], axis=1)
    colscale = np.maximum(np.max(np.abs(basis), axis=0), 1e-300)
    k, *_ = np.linalg.lstsq(basis / colscale, target, rcond=None)
    return k / colscale


@dataclass
class Candidate:
    """A model fit_lines tried: the algebraic step at one centre and, once refined, the
    least-squares refinement started from it."""
    score: float                # the objective per point, pixels^2; inf: refused
    model: RadialModel          # the refined model, else the algebraic one (pixels, unzoomed)
    algebraic: RadialModel      # the algebraic step's solution at this centre
    solve: object               # its algebraic.AlgebraicResult
    scale: float                # A, pixels per normalised unit (seed section 5)
    refined: dict = None        # refine()'s output; None before refinement
    free: bool = False          # the refinement moved the centre
    warm: bool = False          # a warm start (fit_lines' ``start``), not an algebraic step

    @property
    def usable(self):
        return bool(np.isfinite(self.score))

    @property
    def at_bound(self):
        """The refined centre ended on a face of the centre box."""
        return bool(self.refined is not None and self.refined["at_bound"])


@dataclass
class _Problem:
    """One fit_lines call: its checked arguments, the engine, and what the steps note."""
    ls: LineSet
    engine: object              # moments.LineMoments
    size: tuple
    kind: str
    loss: str
    exponents: tuple
    optimize_center: bool
    center_search: str
    c0: np.ndarray              # the start (moved into the box)
    box: tuple = None           # the centre box (lo, hi), pixels, or None
    notes: list = field(default_factory=list)
    polish: bool = True
    start: RadialModel = None   # the warm start (fit_lines' ``start``), or None
    centres_tried: int = 0
    nfev: int = 0


def _algebraic_at(prob, center):
    """The algebraic step at a fixed centre: a Candidate (its model pixels, unzoomed)."""
    ls, exponents, size = prob.ls, prob.exponents, prob.size
    center = np.asarray(center, dtype=np.float64)
    d = ls.points - center
    scale = float(np.sqrt(np.mean(rowdot(d, d))))              # RMS radius A (seed sec. 5)
    if not scale > 0:
        scale = 1.0
    r_max = far_radius(center, size)
    cov = prob.engine.basis_covariances(ls, center, scale, (0,) + exponents)
    t_tensor = algebraic.quartic_tensor(cov)
    nb = len(exponents) + 1
    fro = lambda m: np.sqrt(np.sum(m * m, axis=(1, 2)))             # noqa: E731
    scale_ref = float(np.mean(fro(cov[:, :nb, :nb]) * fro(cov[:, nb:, nb:])
                              + fro(cov[:, :nb, nb:]) ** 2))

    def accept(theta):
        coeffs = _pixel_coeffs(exponents, theta[1:], scale)
        try:
            return RadialModel(center, coeffs).is_invertible(r_max)
        except ValueError:
            return False

    res = algebraic.minimise(t_tensor, accept=accept, scale_ref=scale_ref)
    model = RadialModel(center, _pixel_coeffs(exponents, res.theta[1:], scale), image_size=size)
    score = _score(prob, model, res.theta[1:], scale) if res.usable else np.inf
    return Candidate(score, model, model, res, scale)


def _score(prob, model, k_norm, scale):
    """Scale-fair comparison of models: the refinement's objective per point for the model
    zoomed to the source's resolution (pixels^2). Linear loss: the device point energy;
    robust losses: the robust cost of the host point-to-line distances."""
    s = zoom_factor(model, prob.size)
    if prob.loss == "linear":
        return prob.engine.energy(prob.ls, zoomed(model, s), kind="point")
    distances = distances_px(prob.ls.points, prob.ls.offsets, model.center, scale,
                             prob.exponents, k_norm, model.kind)
    # a zoom by s scales the undistorted distances by s
    return robust_cost(np.asarray(distances) * s, prob.loss)


def _center_bound(value):
    if value is None:
        return None
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not np.isfinite(value) or value <= 0):
        raise ValueError(f"center_bound: expected a positive fraction of the image size or "
                         f"None, got {value!r}")
    return float(value)


def _problem(lines, image_size, center, optimize_center, kind, params, zoom, loss, device,
             center_bound, center_search, polish, start=None):
    """fit_lines' arguments checked (in this order: the messages name the first bad one)."""
    size = as_size(image_size, "image_size")
    kind = choice(kind, "kind", KINDS)
    loss = choice(loss, "loss", LOSSES)
    center_search = choice(center_search, "center_search", CENTER_SEARCHES)
    exponents = _params(params)
    for flag, value in (("optimize_center", optimize_center), ("zoom", zoom),
                        ("polish", polish)):
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{flag}: expected a bool, got {value!r}")
    bound = _center_bound(center_bound)
    if start is not None and not (isinstance(start, RadialModel) and start.kind == kind):
        raise TypeError(f"start: expected a {kind} RadialModel or None, got {start!r}")
    ls = lines if isinstance(lines, LineSet) else LineSet(lines)
    points_in_frame(ls.points, size, "lines")
    w, h = size
    mid = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    c0 = mid if center is None else as_finite_vector(center, "center", length=2)
    c0 = c0 if start is None else start.center.copy()
    prob = _Problem(ls, line_moments(device), size, kind, loss, exponents,
                    bool(optimize_center), center_search, c0, polish=bool(polish), start=start)
    if optimize_center and bound is not None:
        prob.box = (mid - bound * np.array([w, h]), mid + bound * np.array([w, h]))
        inside = np.clip(c0, *prob.box)
        if not np.array_equal(inside, c0):
            prob.notes.append(f"the start ({c0[0]:.1f}, {c0[1]:.1f}) lies outside the centre "
                              f"bound (image centre +- {bound:g} of its size); started from "
                              f"({inside[0]:.1f}, {inside[1]:.1f})")
            prob.c0 = inside
    return prob


def _algebraic_candidates(prob):
    """The algebraic step at every centre tried (the coarse grid when the centre is free and
    searched so, else the start alone), best score first."""
    c0 = prob.c0
    if prob.start is not None:
        prob.centres_tried = 1
        return [_warm_candidate(prob)]
    if prob.optimize_center and prob.center_search == "grid":
        step = min(prob.size) / 16.0
        offs = (np.arange(CENTER_GRID) - (CENTER_GRID - 1) / 2) * step
        centres = [c0 + np.array([dx, dy]) for dy in offs for dx in offs]
        if prob.box is not None:             # the grid stays in the box (no duplicates)
            centres = list(np.unique(np.clip(centres, *prob.box), axis=0))
    else:
        centres = [c0]
    prob.centres_tried = len(centres)
    return sorted((_algebraic_at(prob, c) for c in centres), key=lambda t: t.score)


def _warm_candidate(prob):
    """The Candidate of the warm start ``prob.start`` (its centre moved into the centre box):
    its coefficients at the powers fitted, normalised (k'_e = k_e A^e, k_0 = 1), the others
    dropped, of the start's kind; the refinement starts from it (no algebraic step)."""
    center = prob.c0
    d = prob.ls.points - center
    scale = float(np.sqrt(np.mean(rowdot(d, d))))              # RMS radius A (seed sec. 5)
    scale = scale if scale > 0 else 1.0
    k = np.asarray(prob.start.coeffs, dtype=np.float64)
    k = k / k[0]
    theta = np.array([1.0] + [k[e] * scale ** e if e < k.size else 0.0
                              for e in prob.exponents])
    model = RadialModel(center, _pixel_coeffs(prob.exponents, theta[1:], scale),
                        kind=prob.kind, image_size=prob.size)
    solve = algebraic.AlgebraicResult(theta, np.nan, True, "warm start", 0, 0)
    # always refined: the score (inf: refused) only orders the algebraic candidates
    return Candidate(0.0, model, model, solve, scale, warm=True)


def _refined(prob, cand, free):
    """The least-squares refinement (coefficients, and the centre when ``free``) started from
    algebraic Candidate ``cand``: a new Candidate scored by its source-pixel distances."""
    c, scale, exponents = cand.algebraic.center, cand.scale, prob.exponents
    k_start = cand.solve.theta[1:].copy()
    if prob.kind == "division" and not cand.warm:
        k_pix = division_from_polynomial(cand.algebraic, far_radius(c, prob.size), exponents)
        k_start = k_pix * scale ** np.array(exponents, dtype=np.float64)
    out = refine(prob.ls.points, prob.ls.offsets, c, scale, exponents, k_start, kind=prob.kind,
                 optimize_center=free, loss=prob.loss, zoom_grid=zoom_grid(prob.size),
                 center_box=prob.box, tol=WARM_TOL if cand.warm else REFINE_TOL)
    prob.nfev += out["nfev"]
    return _candidate(prob, cand, out, free)


def _candidate(prob, cand, out, free):
    """The Candidate of refine() output ``out`` started from ``cand``, scored by its
    source-pixel distances (scale-free, comparable across candidates); inf when the model is
    not invertible over the image."""
    model = RadialModel(out["center"], _pixel_coeffs(prob.exponents, out["k"], cand.scale),
                        kind=prob.kind, image_size=prob.size)
    ok = np.all(np.isfinite(model.coeffs)) and model.is_invertible(
        far_radius(model.center, prob.size))
    score = robust_cost(out["distances"], prob.loss) if ok else np.inf
    return Candidate(score, model, cand.algebraic, cand.solve, cand.scale, out, free, cand.warm)


def _polished(prob, cand):
    """The chosen refinement polished (:func:`gpudist.fit.refine.polish`: of the models the
    lines cannot tell apart in source pixels, the straightest in undistorted pixels); linear
    loss only, kept where the polished model is refused."""
    if not prob.polish or prob.loss != "linear" or not cand.usable:
        return cand
    out = refine_polished(prob.ls.points, prob.ls.offsets, cand.algebraic.center, cand.scale,
                          prob.exponents, cand.refined, kind=prob.kind,
                          optimize_center=cand.free, zoom_grid=zoom_grid(prob.size),
                          center_box=prob.box)
    polished = _candidate(prob, cand, out, cand.free)
    return polished if polished.usable else cand


def _held_at_start(prob, tried, finals):
    """Every refinement ran into the centre box: the coefficients refitted with the centre
    held at the start, put first when they are a model. Notes it."""
    on_edge = finals[0].model.center
    start = next((t for t in tried if np.array_equal(t.algebraic.center, prob.c0)), None)
    if start is None or not start.usable:
        start = _algebraic_at(prob, prob.c0)
    if start.solve.usable:
        held = _refined(prob, start, False)
        if held.usable or not finals[0].usable:
            finals.insert(0, held)
    c0 = prob.c0
    prob.notes.append(f"centre weakly determined: the refinement ran into the centre bound at "
                      f"({on_edge[0]:.1f}, {on_edge[1]:.1f})"
                      + (f"; held at the start ({c0[0]:.1f}, {c0[1]:.1f})"
                         if not finals[0].at_bound else ""))
    return finals[0]


def _refine_candidates(prob, tried):
    """Refine the best algebraic solutions (CENTER_REFINED with a free centre, else one).
    Returns (the chosen Candidate, centre determined, centre standard error (2,))."""
    n = CENTER_REFINED if prob.optimize_center else 1
    finals = [_refined(prob, t, prob.optimize_center) for t in tried[:n] if t.usable]
    # a centre on the box's edge is where the bound, not the lines, stopped it: only
    # candidates inside are believed; with none, the centre is held at the start
    finals.sort(key=lambda t: (t.at_bound, t.score))
    center_std = finals[0].refined["center_std"]
    if prob.optimize_center and finals[0].at_bound:
        return _polished(prob, _held_at_start(prob, tried, finals)), False, center_std
    if prob.optimize_center and not np.all(center_std <= CENTER_STD_WEAK * min(prob.size)):
        prob.notes.append("centre weakly determined: standard error "
                          + ", ".join(f"{v:.3g}" for v in center_std) + " px")
        return _polished(prob, finals[0]), False, center_std
    return _polished(prob, finals[0]), True, center_std


def _verdict(prob, best):
    """(model, determined, message, corner shift, its standard error) of the chosen
    Candidate: what the lines leave undetermined, a refused refinement, an uncertain corner."""
    out, size = best.refined, prob.size
    model, determined, message = best.model, True, "ok"
    if out["weak"]:
        determined = False
        message = ("the lines do not determine " + ", ".join(out["weak"])
                   + (" (straight lines need no correction: the centre is free)"
                      if prob.optimize_center and np.allclose(out["k"], 0, atol=1e-9) else ""))
    if not best.usable:
        # refinement left the invertible set: keep the algebraic solution (polynomial kind)
        model, determined = best.algebraic, prob.kind == "polynomial"
        message = ("refinement gave a model not invertible over the image; the algebraic "
                   "solution is returned" if determined else
                   "no invertible division model found")
        if not determined:
            model = RadialModel(best.algebraic.center, [1.0], kind=prob.kind, image_size=size)
    if best.usable:
        shift, shift_std = shift_uncertainty(out, prob.exponents, best.scale, prob.kind, size)
    else:
        shift, shift_std = corner_shift(model, size), np.inf
    if determined and not shift_std < max(SHIFT_STD_MAX, SHIFT_STD_REL * shift):
        determined = False
        message = f"corner correction uncertain: {shift:.1f} +- {shift_std:.1f} px"
    if prob.notes:
        message = "; ".join([message] + prob.notes)
    return model, determined, message, shift, shift_std


def _iterations(prob, solve):
    return {"algebraic_sweeps": solve.sweeps, "centres_tried": prob.centres_tried,
            "refine_nfev": prob.nfev}


def _nothing_determined(prob, first, before, timings, t_start):
    """No centre gave a usable algebraic solution: the trivial model, never a NaN one."""
    model = RadialModel(prob.c0, [1.0], kind=prob.kind, image_size=prob.size)
    after = prob.engine.energies(prob.ls, model)
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    return FitResult.of(prob.ls, model, before, after, kind=prob.kind, params=prob.exponents,
                        zoom=1.0, determined=False, message=first.solve.message,
                        corner_shift=np.nan, corner_shift_std=np.inf,
                        center_determined=not prob.optimize_center,
                        center_std=np.full(2, np.nan), rms_source=None, loss=prob.loss,
                        algebraic_model=None, iterations=_iterations(prob, first.solve),
                        timings=timings, optimize_center=prob.optimize_center)


def fit_lines(lines, image_size, center=None, optimize_center=False, kind="polynomial",
              params=(2, 4), zoom=True, loss="linear", device=None, center_bound=CENTER_BOUND,
              center_search="grid", polish=True, start=None):
    """Estimate a radial distortion model from points on straight lines.

    >>> res = fit_lines(read_lines("lines.txt"), image_size=(1072, 712),
    ...                 optimize_center=True)                       # doctest: +SKIP
    >>> res.model, res.rms_after                                     # doctest: +SKIP

    Parameters
    ----------
    lines : LineSet or sequence of (N_i, 2) arrays
        Distorted pixel points of each line (at least 3 per line).
    image_size : (w, h)
        Size of the image the points come from (invertibility range, zoom, default centre).
    center : (x, y) or None
        Distortion centre, pixels; None: the image centre ((w - 1) / 2, (h - 1) / 2). With
        ``optimize_center`` it is the start of the search.
    optimize_center : bool
        Estimate the centre too: a coarse grid of algebraic solves around the start, then
        continuous least-squares refinement of the best ones.
    kind : {"polynomial", "division"}
        Model kind (division: started from the polynomial algebraic solution).
    params : sequence of int
        Powers j of the free coefficients k_j (k_0 = 1 before zoom); default (2, 4).
    zoom : bool
        Apply the zoom factor s_min (coefficients times s, polynomial; divided, division).
    loss : {"linear", "huber", "soft_l1", "cauchy", "arctan"}
        Loss of the refinement (robust ones with an inlier scale of 1 px).
    device
        OpenCL device of the moments (the calling thread's LineMoments engine for it).
    center_bound : float or None
        With ``optimize_center``: the centre is sought in the box image centre +-
        ``center_bound`` (w, h) (bounds of the refinement; a start outside is moved onto the
        box). A refinement that ends on the box's edge means the lines do not hold the centre:
        the best candidate inside is kept, else the centre is held at the start and the result
        says the centre is weakly determined (``center_determined``). None: unbounded (e.g. a
        cropped image whose lens centre lies far off).
    center_search : {"grid", "local"}
        With ``optimize_center``: ``"grid"`` solves the algebraic step on a CENTER_GRID^2
        pattern about the start and refines the CENTER_REFINED best (robust to a poor start);
        ``"local"`` solves it at the start only and refines from there (about 25 times fewer
        algebraic solves; for a start already near the centre, e.g. a previous fit's).
    polish : bool
        With the linear loss, keep of the models within 0.05 % of the least-squares source
        RMS the straightest in undistorted pixels (:func:`gpudist.fit.refine.polish`).
    start : RadialModel or None
        A warm start: the refinement starts from this model (of ``kind``; its centre replaces
        ``center``, its coefficients at powers outside ``params`` are dropped) instead of the
        algebraic step and the centre search -- for a fit of nearly the lines a previous fit
        saw (the rounds of :func:`gpudist.fit_image`, its outlier refits and held-out folds).

    Returns
    -------
    FitResult
    """
    t_start = time.perf_counter()
    prob = _problem(lines, image_size, center, optimize_center, kind, params, zoom, loss,
                    device, center_bound, center_search, polish, start)
    identity = RadialModel(prob.c0, [1.0], image_size=prob.size)
    before = prob.engine.energies(prob.ls, identity)
    timings = {"setup": (time.perf_counter() - t_start) * 1e3}
    t0 = time.perf_counter()
    tried = _algebraic_candidates(prob)
    timings["algebraic"] = (time.perf_counter() - t0) * 1e3
    if not tried[0].usable:
        return _nothing_determined(prob, tried[0], before, timings, t_start)
    t0 = time.perf_counter()
    best, center_determined, center_std = _refine_candidates(prob, tried)
    timings["refine"] = (time.perf_counter() - t0) * 1e3
    model, determined, message, shift, shift_std = _verdict(prob, best)
    s = zoom_factor(model, prob.size) if zoom else 1.0
    after = prob.engine.energies(prob.ls, unit_model(model))
    rms_source = (float(np.sqrt(np.mean(best.refined["distances"] ** 2))) if best.usable
                  else None)
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    return FitResult.of(prob.ls, zoomed(model, s), before, after, kind=prob.kind,
                        params=prob.exponents, zoom=s, determined=determined, message=message,
                        corner_shift=float(shift), corner_shift_std=float(shift_std),
                        center_determined=bool(center_determined),
                        center_std=np.asarray(center_std, dtype=np.float64).copy(),
                        rms_source=rms_source, loss=prob.loss, algebraic_model=best.algebraic,
                        iterations=_iterations(prob, best.solve), timings=timings,
                        optimize_center=prob.optimize_center)


def shift_uncertainty(out, exponents, scale, kind, size):
    """(corner shift, its standard error), pixels, of refine() output ``out``: the gradient
    of :func:`corner_shift` in the refined parameters (normalised coefficients k', centre
    offset; analytic, :func:`gpudist.fit.measure.corner_shift_gradient`) through their
    line-clustered covariance ``out["cov"]`` (delta method)."""
    k = np.asarray(out["k"], dtype=np.float64)
    cov = np.asarray(out["cov"], dtype=np.float64)
    model = RadialModel(out["center"], _pixel_coeffs(exponents, k, scale), kind=kind)
    e = np.asarray(exponents, dtype=np.int64)
    shift, grad_k, grad_c = corner_shift_gradient(model, size, int(e.max()) + 1)
    if not np.all(np.isfinite(cov)):
        return shift, np.inf
    # k_e = k'_e / A^e (pixel coefficients), c = c0 + A delta
    grad = grad_k[e] / float(scale) ** e
    if cov.shape[0] > k.size:
        grad = np.concatenate([grad, grad_c * scale])
    if not np.all(np.isfinite(grad)):
        return shift, np.inf
    var = float(grad @ cov @ grad)
    return shift, (float(np.sqrt(var)) if np.isfinite(var) and var >= 0 else np.inf)

"""fit_lines: the radial model from points on straight lines -- normalisation, the algebraic
step, the centre search, least-squares refinement, the zoom factor -- and its result.
"""
import numbers
import time

import numpy as np

from .._checks import as_finite_vector, as_size, choice, points_in_frame
from ..framing import far_radius
from ..models.radial import KINDS, RadialModel
from . import algebraic
from .lineset import LineSet
from .measure import corner_shift, unit_model
from .refine import LOSSES, distances_px, refine, robust_cost
from .result import FitResult, _result, undetermined_result  # noqa: F401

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


def _algebraic_at(ls, center, exponents, size):
    """The algebraic step at a fixed centre: (model (pixels, unzoomed), AlgebraicResult, A)."""
    center = np.asarray(center, dtype=np.float64)
    d = ls.points - center
    scale = float(np.sqrt(np.mean(np.sum(d * d, axis=1))))     # RMS radius A (seed sec. 5)
    if not scale > 0:
        scale = 1.0
    r_max = far_radius(center, size)
    cov = ls.basis_covariances(center, scale, (0,) + exponents)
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
    return model, res, scale


def _score(ls, model, size, loss, k_norm=None, scale=None, exponents=None, distances=None):
    """Scale-fair comparison of models: the refinement's objective per point for the model
    zoomed to the source's resolution (pixels^2). Linear loss: the device point energy;
    robust losses: the robust cost of the host point-to-line distances."""
    s = zoom_factor(model, size)
    if loss == "linear" and distances is None:
        return ls.energy(zoomed(model, s), kind="point")
    if distances is None:
        distances = distances_px(ls.points, ls.offsets, model.center, scale, exponents, k_norm,
                                 model.kind)
    # a zoom by s scales the undistorted distances by s
    return robust_cost(np.asarray(distances) * s, loss)


def _center_bound(value):
    if value is None:
        return None
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not np.isfinite(value) or value <= 0):
        raise ValueError(f"center_bound: expected a positive fraction of the image size or "
                         f"None, got {value!r}")
    return float(value)


def fit_lines(lines, image_size, center=None, optimize_center=False, kind="polynomial",
              params=(2, 4), zoom=True, loss="linear", device=None, center_bound=CENTER_BOUND,
              center_search="grid"):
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
        Apply the zoom factor s_min (the coefficients are multiplied, polynomial, or divided,
        division, by s).
    loss : {"linear", "huber", "soft_l1", "cauchy", "arctan"}
        Loss of the refinement (robust ones with an inlier scale of 1 px).
    device
        OpenCL device of the LineSet built from arrays.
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

    Returns
    -------
    FitResult
    """
    t_start = time.perf_counter()
    timings = {}
    size = as_size(image_size, "image_size")
    kind = choice(kind, "kind", KINDS)
    loss = choice(loss, "loss", LOSSES)
    center_search = choice(center_search, "center_search", CENTER_SEARCHES)
    exponents = _params(params)
    for flag, value in (("optimize_center", optimize_center), ("zoom", zoom)):
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{flag}: expected a bool, got {value!r}")
    bound = _center_bound(center_bound)
    ls = lines if isinstance(lines, LineSet) else LineSet(lines, device=device)
    points_in_frame(ls.points, size, "lines")
    w, h = size
    mid = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    c0 = mid if center is None else as_finite_vector(center, "center", length=2)
    box, notes = None, []
    if optimize_center and bound is not None:
        box = (mid - bound * np.array([w, h]), mid + bound * np.array([w, h]))
        inside = np.clip(c0, *box)
        if not np.array_equal(inside, c0):
            notes.append(f"the start ({c0[0]:.1f}, {c0[1]:.1f}) lies outside the centre "
                         f"bound (image centre +- {bound:g} of its size); started from "
                         f"({inside[0]:.1f}, {inside[1]:.1f})")
            c0 = inside
    identity = RadialModel(c0, [1.0], image_size=size)
    before = ls.energies(identity)
    timings["setup"] = (time.perf_counter() - t_start) * 1e3

    # -- algebraic step, over the centre grid when the centre is free --
    t0 = time.perf_counter()
    if optimize_center and center_search == "grid":
        step = min(w, h) / 16.0
        offs = (np.arange(CENTER_GRID) - (CENTER_GRID - 1) / 2) * step
        centres = [c0 + np.array([dx, dy]) for dy in offs for dx in offs]
        if box is not None:                  # the grid stays in the box (no duplicates)
            centres = list(np.unique(np.clip(centres, *box), axis=0))
    else:
        centres = [c0]
    tried = []
    for c in centres:
        model, res, scale = _algebraic_at(ls, c, exponents, size)
        score = (_score(ls, model, size, loss, res.theta[1:], scale, exponents)
                 if res.usable else np.inf)
        tried.append((score, model, res, scale))
    tried.sort(key=lambda t: t[0])
    timings["algebraic"] = (time.perf_counter() - t0) * 1e3

    best_alg = tried[0]
    if not np.isfinite(best_alg[0]):
        # nothing determined anywhere: report the trivial model, never a NaN one
        model = RadialModel(c0, [1.0], kind=kind, image_size=size)
        after = ls.energies(model)
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        return _result(ls, model, kind, exponents, 1.0, False, best_alg[2].message, before,
                       after, None, {"algebraic_sweeps": best_alg[2].sweeps,
                                     "centres_tried": len(centres), "refine_nfev": 0},
                       timings, optimize_center, None, loss, not optimize_center,
                       np.full(2, np.nan))

    # -- refinement (coefficients, centre), from the best algebraic solutions --
    t0 = time.perf_counter()
    nfev = 0

    def refined(alg_model, res, scale, free):
        nonlocal nfev
        c = alg_model.center
        k_start = res.theta[1:].copy()
        if kind == "division":
            k_pix = division_from_polynomial(alg_model, far_radius(c, size), exponents)
            k_start = k_pix * scale ** np.array(exponents, dtype=np.float64)
        out = refine(ls.points, ls.offsets, c, scale, exponents, k_start, kind=kind,
                     optimize_center=free, loss=loss, zoom_grid=zoom_grid(size),
                     center_box=box)
        nfev += out["nfev"]
        out["scale"] = scale
        cand = RadialModel(out["center"], _pixel_coeffs(exponents, out["k"], scale),
                           kind=kind, image_size=size)
        ok = np.all(np.isfinite(cand.coeffs)) and cand.is_invertible(
            far_radius(cand.center, size))
        # out["distances"]: source-pixel distances (scale-free), comparable across candidates
        score = robust_cost(out["distances"], loss) if ok else np.inf
        return score, cand, alg_model, res, out

    finals = [refined(m, r, a, optimize_center)
              for sc, m, r, a in tried[:CENTER_REFINED if optimize_center else 1]
              if np.isfinite(sc)]
    # a centre on the box's edge is where the bound, not the lines, stopped it: only
    # candidates inside are believed; with none, the centre is held at the start
    finals.sort(key=lambda t: (bool(t[4]["at_bound"]), t[0]))
    center_determined = True
    center_std = finals[0][4]["center_std"]
    if optimize_center and finals[0][4]["at_bound"]:
        on_edge = finals[0][1].center
        start = next((t for t in tried if np.array_equal(t[1].center, c0)), None)
        start = start if start is not None and np.isfinite(start[0]) else (
            (0.0,) + _algebraic_at(ls, c0, exponents, size))
        if start[2].usable:
            held = refined(start[1], start[2], start[3], False)
            if np.isfinite(held[0]) or not np.isfinite(finals[0][0]):
                finals.insert(0, held)
        center_determined = False
        notes.append(f"centre weakly determined: the refinement ran into the centre bound at "
                     f"({on_edge[0]:.1f}, {on_edge[1]:.1f})"
                     + (f"; held at the start ({c0[0]:.1f}, {c0[1]:.1f})"
                        if not finals[0][4]["at_bound"] else ""))
    elif optimize_center and not np.all(center_std <= CENTER_STD_WEAK * min(w, h)):
        center_determined = False
        notes.append("centre weakly determined: standard error "
                     + ", ".join(f"{v:.3g}" for v in center_std) + " px")
    timings["refine"] = (time.perf_counter() - t0) * 1e3

    score, model, alg_model, res, out = finals[0]
    determined, message = True, "ok"
    rms_source = float(np.sqrt(np.mean(out["distances"] ** 2))) if np.isfinite(score) else None
    if out["weak"]:
        determined = False
        message = ("the lines do not determine " + ", ".join(out["weak"])
                   + (" (straight lines need no correction: the centre is free)"
                      if optimize_center and np.allclose(out["k"], 0, atol=1e-9) else ""))
    if not np.isfinite(score):
        # refinement left the invertible set: keep the algebraic solution (polynomial kind)
        model, determined = alg_model, kind == "polynomial"
        message = ("refinement gave a model not invertible over the image; the algebraic "
                   "solution is returned" if determined else
                   "no invertible division model found")
        if not determined:
            model = RadialModel(alg_model.center, [1.0], kind=kind, image_size=size)
    shift = corner_shift(model, size)
    shift_std = (shift_uncertainty(out, exponents, out["scale"], kind, size)
                 if np.isfinite(score) else np.inf)
    if determined and not shift_std < max(SHIFT_STD_MAX, SHIFT_STD_REL * shift):
        determined = False
        message = f"corner correction uncertain: {shift:.1f} +- {shift_std:.1f} px"
    if notes:
        message = "; ".join([message] + notes)
    s = zoom_factor(model, size) if zoom else 1.0
    after = ls.energies(unit_model(model))
    model = zoomed(model, s)
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    return _result(ls, model, kind, exponents, s, determined, message, before, after,
                   alg_model, {"algebraic_sweeps": res.sweeps, "centres_tried": len(centres),
                               "refine_nfev": nfev}, timings, optimize_center,
                   rms_source, loss, center_determined, center_std,
                   corner_shift=shift, corner_shift_std=shift_std)


def shift_uncertainty(out, exponents, scale, kind, size):
    """Standard error (pixels) of the corner shift of a refined model: the gradient of
    :func:`corner_shift` in the refined parameters (normalised coefficients k', centre
    offset), by central differences, through their line-clustered covariance ``out["cov"]``
    (delta method)."""
    k = np.asarray(out["k"], dtype=np.float64)
    cov = np.asarray(out["cov"], dtype=np.float64)
    if not np.all(np.isfinite(cov)):
        return np.inf
    center = np.asarray(out["center"], dtype=np.float64)

    def shift(p):
        c = center + scale * p[k.size:] if p.size > k.size else center
        return corner_shift(RadialModel(c, _pixel_coeffs(exponents, p[:k.size], scale),
                                        kind=kind), size)

    p0 = np.concatenate([k, np.zeros(cov.shape[0] - k.size)])
    grad = np.empty(p0.size)
    for i in range(p0.size):
        step = np.zeros_like(p0)
        step[i] = 1e-6 * max(1.0, abs(p0[i]))
        grad[i] = (shift(p0 + step) - shift(p0 - step)) / (2.0 * step[i])
    if not np.all(np.isfinite(grad)):
        return np.inf
    var = float(grad @ cov @ grad)
    return float(np.sqrt(var)) if np.isfinite(var) and var >= 0 else np.inf

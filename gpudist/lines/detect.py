"""Lines from pixels: edge points, the distortion-aware Hough search, the points of each line
(gathered across gaps, and along their bend under a model not yet right).

``LineDetector.detect(image)`` -> :class:`Detection` (the points of each line, scored);
:func:`gpudist.autofit.detect_lines` makes it a LineSet, :func:`gpudist.autofit.fit_image`
fits a model with them. Overlay images are written through :mod:`gpudist.imageio`
(atomically).
"""
import colorsys
from dataclasses import dataclass

import numpy as np

from .._checks import positive
from ..framing import far_radius, frame_corners
from ..imageio import write_image
from ..models.radial import RadialModel
from . import geometry
from .edges import HIGH_QUANTILE, EdgeDetector, EdgePoints
from .hough import HoughEngine, StrengthSearch, check_strengths
from .join import join_lines

@dataclass
class Detection:
    """Lines found in one image.

    Attributes
    ----------
    edges : EdgePoints
    model : RadialModel
        The model the lines were extracted with (the Hough's division model, or a fitted one).
    lines : list of (N_i,) int arrays
        Indices into ``edges.points`` of each line, strongest first.
    scores : (L,) int
        Votes of the Hough maximum each line came from.
    search : StrengthSearch or None
        The strength search, when the model came from it.
    """
    edges: EdgePoints
    model: RadialModel
    lines: list
    scores: np.ndarray
    search: StrengthSearch = None

    @property
    def n_points(self):
        return int(sum(i.size for i in self.lines))

    def point_arrays(self):
        """The distorted points of each line, (N_i, 2) float64 arrays."""
        return [self.edges.points[i] for i in self.lines]


class LineDetector:
    """Edge detection, Hough search and line extraction with resident device engines (build
    once, use for many images, e.g. video frames).

    Parameters
    ----------
    sigma : float
        Gaussian smoothing of the edge stage, pixels.
    low, high : float or None
        Hysteresis thresholds (None: automatic, see :class:`EdgeDetector`).
    quantile : float
        The automatic high threshold's quantile of the candidate magnitudes.
    tol : float
        A point belongs to a line within ``tol`` distorted pixels (the corrected distance
        divided by the model's local magnification).
    angle_tol : float
        ... and when its corrected orientation agrees within ``angle_tol`` degrees.
    min_points : int or None
        Fewest points of a line; None: max(20, 3 % of the image's smaller side).
    max_lines : int
        Most lines kept (strongest first).
    n_theta, win, rho_step
        Accumulator: theta bins over [0, pi), half window of a vote, rho bin (pixels).
    strengths : (M,) or None
        First level of normalised division strengths s = k r_max^2 (None: the default range).
    top : int
        The strength score sums this many strongest maxima.
    search_points : int
        The strength search votes with about this many edge points (every k-th of them).
    device
        OpenCL device of both engines.
    grow : bool
        Gather each line along its bend too (:func:`geometry.grow_lines`): under a model not
        yet right a straight scene line is a parabola in the corrected frame.
    min_run, run_gap
        A line must hold a run of ``min_run`` points with no gap over ``run_gap`` distorted
        pixels (a real edge, not a chance alignment of scattered points); 0: no such test.
    min_span : float
        A line must extend over this fraction of the frame's diagonal; 0: any length.
    join : bool
        Join the pieces of one scene line across gaps (:func:`gpudist.lines.join.join_lines`).
    """

    def __init__(self, sigma=1.5, low=None, high=None, tol=2.0, angle_tol=3.0, min_points=None,
                 max_lines=100, n_theta=180, win=3, rho_step=1.0, strengths=None, top=20,
                 search_points=12000, quantile=HIGH_QUANTILE, device=None, grow=True,
                 min_run=8, run_gap=2.0, min_span=0.0, join=True):
        for name, value in (("grow", grow), ("join", join)):
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"{name}: expected a bool, got {value!r}")
        self.grow, self.join = bool(grow), bool(join)
        if isinstance(min_run, bool) or not isinstance(min_run, (int, np.integer)) \
                or min_run < 0:
            raise ValueError(f"min_run: expected an integer >= 0, got {min_run!r}")
        self.min_run = int(min_run)
        self.run_gap = float(positive(run_gap, "run_gap"))
        if isinstance(min_span, bool) or not isinstance(min_span, (int, float)) \
                or not 0.0 <= min_span < 1.0:
            raise ValueError(f"min_span: expected a fraction of the frame's diagonal in "
                             f"[0, 1), got {min_span!r}")
        self.min_span = float(min_span)
        self.edge_engine = EdgeDetector(sigma=sigma, device=device)
        self.hough = HoughEngine(n_theta=n_theta, win=win, rho_step=rho_step, device=device)
        self.low, self.high = low, high
        if isinstance(quantile, bool) or not isinstance(
                quantile, (int, float, np.integer, np.floating)) or not 0.0 < quantile < 1.0:
            raise ValueError(f"quantile: expected a number 0 < quantile < 1, got {quantile!r}")
        self.quantile = float(quantile)
        self.tol = float(positive(tol, "tol"))
        self.angle_tol = float(positive(angle_tol, "angle_tol"))
        self.min_points = None if min_points is None else int(
            positive(min_points, "min_points", integer=True))
        self.max_lines = int(positive(max_lines, "max_lines", integer=True))
        self.top = int(positive(top, "top", integer=True))
        self.search_points = int(positive(search_points, "search_points", integer=True))
        self.strengths = None if strengths is None else check_strengths(strengths)

    def min_points_for(self, size):
        if self.min_points is not None:
            return self.min_points
        return max(20, int(round(0.03 * min(size))))

    def edges(self, image):
        """:class:`EdgePoints` of ``image`` with this detector's thresholds."""
        return self.edge_engine(image, low=self.low, high=self.high, quantile=self.quantile)

    def search(self, edges, center=None):
        """The Hough strength search on ``edges`` (EdgePoints, or a list of them: frames of one
        camera, scores summed) about ``center`` (default: the image centre)."""
        sets = edges if isinstance(edges, (list, tuple)) else [edges]
        w, h = sets[0].size
        # the strength search needs the shape of the lines, not every point of them
        total = sum(len(e) for e in sets)
        stride = max(1, -(-total // self.search_points))
        sets = [_every(e, stride) for e in sets]
        c = np.array([(w - 1) / 2.0, (h - 1) / 2.0]) if center is None else np.asarray(
            center, dtype=np.float64)
        if len(sets) == 1:
            self.hough.load(sets[0].points, sets[0].normals)
            return self.hough.search(c, (w, h), strengths=self.strengths, top=self.top)
        return self.hough.search(c, (w, h), strengths=self.strengths, top=self.top,
                                 point_sets=[(e.points, e.normals) for e in sets])

    def extract(self, edges, model, tol=None, grow=None):
        """Lines of ``edges`` straight under ``model``: the points are corrected, vote once
        (k = 0) and are picked peak by peak (:func:`geometry.extract_lines`), near-duplicates
        merged, then grown along their bend (``grow``, default the detector's), split by
        polarity and checked for runs and span. Returns (list of index arrays, scores)."""
        tol = self.tol if tol is None else tol
        grow = self.grow if grow is None else grow
        if len(edges) == 0:
            return [], np.zeros(0, dtype=np.int64)
        rel, nc, ok, scale = _corrected(edges, model)
        if not ok.any():                 # the model is undefined at every edge point
            return [], np.zeros(0, dtype=np.int64)
        c = model.center
        # rho spans the corrected frame (its farthest corner; a point beyond it, possible only
        # where the model folds, is left out), at most 10 r_max: the accumulator stays bounded
        rc = np.hypot(*(model.undistort_points(frame_corners(edges.size)) - c).T)
        r_max = far_radius(c, edges.size)
        radius = float(min(np.max(rc[np.isfinite(rc)], initial=r_max), 10.0 * r_max)) + 1.0
        ok &= np.hypot(rel[:, 0], rel[:, 1]) < radius
        n_rho = self.hough.n_rho(radius)
        h = self.hough
        h.load(rel[ok], nc[ok])
        h.vote((0.0, 0.0), [0.0], [radius], n_rho)
        # a line of N points puts about N votes in its (rho-smoothed) maximum: weaker maxima
        # cannot give a line of min_points
        peaks = h.peaks(self.min_points_for(edges.size))[:, 1:]
        peaks = geometry.suppress_peaks(peaks, h.n_theta, n_rho, limit=3 * self.max_lines)
        # distances in distorted pixels: divide the corrected coordinates by the local scale
        # (lines are picked in the corrected frame; the scale only sets the tolerance)
        angles = geometry.AngleIndex(nc)          # one sort of the normals for both stages
        lines = geometry.extract_lines(rel, nc, ok, peaks, h.n_theta, radius, n_rho, tol=tol,
                                       angle_tol_deg=self.angle_tol,
                                       min_points=self.min_points_for(edges.size),
                                       max_lines=self.max_lines, scale=scale, angles=angles)
        unit = float(np.median(scale[ok]))        # corrected pixels per distorted pixel
        lines = geometry.merge_lines(rel, lines, tol=tol * unit)
        if grow:
            lines = geometry.grow_lines(rel, nc, ok, lines, tol * scale, self.angle_tol,
                                        min_points=self.min_points_for(edges.size),
                                        angles=angles)
        span = self.min_span * float(np.hypot(*edges.size))
        return self._finished(rel, nc, scale, unit, lines, tol, self.min_points_for(edges.size),
                              span)

    def _finished(self, rel, nc, scale, unit, lines, tol, n_min, span):
        """The last steps of :meth:`extract` and :meth:`extend` on ``lines`` (list of (index
        array, votes)): split by polarity, pieces joined (``join``), lines shorter than
        ``span`` distorted pixels (0: none) or without a run of ``min_run`` points dropped,
        strongest first (``unit``: the median scale of the usable points, corrected pixels
        per distorted pixel). Returns (list of index arrays, scores)."""
        lines = geometry.split_polarity(nc, lines, n_min)
        if self.join:
            lines = join_lines(rel, nc, lines, tol * scale, self.angle_tol)
        if span:
            lines = geometry.spanning(rel, lines, span * unit)
        if self.min_run:
            lines = geometry.with_runs(rel, lines, self.run_gap * unit, self.min_run)
        lines.sort(key=lambda t: (-t[1], -t[0].size))
        return [np.sort(i) for i, _ in lines], np.array([v for _, v in lines], dtype=np.int64)

    def extend(self, edges, model, lines, scores, tol):
        """``lines`` (index arrays into ``edges``, with their ``scores``; e.g. of
        :meth:`extract`) lengthened under ``model``: grown along their bend within ``tol``
        distorted pixels (:func:`geometry.grow_lines`, across gaps), keeping only what they
        gain beyond either end (:func:`_ends_only`), then split by polarity, joined and
        checked for runs as in :meth:`extract`. No new line is started and no point is taken
        beside a line: a wider tolerance there would gather a parallel edge a few pixels off
        (a window's frame, a sticker beside its cubie) or arcs of a curve as lines.
        Returns (list of index arrays, scores)."""
        if not lines:
            return [], np.zeros(0, dtype=np.int64)
        rel, nc, ok, scale = _corrected(edges, model)
        n_min = self.min_points_for(edges.size)
        found = [(i[ok[i]], int(v)) for i, v in zip(lines, scores)]
        found = [t for t in found if t[0].size >= n_min]
        found = _ends_only(rel, found, geometry.grow_lines(rel, nc, ok, found, tol * scale,
                                                           self.angle_tol, min_points=n_min))
        return self._finished(rel, nc, scale, float(np.median(scale[ok])), found, tol, n_min,
                              0.0)

    def detect(self, image, model=None, center=None):
        """:class:`Detection` of ``image``: with ``model`` None, the Hough strength search picks
        a one-parameter division model about ``center`` (default: the image centre) first."""
        edges = self.edges(image)
        search = None
        if model is None:
            search = self.search(edges, center)
            model = geometry.division_model(search.center, search.k)
        lines, scores = self.extract(edges, model)
        return Detection(edges=edges, model=model, lines=lines, scores=scores, search=search)


def _corrected(edges, model):
    """(rel, nc, ok, scale): the edge points corrected under ``model``, relative to its
    centre (0 where not ``ok``), their normals there, whether the model is defined at each,
    and its local magnification there (1 where not ``ok``): distances are compared in
    distorted pixels, corrected distances divided by it."""
    u, nc, ok, f = model.correct(edges.points, edges.normals, magnification=True)
    rel = u - model.center
    ok &= np.isfinite(rel[:, 0]) & np.isfinite(rel[:, 1]) & np.isfinite(f) & (f > 0)
    return np.where(ok[:, None], rel, 0.0), nc, ok, np.where(ok, f, 1.0)


def _ends_only(u, before, after):
    """Each line of ``after`` (grown from ``before``, list of (index array, votes); ``u``
    the corrected points) less the points it took beside its line of ``before`` (the one
    it shares most points with): of the points it gained, only those beyond either end of
    that line along its total-least-squares direction are kept."""
    owner = np.full(u.shape[0], -1)
    for m, (idx, _) in enumerate(before):
        owner[idx] = m
    out = []
    for idx, votes in after:
        held = owner[idx]
        if not (held >= 0).any():
            continue
        m = int(np.bincount(held[held >= 0]).argmax())
        orig = before[m][0]
        n, _, _ = geometry.fit_line(u[orig])
        tdir = np.array([-n[1], n[0]])
        t0 = u[orig] @ tdir
        t = u[idx] @ tdir
        keep = (held == m) | (t < t0.min()) | (t > t0.max())
        out.append((idx[keep], votes))
    return out


def _every(edges, stride):
    """EdgePoints with every ``stride``-th point (all when stride is 1)."""
    if stride == 1:
        return edges
    sl = slice(None, None, stride)
    return EdgePoints(points=edges.points[sl], normals=edges.normals[sl],
                      magnitude=edges.magnitude[sl], pixel=edges.pixel[sl], size=edges.size,
                      low=edges.low, high=edges.high, sigma=edges.sigma)


def thin(indices, points, most):
    """At most ``most`` indices of a line, evenly spaced along it (the fit's cost grows with
    the points; their spread along the line is what constrains it)."""
    if indices.size <= most:
        return indices
    p = points[indices]
    n, _, _ = geometry.fit_line(p)
    along = p @ np.array([-n[1], n[0]])
    order = indices[np.argsort(along)]
    return order[np.linspace(0, order.size - 1, most).round().astype(int)]


# -- pictures for a person ------------------------------------------------------------------------
def line_colours(n):
    """``n`` distinct bright BGR colours (golden-ratio hues)."""
    out = []
    for i in range(n):
        r, g, b = colorsys.hsv_to_rgb((0.11 + i * 0.618034) % 1.0, 0.85, 1.0)
        out.append((int(b * 255), int(g * 255), int(r * 255)))
    return out


def overlay(image, detection, edge_colour=(255, 160, 0), dim=0.45):
    """BGR uint8 picture: the image dimmed to grey, every edge point in ``edge_colour`` and
    the points of each line in its own colour."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        top = float(img.max()) if img.size and img.max() > 0 else 1.0
        img = np.clip(img.astype(np.float64) * (255.0 / top), 0, 255).astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    grey = img if img.ndim == 2 else (img[..., :3].astype(np.float64) @ [0.114, 0.587, 0.299])
    out = np.repeat((np.asarray(grey, dtype=np.float64) * dim).astype(np.uint8)[..., None], 3, 2)
    h, w = out.shape[:2]

    def paint(pts, colour):
        xy = np.rint(pts).astype(np.int64)
        keep = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
        out[xy[keep, 1], xy[keep, 0]] = colour

    paint(detection.edges.points, edge_colour)
    for idx, colour in zip(detection.lines, line_colours(len(detection.lines))):
        paint(detection.edges.points[idx], colour)
    return out


def write_overlay(path, image, detection, overwrite=True, **kw):
    """:func:`overlay` written to ``path`` (PNG or any format OpenCV writes) through
    :func:`gpudist.imageio.write_image` (atomic; ``overwrite`` False: an existing file is
    never replaced); returns the path."""
    return write_image(path, overlay(image, detection, **kw), overwrite=overwrite)

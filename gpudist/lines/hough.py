"""The distortion-aware Hough transform on the OpenCL device (kernels/hough.cl): one
accumulator per candidate strength of the one-parameter division model, its local maxima, and
the search for the strength whose maxima are strongest (IPOL 2014, one-parameter division
models).
"""
from dataclasses import dataclass

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from ..cl.engine import Engine, round_up
from ..framing import far_radius
from .geometry import strength_scores

#: the default search range of the normalised strength s = k r_max^2 (r_max: centre to the
#: farthest corner); s = -0.6 moves the corner out by 2.5x (strong barrel), s > 0 is pincushion
STRENGTH_RANGE = (-0.8, 0.4)
#: strengths voted at once (bounds the accumulator memory)
CHUNK = 8
#: accumulator cells along rho per work-item of hough_peaks (a running sum along them)
PEAK_STRIP = 32
#: smallest 1 + s searched: L(r) = 1 + k r^2 stays above it over the frame (no pole)
MIN_FACTOR = 0.05


def check_strengths(strengths):
    """``strengths`` as a (M,) float64 array of normalised strengths s = k r_max^2 with
    1 + s > MIN_FACTOR (division models without a pole over the frame); ValueError naming
    what came otherwise."""
    try:
        s = np.asarray(strengths, dtype=np.float64)
    except (TypeError, ValueError):
        s = None
    if s is None or s.ndim != 1 or s.size == 0 or not np.isfinite(s).all() \
            or not (1.0 + s > MIN_FACTOR).any():
        raise ValueError(f"strengths: expected a non-empty 1-D sequence of finite normalised "
                         f"strengths s = k r_max^2, some with 1 + s > {MIN_FACTOR}, got "
                         f"{strengths!r}")
    return s


def check_refine(refine):
    """``refine`` as a tuple of positive finite steps (at least one)."""
    try:
        steps = tuple(float(v) for v in refine)
    except (TypeError, ValueError):
        steps = ()
    if not steps or not all(np.isfinite(v) and v > 0 for v in steps):
        raise ValueError(f"refine: expected one or more positive steps of normalised "
                         f"strength, got {refine!r}")
    return steps


@dataclass
class StrengthSearch:
    """Result of :meth:`HoughEngine.search`.

    Attributes
    ----------
    strengths : (M,) float
        Normalised strengths s = k r_max^2 tried (all levels).
    scores : (M,) float
        Sum of the squared votes of the strongest maxima at each.
    best : float
        The best normalised strength; ``k = best / r_max ** 2``.
    r_max : float
        Centre to the farthest corner, pixels.
    center : (2,) float
    """
    strengths: np.ndarray
    scores: np.ndarray
    best: float
    r_max: float
    center: np.ndarray

    @property
    def k(self):
        return self.best / self.r_max ** 2


class HoughEngine(Engine):
    """(theta, rho) voting of edge points for several division-model strengths at once.

    Parameters
    ----------
    n_theta : int
        Angle bins over [0, pi).
    win : int
        A point votes in the theta bins within ``win`` of its corrected normal's bin.
    rho_step : float
        Width of a rho bin at the uncorrected scale, pixels (the accumulator of strength k has
        about 2 r_max / rho_step bins, whatever the magnification).
    device, profile
        As :class:`gpudist.cl.Engine`.
    """

    def __init__(self, n_theta=180, win=3, rho_step=1.0, device=None, profile=False):
        if isinstance(n_theta, bool) or not isinstance(n_theta, (int, np.integer)) \
                or not 8 <= n_theta <= 4096:
            raise ValueError(f"n_theta: expected an integer in [8, 4096], got {n_theta!r}")
        if isinstance(win, bool) or not isinstance(win, (int, np.integer)) \
                or not 0 <= win < n_theta // 2:
            raise ValueError(f"win: expected an integer in [0, n_theta / 2), got {win!r}")
        if not (isinstance(rho_step, (int, float)) and 0.1 <= rho_step <= 100):
            raise ValueError(f"rho_step: expected a number of pixels in [0.1, 100], got "
                             f"{rho_step!r}")
        super().__init__(device=device, profile=profile)
        self.n_theta, self.win, self.rho_step = int(n_theta), int(win), float(rho_step)
        theta = (np.arange(self.n_theta) + 0.5) * np.pi / self.n_theta
        self.trig = np.column_stack([np.cos(theta), np.sin(theta)])
        self._trig_buf = self.to_device(self.trig.astype(np.float32))
        self._pts_buf = None
        self._n = 0
        self._acc = None
        self._acc_bytes = 0
        self._peak_cap = 1 << 14
        self._peak_bufs = None
        self._count_buf = self.empty(4)
        self.shape = None

    # -- data ----------------------------------------------------------------------------------
    def load(self, points, normals):
        """Upload (N, 2) points and unit normals (pixels) for the next votes."""
        pts = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or nrm.shape != pts.shape:
            raise ValueError(f"points, normals: expected two (N, 2) arrays, got {pts.shape} and "
                             f"{nrm.shape}")
        if not (np.isfinite(pts).all() and np.isfinite(nrm).all()):
            # a NaN angle would give the kernel a theta bin outside the accumulator
            raise ValueError("points, normals: expected finite values, got NaN or inf")
        packed = np.ascontiguousarray(np.column_stack([pts, nrm]), dtype=np.float32)
        self._n = packed.shape[0]
        self._pts_buf = self.to_device(packed if self._n else np.zeros((1, 4), np.float32))

    def vote(self, center, ks, radius, n_rho):
        """Fill the accumulators of strengths ``ks`` (1/pixel^2) about ``center``.

        Parameters
        ----------
        center : (2,) pixels
        ks : (Q,) strengths k of L(r) = 1 + k r^2 (division model)
        radius : (Q,) rho half-range of each accumulator, pixels
        n_rho : int, rho bins
        """
        center = np.asarray(center, dtype=np.float64)
        ks = np.ascontiguousarray(ks, dtype=np.float32).reshape(-1)
        radius = np.ascontiguousarray(radius, dtype=np.float32).reshape(-1)
        q = ks.size
        if center.shape != (2,) or not np.isfinite(center).all():
            raise ValueError(f"center: expected a finite (x, y), got {center.tolist()}")
        if q == 0 or not np.isfinite(ks).all():
            raise ValueError(f"ks: expected one or more finite strengths, got {ks.tolist()}")
        if radius.shape != ks.shape or not (np.isfinite(radius).all() and (radius > 0).all()):
            raise ValueError(f"radius: expected {q} positive finite half-ranges (pixels), got "
                             f"{radius.tolist()}")
        self.shape = (q, self.n_theta, int(n_rho))
        nbytes = 4 * q * self.n_theta * int(n_rho)
        if self._acc is None or self._acc_bytes < nbytes:
            self._acc = self.empty(nbytes)
            self._acc_bytes = nbytes
        cl.enqueue_fill_buffer(self.queue, self._acc, np.uint32(0), 0, nbytes)
        if self._n == 0:
            return
        kern = self.kernel("hough.cl", "hough_vote")
        local = 64
        self.run(kern, (round_up(self._n, local), q), (local, 1), self._pts_buf,
                 np.int32(self._n), cltypes.make_float2(*center),
                 self.to_device(ks), self.to_device(radius), np.int32(q),
                 np.int32(self.n_theta), np.int32(n_rho), self._trig_buf, np.int32(self.win),
                 self._acc, label="hough_vote")

    def accumulator(self):
        """Host copy (Q, n_theta, n_rho) uint32 of the last votes."""
        out = np.empty(self.shape, np.uint32)
        cl.enqueue_copy(self.queue, out, self._acc)
        return out

    def peaks(self, min_votes):
        """Local maxima of the last votes with at least ``min_votes``: (M, 4) int64
        (q, j, b, v), sorted by q then votes (descending)."""
        q, nt, nr = self.shape
        kern = self.kernel("hough.cl", "hough_peaks")
        count = np.empty(1, np.uint32)
        while True:
            cap = self._peak_cap
            if self._peak_bufs is None or self._peak_bufs[0] < cap:
                self._peak_bufs = (cap, self.empty(16 * cap))
            cl.enqueue_fill_buffer(self.queue, self._count_buf, np.uint32(0), 0, 4)
            strips = -(-max(nr - 4, 1) // PEAK_STRIP)
            self.run(kern, (round_up(strips, 16), nt, q), (16, 1, 1), self._acc, np.int32(q),
                     np.int32(nt), np.int32(nr), np.uint32(max(1, int(min_votes))),
                     np.uint32(cap), self._peak_bufs[1], self._count_buf, np.int32(PEAK_STRIP),
                     label="hough_peaks")
            cl.enqueue_copy(self.queue, count, self._count_buf)
            m = int(count[0])
            if m <= cap:
                break
            self._peak_cap = round_up(m, 1 << 14)
        out = np.empty((m, 4), np.uint32)
        if m:
            cl.enqueue_copy(self.queue, out, self._peak_bufs[1])
        out = out.astype(np.int64)
        order = np.lexsort((out[:, 2], out[:, 1], -out[:, 3], out[:, 0]))
        return out[order]

    # -- the strength search ------------------------------------------------------------------
    def n_rho(self, radius):
        """Rho bins covering [-radius, radius] in steps of about rho_step."""
        return max(16, int(round(2.0 * radius / self.rho_step)))

    def score_strengths(self, center, r_max, strengths, top=20, min_votes=10):
        """Scores (Q,) of normalised strengths s = k r_max^2: the votes of the ``top``
        strongest maxima of each accumulator. The rho bins are rho_step wide in corrected
        pixels (L(0) = 1: the scale at the centre), for every strength alike, so that a
        strong correction, which magnifies the periphery, gains nothing from coarser bins."""
        strengths = np.asarray(strengths, dtype=np.float64)
        radius = r_max / np.min(1.0 + strengths)        # the largest corrected corner radius
        n_rho = self.n_rho(radius)
        self.vote(center, strengths / r_max ** 2, np.full(strengths.size, radius), n_rho)
        return strength_scores(self.peaks(min_votes), strengths.size, self.n_theta, n_rho, top)

    def search(self, center, size, strengths=None, refine=(0.04, 0.01), top=20, min_votes=None,
               point_sets=None):
        """Score normalised strengths s = k r_max^2 and return the best (:class:`StrengthSearch`).

        Parameters
        ----------
        center : (2,) pixels
        size : (w, h) of the frame (r_max is the farthest corner from ``center``)
        strengths : (M,) normalised strengths of the first level; default: STRENGTH_RANGE in
            steps of refine[0]
        refine : steps of the levels: after the first level, each next level tries steps of
            refine[i] within +- refine[i - 1] of the best so far
        top : the score sums the squared votes of this many strongest maxima
        min_votes : smallest maximum considered (default 10)
        point_sets : list of ((N, 2) points, (N, 2) normals) or None
            Several frames of one camera: a strength's score is the sum of its scores over the
            sets (each voted on its own). None: the points of the last :meth:`load`.
        """
        center = np.asarray(center, dtype=np.float64)
        r_max = far_radius(center, size)
        refine = check_refine(refine)
        if strengths is None:
            lo, hi = STRENGTH_RANGE
            strengths = np.arange(lo, hi + 1e-9, refine[0])
        strengths = check_strengths(strengths)
        min_votes = 10 if min_votes is None else min_votes

        def score(level):
            if point_sets is None:
                return np.concatenate([self.score_strengths(center, r_max, level[a:a + CHUNK],
                                                            top, min_votes)
                                       for a in range(0, level.size, CHUNK)])
            total = np.zeros(level.size)
            for pts, nrm in point_sets:
                self.load(pts, nrm)
                for a in range(0, level.size, CHUNK):
                    total[a:a + CHUNK] += self.score_strengths(center, r_max, level[a:a + CHUNK],
                                                               top, min_votes)
            return total

        tried, scores = [], []
        level = strengths
        for i in range(len(refine)):
            level = level[1.0 + level > MIN_FACTOR]    # keep 1 + k r^2 > 0 over the frame
            tried.append(level)
            scores.append(score(level))
            best = float(np.concatenate(tried)[np.argmax(np.concatenate(scores))])
            if i + 1 < len(refine):
                step, span = refine[i + 1], refine[i]
                level = best + np.arange(-span + step, span - step / 2, step)
                level = level[np.abs(level - best) > 1e-12]
        tried = np.concatenate(tried)
        scores = np.concatenate(scores)
        order = np.argsort(tried)
        return StrengthSearch(strengths=tried[order], scores=scores[order],
                              best=float(tried[np.argmax(scores)]), r_max=r_max, center=center)

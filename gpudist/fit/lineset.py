"""LineSet: the points of a set of (distorted) straight lines, resident on an OpenCL device,
and the per-line moments and energies computed from them in one pass (kernels/moments.cl).
"""
import numbers

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from .._checks import as_finite_vector, as_points, choice
from ..cl.engine import Engine
from ..models.radial import RadialModel
from .energy import ENERGY_KINDS, energy_from_cov, line_rms
from .io import MIN_POINTS
from .moments import POINTS_PER_ITEM, WG, _covariances, work_group_size  # noqa: F401

def as_line_list(lines, name="lines"):
    """``lines`` (a sequence of (N_i, 2) arrays) as a list of float64 copies, checked: at
    least one line, each of at least 3 finite points."""
    if isinstance(lines, np.ndarray) and lines.ndim == 3:
        lines = list(lines)
    elif isinstance(lines, np.ndarray):
        raise ValueError(f"{name}: expected a sequence of (N, 2) point arrays (one per line) "
                         f"or an (L, N, 2) array, got an array of shape {lines.shape}"
                         + (" (a single line goes in a list)" if lines.ndim == 2 else ""))
    if isinstance(lines, (str, bytes)) or not hasattr(lines, "__len__"):
        raise TypeError(f"{name}: expected a sequence of (N, 2) point arrays, got "
                        f"{type(lines).__name__}")
    if len(lines) == 0:
        raise ValueError(f"{name}: expected at least one line, got none")
    out = []
    for i, arr in enumerate(lines):
        pts = as_points(arr, name=f"{name}[{i}]")
        if pts.shape[0] < MIN_POINTS:
            raise ValueError(f"{name}[{i}]: expected at least {MIN_POINTS} points on a line, "
                             f"got {pts.shape[0]}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"{name}[{i}]: expected finite coordinates, got NaN or inf")
        pts.flags.writeable = False
        out.append(pts)
    return out


def _scores(scores, n_lines):
    """Per-line scores as a read-only (L,) copy (None stays None)."""
    if scores is None:
        return None
    arr = np.asarray(scores)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise TypeError(f"scores: expected real numbers, one per line, got {arr.dtype}")
    if arr.shape != (n_lines,):
        raise ValueError(f"scores: expected one per line, shape ({n_lines},), got shape "
                         f"{arr.shape}")
    arr = arr.copy()
    arr.flags.writeable = False
    return arr


class LineSet(Engine):
    """Points on straight 3D lines, seen distorted, packed once and kept on the device.

    >>> ls = LineSet([line0, line1, line2])          # doctest: +SKIP
    >>> ls.energy(model, kind="point")               # mean squared distance, pixels^2

    Parameters
    ----------
    lines : sequence of (N_i, 2) float arrays, or a LineSet
        Distorted pixel points (x, y) of each line, at least 3 per line (copied). From a
        LineSet, its ``scores`` and ``detection`` are kept unless given.
    device, profile
        As for :class:`gpudist.cl.Engine`.
    scores : (L,) real array or None
        Optional per-line scores (e.g. the Hough votes of detected lines; larger is stronger).
    detection : object or None
        Optional record of where the lines came from (:func:`gpudist.detect_lines` puts its
        :class:`gpudist.lines.detect.Detection` here: edge points and line indices).

    Attributes
    ----------
    lines : list of (N_i, 2) float64 arrays (read-only)
    points : (N, 2) float64, all points line after line
    offsets : (L + 1,) int64, line l is points[offsets[l]:offsets[l + 1]]
    counts : (L,) int64
    scores : (L,) read-only array or None
    detection : object or None
    """

    def __init__(self, lines, device=None, profile=False, scores=None, detection=None):
        if isinstance(lines, LineSet):
            scores = lines.scores if scores is None else scores
            detection = lines.detection if detection is None else detection
            lines = lines.lines
        self.lines = as_line_list(lines)
        self.scores = _scores(scores, len(self.lines))
        self.detection = detection
        super().__init__(device=device, profile=profile)
        self.require_fp64("the line moments")
        self.counts = np.array([a.shape[0] for a in self.lines], dtype=np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)
        self.points = np.concatenate(self.lines, axis=0)
        self.points.flags.writeable = False
        if self.points.shape[0] >= 2**31:
            raise ValueError(f"lines: expected fewer than 2^31 points, got {self.points.shape[0]}")
        # chunks of at most WG * POINTS_PER_ITEM points, never straddling two lines
        chunk = WG * POINTS_PER_ITEM
        per_line = -(-self.counts // chunk)
        line_of = np.repeat(np.arange(len(self.lines)), per_line)
        self._first_chunk = np.concatenate([[0], np.cumsum(per_line)[:-1]]).astype(np.int64)
        within = np.arange(line_of.size) - self._first_chunk[line_of]
        start = self.offsets[line_of] + within * chunk
        count = np.minimum(chunk, self.offsets[line_of + 1] - start)
        self._chunks = np.stack([line_of, start, count, self.offsets[line_of]],
                                axis=1).astype(np.int32)
        self._pts_buf = self.to_device(self.points)
        self._chunk_buf = self.to_device(self._chunks)
        self._dummy_d = self.to_device(np.zeros(1))
        self._dummy_i = self.to_device(np.zeros(1, dtype=np.int32))
        self._out_bufs = {}
        self._wg_limits = (self.device.local_mem_size, self.device.max_work_group_size)

    def __len__(self):
        return len(self.lines)

    @property
    def n_points(self):
        return int(self.points.shape[0])

    # -- the kernel ---------------------------------------------------------------------------
    def _moments(self, nv, feature, center, inv_scale, k_buf, expo_buf, **defines):
        """Run line_moments; returns per-line covariances (L, nv, nv) of the features."""
        nlane = nv + nv * (nv + 1) // 2
        nchunk = self._chunks.shape[0]
        out = self._out_bufs.get(nlane)
        if out is None:
            out = self._out_bufs[nlane] = (self.empty(nchunk * nlane * 8),
                                          np.empty((nchunk, nlane)))
        buf, host = out
        # a chunk is reduced by one work-group of any size (the kernel strides by WG)
        wg = work_group_size(nlane, *self._wg_limits)
        kernel = self.kernel("moments.cl", "line_moments", NV=nv, FEATURE=feature, WG=wg,
                             **defines)
        self.run(kernel, (nchunk * wg,), (wg,), self._pts_buf, self._chunk_buf,
                 cltypes.make_double2(*center), np.float64(inv_scale), k_buf, expo_buf, buf,
                 label=f"line_moments[{feature}]")
        cl.enqueue_copy(self.queue, host, buf)
        per_line = np.add.reduceat(host, self._first_chunk, axis=0)
        n = self.counts.astype(np.float64)
        return _covariances(n, per_line[:, :nv], per_line[:, nv:], nv)

    def covariances(self, model):
        """Per-line covariance (L, 2, 2) of the corrected points of ``model`` (pixels^2)."""
        if not isinstance(model, RadialModel):
            raise TypeError(f"model: expected a RadialModel, got {type(model).__name__}")
        k_buf = self.to_device(np.ascontiguousarray(model.coeffs, dtype=np.float64))
        return self._moments(2, 0, model.center, 1.0, k_buf, self._dummy_i,
                             NCOEF=model.coeffs.size,
                             MODEL_KIND=0 if model.kind == "polynomial" else 1)

    def basis_covariances(self, center, scale, exponents):
        """Per-line covariance (L, 2 NB, 2 NB) of the basis features of the polynomial form of
        E (kernels/moments.cl, FEATURE 1): points normalised as d = (x - center) / scale,
        v = (r^e d_x for e in exponents, r^e d_y for e in exponents), r = |d|.

        Parameters
        ----------
        center : (2,) float, pixels
        scale : float > 0, pixels per normalised unit
        exponents : (NB,) non-negative ints
        """
        expo = np.asarray(exponents, dtype=np.int32)
        if expo.ndim != 1 or expo.size < 1 or np.any(expo < 0):
            raise ValueError(f"exponents: expected non-negative integers, got {exponents!r}")
        if not (isinstance(scale, numbers.Real) and np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale: expected a positive number, got {scale!r}")
        center = as_finite_vector(center, "center", length=2)
        expo_buf = self.to_device(expo)
        return self._moments(2 * expo.size, 1, center, 1.0 / float(scale), self._dummy_d,
                             expo_buf)

    # -- energies -----------------------------------------------------------------------------
    def energy(self, model, kind="algebraic"):
        """Straightness energy of the corrected points (gpudist.fit.energy).

        Parameters
        ----------
        model : RadialModel
        kind : {"algebraic", "distance", "point"}
            ``"algebraic"``: (1/L) sum_l det S_l (pixels^4); ``"distance"``: (1/L) sum_l
            lambda_min(S_l); ``"point"``: sum of squared point-to-line distances / N (pixels^2).
        """
        choice(kind, "kind", ENERGY_KINDS)
        return energy_from_cov(self.covariances(model), self.counts, kind)

    def energies(self, model):
        """All three energies and the RMS straightness of ``model``, from one kernel pass:
        dict with algebraic, distance, point, rms (sqrt of point, pixels), line_rms (L,)."""
        cov = self.covariances(model)
        out = {k: energy_from_cov(cov, self.counts, k) for k in ENERGY_KINDS}
        out["rms"] = float(np.sqrt(out["point"]))
        out["line_rms"] = line_rms(cov)
        return out

"""LineMoments, the engine of kernels/moments.cl: per-line moments of a LineSet's corrected
points (or of the algebraic step's basis features) and the energies formed from them."""
import numbers
import weakref
from dataclasses import dataclass, field

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from .._checks import as_finite_vector, choice
from ..cl.engine import Engine, reduction_work_group, thread_engine
from ..models.radial import RadialModel
from .energy import ENERGY_KINDS, energy_from_cov, line_rms
from .lineset import LineSet

#: work-group size of the moments kernel (at most) and points per work-item of one chunk
WG = 64
POINTS_PER_ITEM = 32


def work_group_size(nlane, local_mem_bytes, max_work_group=WG):
    """The moments kernel's work-group size: the largest power of two <= WG (and <=
    ``max_work_group``) whose local reduction buffer, NLANE doubles per work-item, fits in
    ``local_mem_bytes`` (many coefficients need 100+ lanes; GPUs offer 32-64 KiB)."""
    return reduction_work_group(nlane, local_mem_bytes, min(WG, max_work_group))


def _covariances(n, sums, prods, nv):
    """Per-line covariance (L, nv, nv) from the shifted sums of the kernel's lanes."""
    mean = sums / n[:, None]
    second = np.empty((n.size, nv, nv))
    lane = 0
    for a in range(nv):
        for b in range(a, nv):
            second[:, a, b] = second[:, b, a] = prods[:, lane] / n
            lane += 1
    return second - mean[:, :, None] * mean[:, None, :]


@dataclass
class _Packed:
    """A LineSet's points and chunk table on one engine's device, and the reused outputs."""
    points: object                  # device buffer (N, 2) float64
    chunks: object                  # device buffer (C, 4) int32: line, start, count, first
    n_chunks: int
    first_chunk: np.ndarray         # (L,) index of each line's first chunk
    outputs: dict = field(default_factory=dict)     # nlane -> (device buffer, host array)


def chunk_table(offsets, chunk=WG * POINTS_PER_ITEM):
    """The kernel's chunks: at most ``chunk`` points each, never straddling two lines.
    Returns ((C, 4) int32 rows (line, start, count, line's first point), (L,) index of each
    line's first chunk)."""
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets)
    per_line = -(-counts // chunk)
    line_of = np.repeat(np.arange(counts.size), per_line)
    first_chunk = np.concatenate([[0], np.cumsum(per_line)[:-1]]).astype(np.int64)
    within = np.arange(line_of.size) - first_chunk[line_of]
    start = offsets[line_of] + within * chunk
    count = np.minimum(chunk, offsets[line_of + 1] - start)
    table = np.stack([line_of, start, count, offsets[line_of]], axis=1).astype(np.int32)
    return table, first_chunk


class LineMoments(Engine):
    """The per-line moments of kernels/moments.cl and the energies formed from them.

    One engine serves any number of :class:`~gpudist.fit.lineset.LineSet`: each is uploaded
    once (on first use, kept while the LineSet lives) and every later call only sends the
    model. :func:`line_moments` gives each thread its own engine per device, reused across
    calls (as kernels are cached per thread).

    >>> eng = line_moments()                                    # doctest: +SKIP
    >>> eng.energy(LineSet(lines), model, kind="point")         # doctest: +SKIP

    Parameters
    ----------
    device, profile
        As for :class:`gpudist.cl.Engine`; the device must compute in float64.
    """

    def __init__(self, device=None, profile=False):
        super().__init__(device=device, profile=profile)
        self.require_fp64("the line moments")
        self._packed = weakref.WeakKeyDictionary()      # LineSet -> _Packed
        self._dummy_d = self.to_device(np.zeros(1))
        self._dummy_i = self.to_device(np.zeros(1, dtype=np.int32))
        self._wg_limits = (self.device.local_mem_size, self.device.max_work_group_size)

    def upload(self, lines):
        """Put LineSet ``lines`` on the device now rather than at its first use (kept while
        ``lines`` lives; a second call does nothing)."""
        self._pack(lines)

    def _pack(self, lines):
        if not isinstance(lines, LineSet):
            raise TypeError(f"lines: expected a LineSet, got {type(lines).__name__}")
        packed = self._packed.get(lines)
        if packed is None:
            table, first = chunk_table(lines.offsets)
            packed = self._packed[lines] = _Packed(self.to_device(lines.points),
                                                   self.to_device(table), table.shape[0],
                                                   first)
        return packed

    def _moments(self, lines, nv, feature, center, inv_scale, k_buf, expo_buf, **defines):
        """Run line_moments; returns per-line covariances (L, nv, nv) of the features."""
        packed = self._pack(lines)
        nlane = nv + nv * (nv + 1) // 2
        out = packed.outputs.get(nlane)
        if out is None:
            out = packed.outputs[nlane] = (self.empty(packed.n_chunks * nlane * 8),
                                           np.empty((packed.n_chunks, nlane)))
        buf, host = out
        # a chunk is reduced by one work-group of any size (the kernel strides by WG)
        wg = work_group_size(nlane, *self._wg_limits)
        kernel = self.kernel("moments.cl", "line_moments", NV=nv, FEATURE=feature, WG=wg,
                             **defines)
        self.run(kernel, (packed.n_chunks * wg,), (wg,), packed.points, packed.chunks,
                 cltypes.make_double2(*center), np.float64(inv_scale), k_buf, expo_buf, buf,
                 label=f"line_moments[{feature}]")
        cl.enqueue_copy(self.queue, host, buf)
        per_line = np.add.reduceat(host, packed.first_chunk, axis=0)
        n = lines.counts.astype(np.float64)
        return _covariances(n, per_line[:, :nv], per_line[:, nv:], nv)

    def covariances(self, lines, model):
        """Per-line covariance (L, 2, 2) of the points of LineSet ``lines`` corrected by
        ``model`` (pixels^2)."""
        if not isinstance(model, RadialModel):
            raise TypeError(f"model: expected a RadialModel, got {type(model).__name__}")
        k_buf = self.to_device(np.ascontiguousarray(model.coeffs, dtype=np.float64))
        return self._moments(lines, 2, 0, model.center, 1.0, k_buf, self._dummy_i,
                             NCOEF=model.coeffs.size,
                             MODEL_KIND=0 if model.kind == "polynomial" else 1)

    def basis_covariances(self, lines, center, scale, exponents):
        """Per-line covariance (L, 2 NB, 2 NB) of the basis features of the polynomial form of
        E (kernels/moments.cl, FEATURE 1): points normalised as d = (x - center) / scale,
        v = (r^e d_x for e in exponents, r^e d_y for e in exponents), r = |d|.

        Parameters
        ----------
        lines : LineSet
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
        return self._moments(lines, 2 * expo.size, 1, center, 1.0 / float(scale),
                             self._dummy_d, self.to_device(expo))

    def energy(self, lines, model, kind="algebraic"):
        """Straightness energy of ``lines`` corrected by ``model`` (gpudist.fit.energy):
        ``"algebraic"`` (1/L) sum_l det S_l (pixels^4), ``"distance"`` (1/L) sum_l
        lambda_min(S_l), ``"point"`` sum of squared point-to-line distances / N (pixels^2)."""
        choice(kind, "kind", ENERGY_KINDS)
        return energy_from_cov(self.covariances(lines, model), lines.counts, kind)

    def energies(self, lines, model):
        """All three energies and the RMS straightness of ``model``, from one kernel pass:
        dict with algebraic, distance, point, rms (sqrt of point, pixels), line_rms (L,)."""
        cov = self.covariances(lines, model)
        out = {k: energy_from_cov(cov, lines.counts, k) for k in ENERGY_KINDS}
        out["rms"] = float(np.sqrt(out["point"]))
        out["line_rms"] = line_rms(cov)
        return out


def line_moments(device=None):
    """The calling thread's :class:`LineMoments` engine for ``device`` (as for
    :class:`gpudist.cl.Engine`; None: ``$GPUDIST_DEVICE`` or the default), created on first
    use and reused by every later call with the same device."""
    return thread_engine(LineMoments, device)

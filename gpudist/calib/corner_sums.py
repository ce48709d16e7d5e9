"""CornerSums, the engine of kernels/corners.cl: the per-corner sums of the chessboard corner
fit (normal equations and costs) on the OpenCL device; the fit itself stays on the host
(:func:`gpudist.calib.corners.refine_corners` with ``sums=CornerSums().bind``)."""
import functools

import numpy as np
import pyopencl as cl
from numpy.polynomial import chebyshev
from scipy.special import erf

from .._checks import choice
from ..cl.engine import Engine, reduction_work_group, round_up, thread_engine
from .corners import as_grey

#: REALs per corner: parameters in, lanes out (kernels/corners.cl)
NPAR, NLANE = 16, 56
#: default layouts and work-group sizes (see bench/bench_corners.py --layouts)
LAYOUT_CPU, WG_CPU, LAYOUT_OTHER, WG_OTHER = "group", 1, "group", 32
PRECISIONS = ("auto", "float64", "float32")
#: "group": a work-group per corner, its work-items sharing the pixels; "item": a work-item
#: per corner, ``wg`` corners per work-group
LAYOUTS = ("group", "item")
_UPPER = np.triu_indices(9)
#: the kernel's erf table: ERF_NINT intervals of ERF_WIDTH from 0, ERF_NCOEF coefficients each
#: (|erf - scipy's| < 2e-15, |erf' - 2 exp(-x^2) / sqrt(pi)| < 3e-13; erf = sign(x) beyond 6)
ERF_NINT, ERF_WIDTH, ERF_NCOEF = 12, 0.5, 13


@functools.lru_cache(maxsize=None)
def erf_table():
    """(ERF_NINT, ERF_NCOEF) float64: per interval k of [0, ERF_NINT ERF_WIDTH), the power
    coefficients (lowest first) in t = x - (k + 1/2) ERF_WIDTH of the Chebyshev interpolant
    of erf at ERF_NCOEF nodes."""
    h = ERF_WIDTH / 2
    deg = ERF_NCOEF - 1
    nodes = np.cos(np.pi * (np.arange(ERF_NCOEF) + 0.5) / ERF_NCOEF)
    rows = []
    for k in range(ERF_NINT):
        cheb = chebyshev.chebfit(nodes, erf((k + 0.5) * ERF_WIDTH + h * nodes), deg)
        rows.append(chebyshev.cheb2poly(cheb) / h ** np.arange(ERF_NCOEF))
    return np.array(rows)


class CornerSums(Engine):
    """Device sums of the corner fit (kernels/corners.cl).

    >>> from gpudist.calib.corners import refine_corners
    >>> from gpudist.calib.render import render_chessboard
    >>> from gpudist.models.camera import CameraModel
    >>> cam = CameraModel([[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]], (), (320, 240))
    >>> view = render_chessboard(cam, (0.2, -0.3, 0.05), (-3.5, -2.5, 14.0), (8, 6), seed=1)
    >>> start = view.corners + 0.4
    >>> fit = refine_corners(view.image, start, (8, 6), sums=CornerSums().bind)
    >>> bool(fit.ok.all()), bool(abs(fit.points - view.corners).max() < 0.1)
    (True, True)

    Parameters
    ----------
    device, profile
        As for :class:`gpudist.cl.Engine`.
    precision : {"auto", "float64", "float32"}
        Maths and sums on the device: "auto" is float64 where the device has cl_khr_fp64,
        else float32 (corners within 1e-4 px of float64's on the views measured, but its
        noisy costs leave some corners unconverged; see tests/test_calib_corner_sums.py).
    layout : {"group", "item"} or None
        A work-group per corner or a work-item per corner (LAYOUTS); default LAYOUT_CPU on CPU
        devices, else LAYOUT_OTHER.
    wg : int or None
        Work-group size (1 or a power of two); default WG_CPU on CPU devices, else WG_OTHER;
        with the "group" layout lowered to fit local memory.
    """

    def __init__(self, device=None, profile=False, precision="auto", layout=None, wg=None):
        super().__init__(device=device, profile=profile)
        choice(precision, "precision", PRECISIONS)
        cpu = self.device_info.kind == "CPU"
        self.layout = choice((LAYOUT_CPU if cpu else LAYOUT_OTHER) if layout is None else layout,
                             "layout", LAYOUTS)
        if precision == "float64":
            self.require_fp64("float64 corner sums")
        self.fp64 = self.has_fp64 if precision == "auto" else precision == "float64"
        self.real = np.float64 if self.fp64 else np.float32
        if wg is not None and (isinstance(wg, bool) or not isinstance(wg, int) or wg < 1
                               or wg & (wg - 1)):
            raise ValueError(f"wg: expected 1 or a power of two, got {wg!r}")
        self._erf = self.to_device(erf_table().astype(self.real))
        wg = min((WG_CPU if cpu else WG_OTHER) if wg is None else wg,
                 self.device.max_work_group_size)
        # local memory of the "group" layout's reduction: NLANE REALs per work-item
        # (reduction_work_group counts 8-byte lanes)
        lanes = 0 if self.layout == "item" else NLANE if self.fp64 else NLANE // 2
        self.wg = reduction_work_group(lanes, self.device.local_mem_size, wg)

    def defines(self):
        """The build options of kernels/corners.cl for this engine (it has no defaults)."""
        return {"REAL_DOUBLE": int(self.fp64), "WG": self.wg,
                "ITEM_PER_CORNER": int(self.layout == "item"), "ERF_NCOEF": ERF_NCOEF,
                "ERF_NINT": ERF_NINT, "ERF_INV_WIDTH": 1 / ERF_WIDTH}

    def _kernel(self, name):
        return self.kernel("corners.cl", name, **self.defines())

    def bind(self, image):
        """The sums over ``image`` ((h, w) real grey levels, sent once as float32): an object
        with the ``normal`` and ``cost`` methods of :class:`gpudist.calib.corners.HostSums`."""
        return _BoundSums(self, image)


class _BoundSums:
    """CornerSums on one image (resident on the device)."""

    def __init__(self, engine, image):
        image = as_grey(image)
        self.engine, self.shape = engine, image.shape
        self.image = engine.to_device(np.ascontiguousarray(image, dtype=np.float32))
        self._capacity, self._par, self._out = 0, None, None

    def _params(self, theta, centre, radius):
        """(N, NPAR) REALs of kernels/corners.cl: offsets from the rounded window centre."""
        base = np.rint(centre)
        p = np.zeros((len(theta), NPAR))
        p[:, 0:2], p[:, 2:4], p[:, 4:11] = base, theta[:, :2] - base, theta[:, 2:9]
        p[:, 11:13], p[:, 13] = centre - base, radius
        return np.ascontiguousarray(p, dtype=self.engine.real)

    def _buffers(self, n):
        """Device buffers for ``n`` corners' parameters and lanes, grown when needed."""
        if n > self._capacity:
            item = np.dtype(self.engine.real).itemsize
            self._par = self.engine.empty(n * NPAR * item)
            self._out = self.engine.empty(n * NLANE * item)
            self._capacity = n
        return self._par, self._out

    def _run(self, name, lanes, theta, centre, radius):
        eng = self.engine
        n = len(theta)
        out = np.empty((n, lanes), dtype=eng.real)
        if n == 0:
            return out.astype(np.float64)
        par, buf = self._buffers(n)
        params = self._params(theta, centre, radius)          # alive until the read below
        cl.enqueue_copy(eng.queue, par, params, is_blocking=False)
        h, w = self.shape
        size = round_up(n, eng.wg) if eng.layout == "item" else n * eng.wg
        eng.run(eng._kernel(name), (size,), (eng.wg,), self.image, np.int32(w), np.int32(h),
                np.int32(n), par, eng._erf, buf)
        cl.enqueue_copy(eng.queue, out, buf)
        return out.astype(np.float64)

    def normal(self, theta, centre, radius):
        """Per corner: H (N, 9, 9), g (N, 9), cost (N,); see HostSums.normal."""
        out = self._run("corner_normal", NLANE, theta, centre, radius)
        H = np.empty((len(out), 9, 9))
        H[:, _UPPER[0], _UPPER[1]] = out[:, :45]
        H[:, _UPPER[1], _UPPER[0]] = out[:, :45]
        return H, out[:, 45:54], out[:, 54]

    def cost(self, theta, centre, radius):
        """Per corner: cost and sum of weights ((N,), (N,)); see HostSums.cost."""
        out = self._run("corner_cost", 2, theta, centre, radius)
        return out[:, 0], out[:, 1]


def corner_sums(device=None):
    """The calling thread's :class:`CornerSums` for ``device`` (as for
    :class:`gpudist.cl.Engine`), created on first use and reused."""
    return thread_engine(CornerSums, device)

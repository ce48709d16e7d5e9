"""Sub-pixel edge points on the OpenCL device (the seed's step 1): grey, Gaussian, gradient,
non-maximum suppression with sub-pixel localisation, hysteresis with automatic thresholds.

The kernels are in kernels/edges.cl; their float64 twins in :mod:`gpudist.reference`.
"""
import math
from dataclasses import dataclass

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from .._checks import choice
from ..cl.engine import Engine, round_up

_PIXEL_TYPES = {np.dtype(np.uint8): "uchar", np.dtype(np.uint16): "ushort",
                np.dtype(np.float32): "float"}
SUBPIXEL = ("parabola", "gaussian")
CHANNEL_ORDERS = ("bgr", "rgb")
#: BT.601 luma weights of R, G, B
_LUMA = (0.299, 0.587, 0.114)
PIX_PER_WI = 4
LX = 64
VX, VY = 32, 4
NBINS = 1024
#: magnitude quantile of the candidates used for the high threshold, and low = LOW_RATIO high
HIGH_QUANTILE = 0.8
LOW_RATIO = 0.4
#: the high threshold is at least this fraction of the largest candidate magnitude
MIN_HIGH_FRACTION = 0.05
#: the high threshold sits this factor below the quantile
QUANTILE_MARGIN = 0.85


def gaussian_weights(sigma):
    """Normalised Gaussian taps exp(-t^2 / (2 sigma^2)), t = -R..R with R = ceil(3 sigma);
    sigma = 0 gives the single tap [1]."""
    if sigma == 0:
        return np.ones(1)
    radius = int(math.ceil(3.0 * sigma))
    t = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-t * t / (2.0 * sigma * sigma))
    return g / g.sum()


def channel_weights(channels, order="bgr"):
    """Grey = sum_c w_c pixel_c: BT.601 luma for 3 channels (the 4th, alpha, weighs 0)."""
    if channels == 1:
        return np.array([1.0, 0.0, 0.0, 0.0])
    r, g, b = _LUMA
    w = [b, g, r] if order == "bgr" else [r, g, b]
    return np.array(w + [0.0])


def auto_thresholds(hist, max_m, quantile=HIGH_QUANTILE, low_ratio=LOW_RATIO):
    """Hysteresis thresholds from the histogram of candidate magnitudes over (0, max_m].

    high is QUANTILE_MARGIN times the ``quantile`` of the candidate magnitudes (the lower edge
    of the bin where the cumulative count reaches it), at least MIN_HIGH_FRACTION max_m;
    low = low_ratio high. The margin keeps a cluster of edges of one contrast (a printed
    pattern, a rendered scene) whole when the quantile falls inside it.
    Returns (low, high); (inf, inf) when there is no candidate.
    """
    hist = np.asarray(hist, dtype=np.float64)
    total = hist.sum()
    if total == 0 or not max_m > 0:
        return math.inf, math.inf
    cdf = np.cumsum(hist) / total
    b = int(np.searchsorted(cdf, quantile, side="left"))
    high = QUANTILE_MARGIN * min(b, hist.size - 1) * max_m / hist.size
    high = max(high, MIN_HIGH_FRACTION * max_m)
    return low_ratio * high, high


@dataclass
class EdgePoints:
    """Edge points of one image.

    Attributes
    ----------
    points : (N, 2) float64
        Sub-pixel positions (x, y), pixels, sorted by pixel (row-major).
    normals : (N, 2) float64
        Unit gradient directions (from dark to bright) at the points.
    magnitude : (N,) float64
        Gradient magnitude (grey levels per pixel, of the blurred image).
    pixel : (N,) int64
        Index y * w + x of the pixel each point was found at.
    size : (w, h)
    low, high : float
        Hysteresis thresholds used.
    sigma : float
        Gaussian smoothing used, pixels.
    """
    points: np.ndarray
    normals: np.ndarray
    magnitude: np.ndarray
    pixel: np.ndarray
    size: tuple
    low: float
    high: float
    sigma: float

    def __len__(self):
        return self.points.shape[0]


class EdgeDetector(Engine):
    """Sub-pixel edge detection on an OpenCL device.

    A vertical step between columns 47 and 48 gives edge points along it, at x = 47.5:

    >>> import numpy as np
    >>> image = np.zeros((64, 96), np.uint8)
    >>> image[:, 48:] = 200
    >>> edges = EdgeDetector(sigma=1.5)(image)           # (h, w[, C]) -> EdgePoints
    >>> float(np.median(edges.points[:, 0])), np.round(edges.normals[0], 3).tolist()
    (47.5, [1.0, 0.0])

    Parameters
    ----------
    sigma : float
        Gaussian smoothing, pixels (0 <= sigma <= 5).
    subpixel : {"parabola", "gaussian"}
        Interpolant through the three magnitudes across the edge: a parabola through the
        magnitudes, or through their logarithms (exact for a Gaussian profile; on box-filtered
        steps the plain parabola is the less biased, see tests/test_edges_subpixel.py).
    channel_order : {"bgr", "rgb"}
        Channel order of 3- and 4-channel images (OpenCV reads BGR).
    border : int or None
        No edge point within ``border`` pixels of the frame; None: the Gaussian radius + 1.
    device, profile
        As :class:`gpudist.cl.Engine`.
    """

    def __init__(self, sigma=1.5, subpixel="parabola", channel_order="bgr", border=None,
                 device=None, profile=False):
        try:
            sigma = float(sigma)
        except (TypeError, ValueError):
            raise TypeError(f"sigma: expected a number, got {sigma!r}") from None
        if not 0.0 <= sigma <= 5.0:
            raise ValueError(f"sigma: expected 0 <= sigma <= 5 pixels, got {sigma}")
        self.sigma = sigma
        self.subpixel = choice(subpixel, "subpixel", SUBPIXEL)
        self.channel_order = choice(channel_order, "channel_order", CHANNEL_ORDERS)
        self.weights = gaussian_weights(sigma)
        self.radius = self.weights.size // 2
        if border is not None and (isinstance(border, bool) or not isinstance(border, int)
                                   or border < 1):
            raise ValueError(f"border: expected an integer >= 1 or None, got {border!r}")
        self.border = self.radius + 1 if border is None else border
        super().__init__(device=device, profile=profile)
        self._g_buf = self.to_device(self.weights.astype(np.float32))
        self._bufs = {}
        self._capacity = 1 << 16

    # -- input --------------------------------------------------------------------------------
    @staticmethod
    def check_image(image):
        """``image`` as a C-contiguous array and its channel count; TypeError/ValueError naming
        what is wrong."""
        if not isinstance(image, np.ndarray):
            raise TypeError(f"image: expected a numpy array, got {type(image).__name__}")
        if image.dtype not in _PIXEL_TYPES:
            raise TypeError(f"image: expected dtype uint8, uint16 or float32, got {image.dtype}")
        if image.ndim == 2:
            channels = 1
        elif image.ndim == 3 and image.shape[2] in (1, 3, 4):
            channels = image.shape[2]
        else:
            raise ValueError(f"image: expected shape (h, w) or (h, w, C) with C in 1, 3, 4, got "
                             f"{image.shape}")
        h, w = image.shape[:2]
        if w < 8 or h < 8:
            raise ValueError(f"image: expected at least 8x8 pixels, got {w}x{h}")
        if image.dtype == np.float32 and not np.isfinite(image).all():
            raise ValueError("image: expected finite pixel values, got NaN or inf")
        return np.ascontiguousarray(image), channels

    def _buffers(self, w, h):
        bufs = self._bufs.get((w, h))
        if bufs is None:
            n = w * h
            bufs = {"tmp": self.empty(4 * n), "blur": self.empty(4 * n),
                    "grad": self.empty(8 * n), "mag": self.empty(4 * n),
                    "cand": self.empty(4 * n), "state": self.empty(n),
                    "max": self.empty(4), "hist": self.empty(4 * NBINS), "flag": self.empty(8),
                    "count": self.empty(4)}
            # one image size resident at a time; the source and point buffers only grow
            self._bufs = {k: v for k, v in self._bufs.items() if k in ("src", "points")}
            self._bufs[(w, h)] = bufs
        return bufs

    def _grown(self, key, nbytes, make):
        """The buffer(s) under ``key``, replaced by ``make()`` when smaller than ``nbytes``."""
        held = self._bufs.get(key)
        if held is None or held[0] < nbytes:
            held = self._bufs[key] = (nbytes, make())
        return held[1]

    def _point_buffers(self, capacity):
        return self._grown("points", capacity, lambda: (
            self.empty(16 * capacity), self.empty(4 * capacity), self.empty(4 * capacity)))

    # -- stages -------------------------------------------------------------------------------
    def smooth(self, image, channels=None):
        """Enqueue grey conversion and Gaussian smoothing; returns the (w, h) and the device
        buffers (the blurred image is ``bufs["blur"]``)."""
        if channels is None:
            image, channels = self.check_image(image)
        h, w = image.shape[:2]
        bufs = self._buffers(w, h)
        src = self._src_buffer(image)
        ptype = _PIXEL_TYPES[image.dtype]
        cw = channel_weights(channels, self.channel_order).astype(np.float32)
        # the radius is structure (the taps' trip count), like a model's number of coefficients
        kh = self.kernel("edges.cl", "grey_blur_h", PIXEL_T=ptype, CHANNELS=channels,
                         RADIUS=self.radius, PIX_PER_WI=PIX_PER_WI, LX=LX)
        kv = self.kernel("edges.cl", "blur_v", RADIUS=self.radius, PIX_PER_WI=PIX_PER_WI,
                         VX=VX, VY=VY)
        wi, hi = np.int32(w), np.int32(h)
        self.run(kh, (round_up(-(-w // PIX_PER_WI), LX), h), (LX, 1), src, wi, hi,
                 cltypes.make_float4(*cw), self._g_buf, bufs["tmp"], label="grey_blur_h")
        self.run(kv, (round_up(w, VX), round_up(-(-h // PIX_PER_WI), VY)), (VX, VY),
                 bufs["tmp"], wi, hi, self._g_buf, bufs["blur"], label="blur_v")
        return (w, h), bufs

    def _src_buffer(self, image):
        buf = self._grown("src", image.nbytes, lambda: self.empty(image.nbytes))
        cl.enqueue_copy(self.queue, buf, image)
        return buf

    def candidates(self, image):
        """Enqueue smoothing, gradient and non-maximum suppression; returns (w, h), buffers and
        the largest candidate magnitude."""
        image, channels = self.check_image(image)
        (w, h), bufs = self.smooth(image, channels)
        kg = self.kernel("edges.cl", "gradient", PIX_PER_WI=PIX_PER_WI)
        kn = self.kernel("edges.cl", "nms", PIX_PER_WI=PIX_PER_WI)
        wi, hi = np.int32(w), np.int32(h)
        gsize = (round_up(-(-w // PIX_PER_WI), 16), round_up(h, 4))
        self.run(kg, gsize, (16, 4), bufs["blur"], wi, hi, bufs["grad"], bufs["mag"],
                 label="gradient")
        cl.enqueue_fill_buffer(self.queue, bufs["max"], np.uint32(0), 0, 4)
        self.run(kn, gsize, (16, 4), bufs["grad"], bufs["mag"], wi, hi, np.int32(self.border),
                 bufs["cand"], bufs["max"], label="nms")
        max_bits = np.empty(1, np.uint32)
        cl.enqueue_copy(self.queue, max_bits, bufs["max"])
        return (w, h), bufs, float(max_bits.view(np.float32)[0])

    def histogram(self, bufs, n, max_m):
        """Histogram (NBINS,) of the candidate magnitudes over (0, max_m]."""
        kh = self.kernel("edges.cl", "mag_histogram", NBINS=NBINS)
        cl.enqueue_fill_buffer(self.queue, bufs["hist"], np.uint32(0), 0, 4 * NBINS)
        groups = max(1, min(64, n // (256 * 64)))
        self.run(kh, (256 * groups,), (256,), bufs["cand"], np.int32(n), np.float32(max_m),
                 bufs["hist"], label="mag_histogram")
        hist = np.empty(NBINS, np.uint32)
        cl.enqueue_copy(self.queue, hist, bufs["hist"])
        return hist

    def hysteresis(self, bufs, w, h, low, high):
        """Classify the candidates and grow the strong set on the device; returns the number
        of sweeps."""
        n = w * h
        kc = self.kernel("edges.cl", "hyst_classify")
        ks = self.kernel("edges.cl", "hyst_sweep")
        self.run(kc, (round_up(n, 256),), (256,), bufs["cand"], np.int32(n), np.float32(low),
                 np.float32(high), bufs["state"], label="hyst_classify")
        # sweeps in turn: rows, columns, rows reversed, columns reversed, ...; each sweep has its
        # own change flag, read after every two. One sweep that changed nothing proves the
        # closure (it tested every weak pixel against its 8 neighbours); w + h sweeps bound
        # any chain.
        order = ((0, 0), (1, 0), (0, 1), (1, 1))
        flags = np.empty(2, np.int32)
        sweeps = 0
        while True:
            cl.enqueue_fill_buffer(self.queue, bufs["flag"], np.int32(0), 0, 8)
            for slot in range(2):
                d, rev = order[sweeps % 4]
                self.run(ks, (h if d == 0 else w,), None, bufs["state"], np.int32(w),
                         np.int32(h), np.int32(d), np.int32(rev), bufs["flag"],
                         np.int32(slot), label="hyst_sweep")
                sweeps += 1
            cl.enqueue_copy(self.queue, flags, bufs["flag"])
            if flags.min() == 0 or sweeps > w + h:
                return sweeps

    def collect(self, bufs, w, h):
        """Compact the strong pixels into (pts (N, 4) float32, mag, pixel index), sorted by
        pixel index."""
        kc = self.kernel("edges.cl", "collect_edges", PIX_PER_WI=PIX_PER_WI,
                         SUBPIX=int(self.subpixel == "gaussian"))
        count = np.empty(1, np.uint32)
        while True:
            cap = self._capacity
            pts_b, mag_b, idx_b = self._point_buffers(cap)
            cl.enqueue_fill_buffer(self.queue, bufs["count"], np.uint32(0), 0, 4)
            self.run(kc, (round_up(-(-w // PIX_PER_WI), 16), round_up(h, 4)), (16, 4),
                     bufs["state"], bufs["grad"], bufs["mag"], np.int32(w), np.int32(h),
                     np.uint32(cap), pts_b, mag_b, idx_b, bufs["count"], label="collect_edges")
            cl.enqueue_copy(self.queue, count, bufs["count"])
            n = int(count[0])
            if n <= cap:
                break
            self._capacity = round_up(n, 1 << 16)
        pts = np.empty((n, 4), np.float32)
        mag = np.empty(n, np.float32)
        idx = np.empty(n, np.int32)
        if n:
            cl.enqueue_copy(self.queue, pts, pts_b)
            cl.enqueue_copy(self.queue, mag, mag_b)
            cl.enqueue_copy(self.queue, idx, idx_b)
        order = np.argsort(idx, kind="stable")
        return pts[order], mag[order], idx[order]

    def __call__(self, image, low=None, high=None, quantile=HIGH_QUANTILE, low_ratio=LOW_RATIO):
        """Edge points of ``image``.

        Parameters
        ----------
        image : (h, w) or (h, w, C) uint8, uint16 or float32, C in {1, 3, 4}
        low, high : float or None
            Hysteresis thresholds on the gradient magnitude (grey levels per pixel); None: from
            the candidates' magnitude distribution (:func:`auto_thresholds` with ``quantile``
            and ``low_ratio``). Given alone, ``high`` sets low = low_ratio high and ``low``
            sets high = low / low_ratio.

        Returns
        -------
        EdgePoints
        """
        for name, v in (("low", low), ("high", high)):
            if v is not None and not (isinstance(v, (int, float, np.floating, np.integer))
                                      and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive finite threshold or None, "
                                 f"got {v!r}")
        if not 0.0 < quantile < 1.0:
            raise ValueError(f"quantile: expected 0 < quantile < 1, got {quantile!r}")
        if not 0.0 < low_ratio <= 1.0:
            raise ValueError(f"low_ratio: expected 0 < low_ratio <= 1, got {low_ratio!r}")
        (w, h), bufs, max_m = self.candidates(image)
        if low is None and high is None:
            hist = self.histogram(bufs, w * h, max_m) if max_m > 0 else np.zeros(NBINS)
            low, high = auto_thresholds(hist, max_m, quantile, low_ratio)
        elif high is None:
            high = low / low_ratio
        elif low is None:
            low = low_ratio * high
        if low > high:
            raise ValueError(f"low, high: expected low <= high, got {low} > {high}")
        if math.isfinite(high):
            self.hysteresis(bufs, w, h, low, high)
            pts, mag, idx = self.collect(bufs, w, h)
        else:
            pts, mag, idx = np.empty((0, 4), np.float32), np.empty(0), np.empty(0, np.int32)
        pts = pts.astype(np.float64)
        return EdgePoints(points=pts[:, :2].copy(), normals=pts[:, 2:].copy(),
                          magnitude=mag.astype(np.float64), pixel=idx.astype(np.int64),
                          size=(w, h), low=float(low), high=float(high), sigma=self.sigma)

    # -- intermediate images (tests, debugging) ------------------------------------------------
    def download(self, bufs, name, w, h):
        """Host copy of device image ``name`` ("blur", "mag", "cand", "grad", "state")."""
        shape, dtype = {"grad": ((h, w, 2), np.float32), "state": ((h, w), np.uint8)}.get(
            name, ((h, w), np.float32))
        out = np.empty(shape, dtype)
        cl.enqueue_copy(self.queue, out, bufs[name])
        return out

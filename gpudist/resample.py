"""FrameResampler: resample whole frames (interleaved channels) through a DistortionMap on the
device (kernels/remap.cl): nearest, linear or Keys cubic, constant border.
"""
import numbers
import threading

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from ._checks import choice
from .cl.engine import Engine, round_up

INTERPOLATIONS = ("nearest", "linear", "cubic")
_INTERP_CODE = {"nearest": 0, "linear": 1, "cubic": 2}
_PIXEL_TYPES = {np.dtype(np.uint8): "uchar", np.dtype(np.uint16): "ushort",
                np.dtype(np.float32): "float"}
_CHANNELS = (1, 3, 4)
#: fixed-point bits of the 8-bit linear path's weights (2^-15: 0.02 grey levels at most)
WEIGHT_BITS = 15
#: output pixels per work-item of the grey 8-bit linear and of the nearest (remap_generic)
#: kernels, and the work-group width of all (tuned on PoCL with bench/bench_undistort.py);
#: remap_taps (linear of 16-bit and float frames, and cubic) takes one pixel per work-item
PIX_PER_WI_U8 = 1
PIX_PER_WI = 4
#: output pixels per work-item of remap_u8_block (8-bit linear, 3 and 4 channels)
U8_BLOCK = 4
_U8_BLOCK_DEFINES = {"PIXEL_T": "uchar", "IS_FLOAT": 0, "INTERP": 1, "U8_BLOCK": U8_BLOCK}
LOCAL_X = 64


def check_fill(fill):
    """``fill`` as a tuple of 1, 3 or 4 floats (one per channel, or one for all)."""
    vals = fill if isinstance(fill, (list, tuple, np.ndarray)) else [fill]
    if np.ndim(vals) != 1 or not all(isinstance(v, numbers.Real) and not isinstance(
            v, (bool, np.bool_)) for v in vals):
        raise TypeError(f"fill: expected a number or a sequence of 1, 3 or 4 numbers, got "
                        f"{fill!r}")
    big = float(np.finfo(np.float32).max)
    if len(vals) not in (1, 3, 4) or not all(abs(float(v)) <= big for v in vals):
        raise ValueError(f"fill: expected 1, 3 or 4 finite float32 numbers, got {fill!r}")
    return tuple(float(v) for v in vals)



class FrameResampler(Engine):
    """Resample frames of the map's source size through a :class:`~gpudist.maps.DistortionMap`.

    >>> import numpy as np
    >>> from gpudist import RadialModel
    >>> from gpudist.maps import DistortionMap
    >>> dmap = DistortionMap(RadialModel((159.5, 119.5), [1, 0, 2e-6]), (320, 240))
    >>> out = FrameResampler(dmap, "linear")(np.zeros((240, 320, 3), np.uint8))
    >>> out.shape, out.dtype                # the frame's shape and dtype
    ((240, 320, 3), dtype('uint8'))

    Parameters
    ----------
    distortion_map : DistortionMap
        The map; the resampler works on its queue (what it enqueued comes first).
    interpolation : {"nearest", "linear", "cubic"}
        Resampling; cubic is Keys' cubic convolution with a = -0.5.
    fill : float or sequence of floats
        Value of output pixels whose source is invalid or outside the frame (one per channel,
        or one for all).

    Calls from several threads are served one at a time.
    """

    def __init__(self, distortion_map, interpolation="linear", fill=0):
        super().__init__(like=distortion_map)
        self.distortion_map = distortion_map
        self.size, self.out_size = distortion_map.size, distortion_map.out_size
        self.interpolation = choice(interpolation, "interpolation", INTERPOLATIONS)
        self.fill = check_fill(fill)
        self._packed_bufs = None
        self._taps_bufs = {}
        self._frame_bufs = {}
        self._remap_setup = {}
        self._call_lock = threading.Lock()    # one frame at a time: shared kernel arguments
        #: the kernel reads and writes the host arrays in place (host-unified memory: CPUs)
        self.zero_copy = bool(self.device.host_unified_memory)

    def _fill_for(self, channels, dtype):
        vals = self.fill * channels if len(self.fill) == 1 else self.fill
        if len(vals) != channels:
            want = "1 value" if channels == 1 else f"1 or {channels} values"
            raise ValueError(f"fill: expected {want} for {channels}-channel frames, got "
                             f"{len(vals)}")
        vals = list(vals[:channels]) + [0.0] * (4 - channels)
        if dtype.kind == "u":
            top = np.iinfo(dtype).max
            if any(v < 0 or v > top for v in vals):
                raise ValueError(f"fill: expected values in [0, {top}] for {dtype} frames, "
                                 f"got {self.fill}")
        return vals

    def _packed_map(self):
        """The fixed-point form of the map for the 8-bit linear path (block offsets and
        weights, kernels/remap.cl pack_map), built on first use."""
        if self._packed_bufs is None:
            w, h = self.out_size
            n = w * h
            self._packed_bufs = (self.empty(n * 4), self.empty(n * 8))
            kernel = self.kernel("remap.cl", "pack_map", WEIGHT_BITS=WEIGHT_BITS)
            self.run(kernel, (round_up(n, 256),), (256,), self.distortion_map.buffer, *self._packed_bufs,
                     np.int32(n), np.int32(self.size[0]), np.int32(self.size[1]),
                     label="pack_map")
        return self._packed_bufs

    def _packed_taps(self, channels, weights=False):
        """remap_taps's per-pixel footprint offsets and fractions for ``channels``-channel
        frames (kernels/remap.cl pack_taps), or with ``weights`` remap_u8_block's offsets and
        15-bit weights (pack_weights), built on first use."""
        bufs = self._taps_bufs.get((channels, weights))
        if bufs is None:
            w, h = self.out_size
            n = w * h
            bufs = self._taps_bufs[channels, weights] = (self.empty(n * 4), self.empty(n * 8))
            name = "pack_weights" if weights else "pack_taps"
            defines = dict(CHANNELS=channels, INTERP=_INTERP_CODE[self.interpolation])
            defines.update(_U8_BLOCK_DEFINES if weights else {})
            kernel = self.kernel("remap.cl", name, **defines)
            self.run(kernel, (round_up(n, 256),), (256,), self.distortion_map.buffer, *bufs,
                     np.int32(n), np.int32(self.size[0]), np.int32(self.size[1]), label=name)
        return bufs

    # -- frames -------------------------------------------------------------------------------
    def check_frame(self, frame):
        """``frame`` as a C-contiguous array the engine takes, with its channel count; raises
        TypeError/ValueError naming what is wrong."""
        if not isinstance(frame, np.ndarray):
            raise TypeError(f"frame: expected a numpy array, got {type(frame).__name__}")
        if frame.dtype not in _PIXEL_TYPES:
            raise TypeError(f"frame: expected dtype uint8, uint16 or float32, got {frame.dtype}")
        w, h = self.size
        if frame.ndim == 2:
            channels = 1
        elif frame.ndim == 3 and frame.shape[2] in _CHANNELS:
            channels = frame.shape[2]
        else:
            raise ValueError(f"frame: expected shape ({h}, {w}) or ({h}, {w}, C) with C in 1, 3, "
                             f"4, got {frame.shape}")
        if frame.shape[:2] != (h, w):
            raise ValueError(f"frame: expected size {w}x{h} (the engine's size), got "
                             f"{frame.shape[1]}x{frame.shape[0]}")
        return np.ascontiguousarray(frame), channels

    def _kernel_for(self, dtype, channels):
        """(kernel, index of its output argument, pixels per work-item) for frames of
        ``dtype`` and ``channels``, made once per kind of frame. The kernel object is this
        engine's own, every argument but the frame and the output set on it once: PoCL takes
        about 30 us to set each scalar argument, 0.15 ms a call."""
        key = (dtype, channels)
        found = self._remap_setup.get(key)
        if found is not None:
            return found
        fill = self._fill_for(channels, dtype)
        if dtype == np.uint8 and self.interpolation == "linear" and channels == 1:
            # grey 8-bit linear: the fixed-point kernel (one byte per tap, integer weights)
            # beats remap_taps's float lanes there (PoCL, 1080p, CPU time: 0.9x cv2.remap
            # against 1.2x); with 3 or 4 channels remap_u8_block is the faster
            name, per_item, map_bufs = "remap_u8_linear", PIX_PER_WI_U8, self._packed_map()
            defines = dict(CHANNELS=channels, WEIGHT_BITS=WEIGHT_BITS, PIX_PER_WI=per_item)
            fill = cltypes.make_int4(*(int(round(v)) for v in fill))
        elif dtype == np.uint8 and self.interpolation == "linear":
            # RGB and RGBA 8-bit linear: U8_BLOCK pixels per work-item, 15-bit weights from the
            # exact fractions, 16-bit lanes (PoCL, 1080p and 4K RGB: 0.72-0.74 of remap_taps's
            # kernel time)
            name, per_item = "remap_u8_block", U8_BLOCK
            map_bufs = (self.distortion_map.buffer,) + self._packed_taps(channels, True)
            defines = dict(CHANNELS=channels, **_U8_BLOCK_DEFINES)
            fill = cltypes.make_float4(*fill)
        else:
            # nearest: remap_generic, PIX_PER_WI pixels per work-item; linear and cubic:
            # remap_taps, one
            name, per_item = ("remap_generic", PIX_PER_WI) if self.interpolation == "nearest" \
                else ("remap_taps", 1)
            defines = dict(CHANNELS=channels, PIXEL_T=_PIXEL_TYPES[dtype],
                           IS_FLOAT=int(dtype == np.float32),
                           INTERP=_INTERP_CODE[self.interpolation], PIX_PER_WI=per_item)
            map_bufs = (self.distortion_map.buffer,) + (
                self._packed_taps(channels) if name == "remap_taps" else ())
            fill = cltypes.make_float4(*fill)
        kernel = cl.Kernel(self.program("remap.cl", **defines), name)
        (w, h), (wo, ho) = self.size, self.out_size
        args = (None, np.int32(w), np.int32(h), *map_bufs, None, np.int32(wo), np.int32(ho),
                fill)
        for index, arg in enumerate(args):
            if arg is not None:
                kernel.set_arg(index, arg)
        found = self._remap_setup[key] = (kernel, 3 + len(map_bufs), per_item)
        return found

    def _buffers_for(self, dtype, channels):
        key = (dtype, channels)
        bufs = self._frame_bufs.get(key)
        if bufs is None:
            w, h = self.size
            wo, ho = self.out_size
            item = dtype.itemsize * channels
            bufs = self._frame_bufs[key] = (self.empty(w * h * item), self.empty(wo * ho * item))
        return bufs

    def __call__(self, frame, out=None):
        """Undistort one frame.

        Parameters
        ----------
        frame : (h, w) or (h, w, C) uint8, uint16 or float32, C in {1, 3, 4}
        out : array like the result, optional
            Written in place when given.

        Returns
        -------
        (h, w[, C]) array of the input's dtype and channels.

        Calls from several threads are served one at a time.
        """
        frame, channels = self.check_frame(frame)
        wo, ho = self.out_size
        shape = (ho, wo) if frame.ndim == 2 else (ho, wo, channels)
        if out is None:
            out = np.empty(shape, dtype=frame.dtype)
        elif not (isinstance(out, np.ndarray) and out.shape == shape and out.dtype == frame.dtype
                  and out.flags.c_contiguous and out.flags.writeable):
            if isinstance(out, np.ndarray):
                got = " ".join([f"{out.shape} {out.dtype}"]
                               + ["not C-contiguous"] * (not out.flags.c_contiguous)
                               + ["read-only"] * (not out.flags.writeable))
            else:
                got = type(out).__name__
            raise ValueError(f"out: expected a writeable C-contiguous {shape} {frame.dtype} "
                             f"array, got {got}")
        elif np.shares_memory(out, frame):
            raise ValueError("out: expected an array apart from the frame (resampling reads "
                             "the frame while it writes out), got one sharing its memory")
        with self._call_lock:
            return self._resample(frame, channels, out)

    def _resample(self, frame, channels, out):
        """Run the resampling kernel on one checked frame into ``out`` (under the call lock:
        the kernel's arguments and the staging buffers are shared by every call)."""
        kernel, dst_arg, per_item = self._kernel_for(frame.dtype, channels)
        gsize = (round_up(-(-self.out_size[0] // per_item), LOCAL_X), self.out_size[1])
        if self.zero_copy:
            # host-unified device (PoCL on the CPU): the kernel reads the frame and writes the
            # result where they are, no staging copies
            mf = cl.mem_flags
            src_buf = cl.Buffer(self.context, mf.READ_ONLY | mf.USE_HOST_PTR, hostbuf=frame)
            dst_buf = cl.Buffer(self.context, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=out)
        else:
            src_buf, dst_buf = self._buffers_for(frame.dtype, channels)
            cl.enqueue_copy(self.queue, src_buf, frame)
        kernel.set_arg(0, src_buf)
        kernel.set_arg(dst_arg, dst_buf)
        self.run(kernel, gsize, (LOCAL_X, 1), label="remap")
        if self.zero_copy:
            mapped, _ = cl.enqueue_map_buffer(self.queue, dst_buf, cl.map_flags.READ, 0,
                                              out.shape, out.dtype, is_blocking=True)
            mapped.base.release(self.queue)   # the blocking map waited for the kernel
        else:
            cl.enqueue_copy(self.queue, out, dst_buf)
        return out

"""Undistorter: build the map of a distortion model once on the device, resample frames with it.

Data flows one way: model -> map (device, once) -> frames (device, many). The map holds, for
every output pixel, its distorted source point: ``map[y, x] = (x_src, y_src)``, NaN where the
model has no source (docs/conventions.md).
"""
import numbers
import threading

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from ._checks import as_size, choice
from .cl.engine import Engine, round_up
from .framing import OUTPUT_MODES, output_grid
from .maps.camera import build_camera_map, camera_grid
from .maps.fisheye import build_fisheye_map
from .maps.lensfun import build_lensfun_map
from .maps.radial import build_radial_map
from .models.camera import CameraModel
from .models.checks import check_evaluable, check_model_size
from .models.fisheye import FisheyeModel
from .models.lensfun import LensfunModel
from .models.pinhole import PinholeModel, as_projection, as_rotation
from .models.radial import RadialModel

INTERPOLATIONS = ("nearest", "linear", "cubic")
_INTERP_CODE = {"nearest": 0, "linear": 1, "cubic": 2}
_PIXEL_TYPES = {np.dtype(np.uint8): "uchar", np.dtype(np.uint16): "ushort",
                np.dtype(np.float32): "float"}
_CHANNELS = (1, 3, 4)
#: fixed-point bits of the 8-bit linear path's weights (2^-15: 0.02 grey levels at most)
WEIGHT_BITS = 15
#: output pixels per work-item of the 8-bit linear and of the generic resampling kernels, and
#: their work-group width (tuned on PoCL with bench/bench_undistort.py)
PIX_PER_WI_U8 = 1
PIX_PER_WI = 4
LOCAL_X = 64
#: largest frame: element indices (pixels x 4 channels) stay below 2^31 in the kernels
MAX_PIXELS = (2**31 - 1) // 4


def _map_builders():
    """Model type -> function(undistorter, origin, step) that fills ``_map_buf``."""
    return {RadialModel: build_radial_map, CameraModel: build_camera_map,
            FisheyeModel: _build_fisheye_map, LensfunModel: _build_lensfun_map}


def _grid_builders():
    """Model type -> function(undistorter) returning its (origin, step), for the models that
    frame their output themselves; the others use :func:`gpudist.framing.output_grid`."""
    return {PinholeModel: camera_grid}


def _build_fisheye_map(u, origin, step):
    """The fisheye camera's closed-form map (gpudist.maps.fisheye)."""
    build_fisheye_map(u, u._map_buf, u.model, u.new_camera_matrix, u.R, u.out_size)


def _build_lensfun_map(u, origin, step):
    """lensfun's closed-form map (gpudist.maps.lensfun)."""
    build_lensfun_map(u, u._map_buf, u.model, origin, step, u.out_size)


class Undistorter(Engine):
    """Undistort frames of one size through a distortion model, on an OpenCL device.

    >>> u = Undistorter(RadialModel((960, 540), [1, 0, 2e-8]), size=(1920, 1080))  # doctest: +SKIP
    >>> out = u(frame)                      # (1080, 1920, 3) uint8 -> same shape and dtype

    Parameters
    ----------
    model : RadialModel, CameraModel, FisheyeModel or LensfunModel
        The distortion model; its inverse (radial) or forward model (cameras) is evaluated per
        output pixel, once.
    size : (w, h)
        Size of the input frames, pixels.
    interpolation : {"nearest", "linear", "cubic"}
        Resampling; cubic is Keys' cubic convolution with a = -0.5.
    fill : float or sequence of floats
        Value of output pixels whose source is invalid or outside the frame (one per channel,
        or one for all).
    output : {"same", "fit", "crop"}
        Output grid (framing): the input grid (``"same"``, the default here, as OpenCV's
        ``undistort``; the command line's default is ``crop``), scaled to show the whole
        source, or the largest scale at which every output pixel has a source (see
        :func:`gpudist.framing.output_grid`).
    device : str, DeviceInfo or None
        OpenCL device (see :func:`gpudist.cl.choose_device`).
    new_camera_matrix : (3, 3) or None
        CameraModel/FisheyeModel: the camera matrix of the output (e.g.
        ``model.optimal_new_camera_matrix(alpha)``), in place of the ``output`` mode's.
    R : (3, 3) rotation or (3,) rotation vector, or None
        CameraModel/FisheyeModel: the rectification (OpenCV's R: output rays are R times the
        camera's rays).
    P : (3, 3) or (3, 4), or None
        CameraModel/FisheyeModel: the new projection (OpenCV's P or newCameraMatrix; its left
        3x3 block), in place of ``new_camera_matrix``.
    out_size : (w, h) or None
        Size of the output; ``size`` when None.

    Attributes
    ----------
    map : (h, w, 2) float32
        Source (x, y) of every output pixel, NaN where invalid.
    valid : (h, w) bool
        Where the map has a source.
    origin, step
        Output pixel p shows the undistorted point origin + step * p.
    new_camera_matrix : (3, 3) or None
        CameraModel: the output's camera matrix (output pixel p shows the normalised point
        N^-1 p; origin, step describe it on the ideal pixels K x).
    """

    def __init__(self, model, size, interpolation="linear", fill=0, output="same", device=None,
                 profile=False, new_camera_matrix=None, R=None, P=None, out_size=None):
        builders = _map_builders()
        builder = next((b for t, b in builders.items() if isinstance(model, t)), None)
        if builder is None:
            names = ", ".join(t.__name__ for t in builders)
            raise TypeError(f"model: expected one of {names}, got {type(model).__name__}")
        self.size = self._check_size(size, "size")
        self.out_size = self.size if out_size is None else self._check_size(out_size,
                                                                            "out_size")
        self.R, self.P = as_rotation(R), as_projection(P)
        self._interpolation = choice(interpolation, "interpolation", INTERPOLATIONS)
        self._output = choice(output, "output", OUTPUT_MODES)
        self._fill = self._check_fill(fill)
        check_model_size(model, self.size)
        check_evaluable(model, self.size)
        super().__init__(device=device, profile=profile)
        self.require_fp64("the distortion map")
        for name, (w, h) in (("size", self.size), ("out_size", self.out_size)):
            if w * h * 16 > self.device.max_mem_alloc_size:
                raise ValueError(f"{name}: {w}x{h} needs buffers of {w * h * 16} bytes, more "
                                 f"than the device allocates at once "
                                 f"({self.device.max_mem_alloc_size})")
        self.model = model
        self._given_matrix = new_camera_matrix
        self.new_camera_matrix = None
        self.origin, self.step = self._output_grid()
        w, h = self.out_size
        self._map_buf = self.empty(w * h * 8)
        builder(self, self.origin, self.step)
        self._packed_bufs = None
        self._map_host = None
        self._frame_bufs = {}
        self._remap_setup = {}
        self._call_lock = threading.Lock()    # one frame at a time: shared kernel arguments
        self._zero_copy = bool(self.device.host_unified_memory)

    # -- set-up (fixed at construction: the kernels and the map are built from it) ----------
    interpolation = property(lambda self: self._interpolation, doc="The resampling.")
    output = property(lambda self: self._output, doc="The output mode.")
    fill = property(lambda self: self._fill, doc="The fill value(s), a tuple of floats.")

    @staticmethod
    def _check_size(size, name):
        size = as_size(size, name)
        if min(size) < 2 or size[0] * size[1] > MAX_PIXELS:
            raise ValueError(f"{name}: expected at least 2x2 and at most {MAX_PIXELS} pixels "
                             f"(32-bit element indices), got {size[0]}x{size[1]}")
        return size

    def _output_grid(self):
        grid = next((g for t, g in _grid_builders().items() if isinstance(self.model, t)), None)
        if grid is not None:
            return grid(self)
        for name, value in (("new_camera_matrix", self._given_matrix), ("R", self.R),
                            ("P", self.P)):
            if value is not None:
                raise ValueError(f"{name}: expected None for a {type(self.model).__name__} "
                                 f"(a CameraModel/FisheyeModel option), got a matrix")
        return output_grid(self.model, self.size, self.output, self.out_size)

    @staticmethod
    def _check_fill(fill):
        vals = fill if isinstance(fill, (list, tuple, np.ndarray)) else [fill]
        if np.ndim(vals) != 1 or not all(isinstance(v, numbers.Real) and not isinstance(
                v, (bool, np.bool_)) for v in vals):
            raise TypeError(f"fill: expected a number or a sequence of 1, 3 or 4 numbers, got "
                            f"{fill!r}")
        big = float(np.finfo(np.float32).max)
        if len(vals) not in (1, 3, 4) or not all(abs(float(v)) <= big for v in vals):
            raise ValueError(f"fill: expected 1, 3 or 4 finite float32 numbers, got {fill!r}")
        return tuple(float(v) for v in vals)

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

    # -- the map ----------------------------------------------------------------------------
    @property
    def map(self):
        if self._map_host is None:
            w, h = self.out_size
            host = np.empty((h, w, 2), dtype=np.float32)
            cl.enqueue_copy(self.queue, host, self._map_buf)
            host.flags.writeable = False
            self._map_host = host
        return self._map_host

    @property
    def valid(self):
        return np.isfinite(self.map).all(axis=2)

    def _packed_map(self):
        """The fixed-point form of the map for the 8-bit linear path (block offsets and
        weights, kernels/remap.cl pack_map), built on first use."""
        if self._packed_bufs is None:
            w, h = self.out_size
            n = w * h
            self._packed_bufs = (self.empty(n * 4), self.empty(n * 8))
            kernel = self.kernel("remap.cl", "pack_map", WEIGHT_BITS=WEIGHT_BITS)
            self.run(kernel, (round_up(n, 256),), (256,), self._map_buf, *self._packed_bufs,
                     np.int32(n), np.int32(self.size[0]), np.int32(self.size[1]),
                     label="pack_map")
        return self._packed_bufs

    # -- frames -----------------------------------------------------------------------------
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
        """(kernel, map buffers, fill argument, pixels per work-item) for frames of ``dtype``
        and ``channels``, made once per kind of frame."""
        key = (dtype, channels)
        found = self._remap_setup.get(key)
        if found is not None:
            return found
        fill = self._fill_for(channels, dtype)
        if dtype == np.uint8 and self.interpolation == "linear":
            kernel = self.kernel("remap.cl", "remap_u8_linear", CHANNELS=channels,
                                 WEIGHT_BITS=WEIGHT_BITS, PIX_PER_WI=PIX_PER_WI_U8)
            found = (kernel, self._packed_map(), cltypes.make_int4(*(int(round(v)) for v in fill)),
                     PIX_PER_WI_U8)
        else:
            kernel = self.kernel("remap.cl", "remap_generic", CHANNELS=channels,
                                 PIXEL_T=_PIXEL_TYPES[dtype], IS_FLOAT=int(dtype == np.float32),
                                 INTERP=_INTERP_CODE[self.interpolation], PIX_PER_WI=PIX_PER_WI)
            found = (kernel, (self._map_buf,), cltypes.make_float4(*fill), PIX_PER_WI)
        self._remap_setup[key] = found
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
        wo, ho = self.out_size
        kernel, map_buf, fill, per_item = self._kernel_for(frame.dtype, channels)
        w, h = self.size
        gsize = (round_up(-(-wo // per_item), LOCAL_X), ho)
        args = (np.int32(w), np.int32(h), *map_buf)
        if self._zero_copy:
            # host-unified device (PoCL on the CPU): the kernel reads the frame and writes the
            # result where they are, no staging copies
            mf = cl.mem_flags
            src_buf = cl.Buffer(self.context, mf.READ_ONLY | mf.USE_HOST_PTR, hostbuf=frame)
            dst_buf = cl.Buffer(self.context, mf.WRITE_ONLY | mf.USE_HOST_PTR, hostbuf=out)
            self.run(kernel, gsize, (LOCAL_X, 1), src_buf, *args, dst_buf, np.int32(wo),
                     np.int32(ho), fill, label="remap")
            mapped, _ = cl.enqueue_map_buffer(self.queue, dst_buf, cl.map_flags.READ, 0,
                                              out.shape, out.dtype, is_blocking=True)
            mapped.base.release(self.queue)   # the blocking map waited for the kernel
            return out
        src_buf, dst_buf = self._buffers_for(frame.dtype, channels)
        cl.enqueue_copy(self.queue, src_buf, frame)
        self.run(kernel, gsize, (LOCAL_X, 1), src_buf, *args, dst_buf, np.int32(wo),
                 np.int32(ho), fill, label="remap")
        cl.enqueue_copy(self.queue, out, dst_buf)
        return out

    def frames(self, frames, depth=2):
        """Undistort a stream of frames (any iterable of arrays :meth:`__call__` takes) with
        the video pipeline's overlap: the next frames are read and processed in a worker
        thread, ``depth`` ahead, while the caller consumes. Yields a fresh array per frame.

        >>> for out in u.frames(video_reader):      # doctest: +SKIP
        ...     writer.write(out)

        See :func:`gpudist.video.stream.undistort_frames`.
        """
        from .video.stream import undistort_frames
        if (isinstance(frames, np.ndarray) and frames.ndim < 3) or isinstance(
                frames, (str, bytes)) or not hasattr(frames, "__iter__"):
            what = f"an array of shape {frames.shape}" if isinstance(frames, np.ndarray) \
                else type(frames).__name__
            raise TypeError(f"frames: expected an iterable of frames (arrays), got {what}")
        return undistort_frames(self, frames, depth=depth)

"""DistortionMap: the map of a distortion model over an output grid, resident on the device.

The map holds, for every output pixel, its distorted source point: ``map[y, x] = (x_src,
y_src)``, NaN where the model has no source (docs/conventions.md). The resamplers
(:class:`gpudist.resample.FrameResampler`, :class:`gpudist.video.planes.PlaneEngine`) take it.
"""
import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from .._checks import as_size, choice
from ..cl.engine import Engine, round_up
from ..framing import OUTPUT_MODES, output_grid
from ..models.checks import check_evaluable, check_model_size
from ..models.pinhole import as_projection, as_rotation
from .builders import builder_for

#: largest frame: element indices (pixels x 4 channels) stay below 2^31 in the kernels
MAX_PIXELS = (2**31 - 1) // 4
#: bytes per pixel of the largest frame buffer a resampler allocates (4 channels of float32)
FRAME_BYTES_PER_PIXEL = 16


def check_frame_size(size, name):
    """``size`` as (w, h), at least 2x2 and at most :data:`MAX_PIXELS` pixels."""
    size = as_size(size, name)
    if min(size) < 2 or size[0] * size[1] > MAX_PIXELS:
        raise ValueError(f"{name}: expected at least 2x2 and at most {MAX_PIXELS} pixels "
                         f"(32-bit element indices), got {size[0]}x{size[1]}")
    return size


class DistortionMap(Engine):
    """The map of ``model`` over an output grid, built once on the device at construction.

    >>> from gpudist import RadialModel
    >>> m = DistortionMap(RadialModel((159.5, 119.5), [1, 0, 2e-6]), size=(320, 240))
    >>> m.host().shape, m.host().dtype      # map[y, x] = (x_src, y_src)
    ((240, 320, 2), dtype('float32'))

    Parameters
    ----------
    model : RadialModel, CameraModel, FisheyeModel or LensfunModel
        The distortion model (any family with a builder in :mod:`gpudist.maps.builders`).
    size : (w, h)
        Size of the source frames, pixels.
    output : {"same", "fit", "crop"}
        Output grid (framing, :func:`gpudist.framing.output_grid`).
    out_size : (w, h) or None
        Size of the output grid; ``size`` when None.
    new_camera_matrix, R, P
        Cameras only: the output's camera matrix, the rectification, the new projection (see
        :class:`gpudist.Undistorter`).
    device, profile
        As :class:`gpudist.cl.Engine`.

    Attributes
    ----------
    buffer : pyopencl.Buffer
        The resident map, float2 per output pixel, row-major.
    origin, step
        Output pixel p shows the undistorted point origin + step * p.
    new_camera_matrix : (3, 3) or None
        Cameras: the output's camera matrix.
    """

    def __init__(self, model, size, output="same", out_size=None, new_camera_matrix=None,
                 R=None, P=None, device=None, profile=False):
        builder = builder_for(model)
        self.size = check_frame_size(size, "size")
        self.out_size = self.size if out_size is None else check_frame_size(out_size,
                                                                            "out_size")
        self.R, self.P = as_rotation(R), as_projection(P)
        self.output = choice(output, "output", OUTPUT_MODES)
        check_model_size(model, self.size)
        check_evaluable(model, self.size)
        super().__init__(device=device, profile=profile)
        self.require_fp64("the distortion map")
        for name, (w, h) in (("size", self.size), ("out_size", self.out_size)):
            if w * h * FRAME_BYTES_PER_PIXEL > self.device.max_mem_alloc_size:
                raise ValueError(f"{name}: {w}x{h} needs buffers of "
                                 f"{w * h * FRAME_BYTES_PER_PIXEL} bytes, more than the device "
                                 f"allocates at once ({self.device.max_mem_alloc_size})")
        self.model = model
        self.given_camera_matrix = new_camera_matrix
        self.new_camera_matrix = None
        self.origin, self.step = self._output_grid(builder)
        w, h = self.out_size
        self._array, self._buffer = self.host_backed((h, w, 2), np.float32)
        self._scratch = []
        builder.build(self)
        if self._array is not None:
            # host memory under the buffers: complete before the arrays may go (on a CPU
            # device the build runs on the host's cores anyway)
            self.finish()
        self._scratch.clear()    # device memory: OpenCL keeps it until its commands are done
        self._host = None
        self._planes = {}

    def _output_grid(self, builder):
        if hasattr(builder, "grid"):
            return builder.grid(self)
        for name, value in (("new_camera_matrix", self.given_camera_matrix), ("R", self.R),
                            ("P", self.P)):
            if value is not None:
                raise ValueError(f"{name}: expected None for a {type(self.model).__name__} "
                                 f"(a CameraModel/FisheyeModel option), got a matrix")
        return output_grid(self.model, self.size, self.output, self.out_size)

    def scratch(self, shape, dtype):
        """A device buffer for a builder's intermediate results, kept until the build is
        complete (:meth:`finish`; host memory on host-unified devices, as the map's)."""
        array, buf = self.host_backed(shape, dtype)
        self._scratch.append((array, buf))
        return buf

    def finish(self):
        """Wait for the device; the builders' scratch buffers go."""
        super().finish()
        self._scratch.clear()

    @property
    def buffer(self):
        """The resident float2 map (w_out * h_out entries, row-major)."""
        return self._buffer

    def host(self):
        """(h, w, 2) float32 read-only map on the host (read back once; on host-unified devices
        the map's own memory, mapped once, no copy)."""
        if self._host is None:
            w, h = self.out_size
            if self._array is None:
                host = np.empty((h, w, 2), dtype=np.float32)
                cl.enqueue_copy(self.queue, host, self._buffer)
            else:   # map for reading: the host sees what the kernels wrote
                mapped, _ = cl.enqueue_map_buffer(self.queue, self._buffer, cl.map_flags.READ,
                                                  0, (h, w, 2), np.float32, is_blocking=True)
                mapped.base.release(self.queue)
                host = self._array.view()
            host.flags.writeable = False
            self._host = host
        return self._host

    @property
    def valid(self):
        """(h, w) bool: where the map has a source."""
        return np.isfinite(self.host()).all(axis=2)

    def plane(self, shift=(0, 0), offset=(0.0, 0.0)):
        """The map of a plane subsampled by (2^shift_x, 2^shift_y) (video chroma), whose sample
        (0, 0) sits at luma position ``offset`` (:func:`gpudist.video.formats.siting_offset`),
        made on the device once per (shift, offset) (kernels/plane_map.cl, scale_map).

        Returns
        -------
        PlaneMap
        """
        shift = tuple(int(s) for s in shift)
        offset = tuple(float(o) for o in offset)
        key = (shift, offset)
        found = self._planes.get(key)
        if found is not None:
            return found
        w, h = self.size
        wo, ho = self.out_size
        src = (-(-w >> shift[0]), -(-h >> shift[1]))
        cw, ch = -(-wo >> shift[0]), -(-ho >> shift[1])
        if shift == (0, 0):
            found = PlaneMap(self, self._buffer, (cw, ch), src)
        else:
            buf = self.empty(cw * ch * 8)
            self.run(self.kernel("plane_map.cl", "scale_map"),
                     (round_up(cw, 16), round_up(ch, 4)), (16, 4), self._buffer, np.int32(wo),
                     np.int32(ho), buf, np.int32(cw), np.int32(ch),
                     cltypes.make_int2(1 << shift[0], 1 << shift[1]),
                     cltypes.make_float2(*offset), label="scale_map")
            found = PlaneMap(self, buf, (cw, ch), src)
        self._planes[key] = found
        return found


class PlaneMap:
    """The map of one plane of a video frame (:meth:`DistortionMap.plane`): ``buffer`` (float2
    per output sample), ``size`` (w, h) of the output plane, ``src_size`` of the source plane."""

    def __init__(self, parent, buffer, size, src_size):
        self._parent = parent
        self.buffer, self.size, self.src_size = buffer, size, src_size

    def host(self):
        """(h, w, 2) float32 copy of the plane's map on the host."""
        w, h = self.size
        host = np.empty((h, w, 2), dtype=np.float32)
        cl.enqueue_copy(self._parent.queue, host, self.buffer)
        return host

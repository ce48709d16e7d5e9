"""Undistorter: a distortion model's map, built once on the device, and frames resampled with it.

Data flows one way: model -> map (device, once) -> frames (device, many). A thin facade over
:class:`gpudist.maps.DistortionMap` (the map) and :class:`gpudist.resample.FrameResampler` (the
frames); the map holds, for every output pixel, its distorted source point: ``map[y, x] =
(x_src, y_src)``, NaN where the model has no source (docs/conventions.md).
"""
import numpy as np

from ._checks import choice
from .cl.engine import Engine
from .maps.distortion import DistortionMap
from .resample import INTERPOLATIONS, FrameResampler, check_fill

__all__ = ["Undistorter", "INTERPOLATIONS"]


class Undistorter(Engine):
    """Undistort frames of one size through a distortion model, on an OpenCL device.

    >>> import numpy as np
    >>> from gpudist import RadialModel
    >>> u = Undistorter(RadialModel((159.5, 119.5), [1, 0, 2e-6]), size=(320, 240))
    >>> out = u(np.zeros((240, 320, 3), np.uint8))
    >>> out.shape, out.dtype                # the frame's shape and dtype
    ((240, 320, 3), dtype('uint8'))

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
    distortion_map : DistortionMap
        The map on the device (:mod:`gpudist.maps`).
    resampler : FrameResampler
        What a call runs (:mod:`gpudist.resample`).
    """

    def __init__(self, model, size, interpolation="linear", fill=0, output="same", device=None,
                 profile=False, new_camera_matrix=None, R=None, P=None, out_size=None):
        choice(interpolation, "interpolation", INTERPOLATIONS)      # refused before any work
        check_fill(fill)
        self.distortion_map = DistortionMap(model, size, output=output, out_size=out_size,
                                            new_camera_matrix=new_camera_matrix, R=R, P=P,
                                            device=device, profile=profile)
        super().__init__(like=self.distortion_map)
        self.resampler = FrameResampler(self.distortion_map, interpolation, fill)

    # -- set-up (fixed at construction: the kernels and the map are built from it) ----------
    interpolation = property(lambda self: self.resampler.interpolation, doc="The resampling.")
    output = property(lambda self: self.distortion_map.output, doc="The output mode.")
    fill = property(lambda self: self.resampler.fill,
                    doc="The fill value(s), a tuple of floats.")
    model = property(lambda self: self.distortion_map.model, doc="The distortion model.")
    size = property(lambda self: self.distortion_map.size, doc="Input size (w, h).")
    out_size = property(lambda self: self.distortion_map.out_size, doc="Output size (w, h).")
    origin = property(lambda self: self.distortion_map.origin, doc="Output grid origin.")
    step = property(lambda self: self.distortion_map.step, doc="Output grid step.")
    R = property(lambda self: self.distortion_map.R, doc="The rectification, or None.")
    P = property(lambda self: self.distortion_map.P, doc="The new projection, or None.")
    new_camera_matrix = property(lambda self: self.distortion_map.new_camera_matrix,
                                 doc="Cameras: the output's camera matrix.")

    # -- the map ----------------------------------------------------------------------------
    @property
    def map(self):
        return self.distortion_map.host()

    @property
    def valid(self):
        return self.distortion_map.valid

    # -- frames -----------------------------------------------------------------------------
    def check_frame(self, frame):
        """``frame`` as a C-contiguous array the engine takes, with its channel count; raises
        TypeError/ValueError naming what is wrong."""
        return self.resampler.check_frame(frame)

    def __call__(self, frame, out=None):
        """Undistort one (h, w) or (h, w, C) frame, into ``out`` when given; returns an array
        of the input's dtype and channels (see :meth:`FrameResampler.__call__`)."""
        return self.resampler(frame, out)

    def frames(self, frames, depth=2):
        """Undistort a stream of frames (any iterable of arrays :meth:`__call__` takes) with
        the video pipeline's overlap: the next frames are read and processed in a worker
        thread, ``depth`` ahead, while the caller consumes. Yields a fresh array per frame.

        >>> for out in u.frames(video_reader):      # doctest: +SKIP
        ...     writer.write(out)

        See :func:`gpudist.video.stages.undistort_frames`.
        """
        from .video.stages import undistort_frames
        if (isinstance(frames, np.ndarray) and frames.ndim < 3) or isinstance(
                frames, (str, bytes)) or not hasattr(frames, "__iter__"):
            what = f"an array of shape {frames.shape}" if isinstance(frames, np.ndarray) \
                else type(frames).__name__
            raise TypeError(f"frames: expected an iterable of frames (arrays), got {what}")
        return undistort_frames(self, frames, depth=depth)

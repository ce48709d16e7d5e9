"""Kept for :meth:`gpudist.Undistorter.frames`, which imports :func:`undistort_frames` from
here; the function lives in :mod:`gpudist.video.stages`."""
from .stages import undistort_frames  # noqa: F401

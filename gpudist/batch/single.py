"""The one place the batch meets the single-file undistortion: the function it calls per file
and the suffixes it recognises in folders."""
from ..files import _IMAGE_EXT, as_model, undistort_file
from ..lines.frames import VIDEO_SUFFIXES

#: suffixes of the files a folder contributes (lower case); explicit files are taken as given
MEDIA_SUFFIXES = frozenset(_IMAGE_EXT) | frozenset(VIDEO_SUFFIXES)

__all__ = ["undistort_file", "MEDIA_SUFFIXES", "as_model"]

"""The one place the batch meets the single-file undistortion: the functions it calls per file,
the suffixes it recognises in folders, and the modules that build an Undistorter per file."""
from ..lines.frames import VIDEO_SUFFIXES
from ..video import images as _images
from ..video import pipeline as _pipeline
from ..video.images import _IMAGE_EXT, undistort_file
from ..video.pipeline import _as_model

#: suffixes of the files a folder contributes (lower case); explicit files are taken as given
MEDIA_SUFFIXES = frozenset(_IMAGE_EXT) | frozenset(VIDEO_SUFFIXES)
#: modules whose ``Undistorter`` the batch replaces by its cache of one map per (model, size)
UNDISTORTER_USERS = (_images, _pipeline)

__all__ = ["undistort_file", "MEDIA_SUFFIXES", "UNDISTORTER_USERS", "as_model"]
as_model = _as_model

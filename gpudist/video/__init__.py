"""Video and image undistortion: decode -> OpenCL -> encode on native YUV planes (PyAV)."""
from ..errors import CorruptVideoError
from ..files import rescale_model, undistort_file, undistort_image
from .formats import LAYOUTS, SITINGS
from .pipeline import undistort_video
from .planes import PlaneEngine
from .probe import probe
from .stages import undistort_frames

__all__ = ["undistort_video", "undistort_image", "undistort_file", "undistort_frames", "probe",
           "rescale_model", "PlaneEngine", "CorruptVideoError", "LAYOUTS", "SITINGS"]

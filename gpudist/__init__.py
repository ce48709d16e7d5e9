"""gpudist: an OpenCL engine for lens distortion.

The models and errors load with the package and need no OpenCL driver; every name that
reaches a device (the Undistorter, estimation, calibration, video) loads on first use.
"""
import importlib

from .errors import DeviceError, GpudistError, KernelBuildError, MissingDependency
from .models import CameraModel, FisheyeModel, LensfunModel, RadialModel

__version__ = "0.1.0"

#: module -> the names the package re-exports from it, imported on first use
#: (pyopencl, scipy.optimize, OpenCV and PyAV load only then)
_LAZY_MODULES = {
    ".undistort": ("Undistorter",),
    ".calib": ("calibrate", "find_chessboard", "CalibrationResult"),
    ".fit": ("LineSet", "read_lines", "write_lines", "fit_lines"),
    ".autofit": ("fit_image", "ImageFit", "detect_lines"),
    ".video": ("undistort_video",),
    ".models.convert": ("convert",),
    ".profiles": ("read_profile",),
}
_LAZY = {name: module for module, names in _LAZY_MODULES.items() for name in names}

__all__ = ["RadialModel", "CameraModel", "FisheyeModel", "LensfunModel", "GpudistError",
           "DeviceError", "KernelBuildError", "MissingDependency", "__version__", *_LAZY]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'gpudist' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

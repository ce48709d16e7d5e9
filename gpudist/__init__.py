"""gpudist: an OpenCL engine for lens distortion.

The models and errors load with the package and need no OpenCL driver; every name that
reaches a device (the Undistorter, estimation, calibration, video) loads on first use.
"""
import ast
import importlib
from pathlib import Path

from .errors import DeviceError, GpudistError, KernelBuildError, MissingDependency
from .models import CameraModel, FisheyeModel, LensfunModel, RadialModel

__version__ = "0.1.0"


def _lazy_names():
    """name -> module of every name the stub (``__init__.pyi``, the one list of the public
    names) imports from a module not loaded here: those load on first use (pyopencl,
    scipy.optimize, OpenCV and PyAV only then)."""
    stub = ast.parse(Path(__file__).with_suffix(".pyi").read_text(encoding="utf-8"))
    return {alias.asname or alias.name: "." * node.level + (node.module or "")
            for node in stub.body if isinstance(node, ast.ImportFrom)
            for alias in node.names if alias.name not in globals()}


_LAZY = _lazy_names()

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

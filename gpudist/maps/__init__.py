"""The map layer: a model's distortion map as a device-resident value (:class:`DistortionMap`),
built by one builder per model family (each owning its kernel and defines; see builders.py).

``gpudist.maps.export`` (OpenCV maps, STMaps) needs no OpenCL driver; the device names load on
first use.
"""
import importlib

__all__ = ["DistortionMap", "PlaneMap"]


def __getattr__(name):
    if name not in __all__:
        raise AttributeError(f"module 'gpudist.maps' has no attribute {name!r}")
    return getattr(importlib.import_module(".distortion", __name__), name)

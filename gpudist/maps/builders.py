"""Which builder makes the map of which model family: the one table a new model family joins.

A builder is a module with ``build(dmap)``, which enqueues the kernels that fill
``dmap.buffer`` (float2 per output pixel, map[y, x] = (x_src, y_src), NaN where none) from
``dmap.model`` and its output grid, and optionally ``grid(dmap)``, which returns the output grid
(origin, step) for models that frame their output themselves (cameras: a new camera matrix);
without it the grid is :func:`gpudist.framing.output_grid`'s.
"""
from ..models.camera import CameraModel
from ..models.fisheye import FisheyeModel
from ..models.lensfun import LensfunModel
from ..models.radial import RadialModel
from . import camera, fisheye, lensfun, radial

#: (model type, builder module), the first type the model is an instance of wins
BUILDERS = ((RadialModel, radial), (CameraModel, camera), (FisheyeModel, fisheye),
            (LensfunModel, lensfun))


def builder_for(model):
    """The builder module of ``model``; TypeError naming the families when there is none."""
    for kind, builder in BUILDERS:
        if isinstance(model, kind):
            return builder
    names = ", ".join(kind.__name__ for kind, _ in BUILDERS)
    raise TypeError(f"model: expected one of {names}, got {type(model).__name__}")

"""Files through the ``undistort`` verb: the checks every job shares (paths, the model and its
size) and still images (read with OpenCV or the PNG fallback, undistorted on the device,
written beside the destination and renamed); :func:`undistort_file` decides image or video by
probing the file.
"""
import os
from pathlib import Path

import numpy as np

from ._atomic import sweep_stale
from ._checks import as_output_path, as_path
from .imageio import read_image, write_image
from .undistort import Undistorter

_IMAGE_EXT = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp", ".pgm", ".ppm",
              ".pnm", ".jp2", ".exr", ".hdr"}


# -- model and engine -------------------------------------------------------------------------
def rescale_model(model, size):
    """``model`` for frames of ``size`` (w, h) when it was estimated at another size of the
    same aspect ratio (the model's own ``rescaled``)."""
    old = getattr(model, "image_size", None)
    if old is None or tuple(old) == tuple(size):
        return model
    if not hasattr(model, "rescaled"):
        raise ValueError(f"rescale_model: {type(model).__name__} cannot be rescaled")
    try:
        return model.rescaled(size)
    except ValueError as exc:
        raise ValueError(f"rescale_model: {exc}") from None


def check_model_size(model, size, rescale, path):
    """The model to use for frames of ``size``: refused (naming both sizes) when its
    image_size differs, unless ``rescale``."""
    msize = getattr(model, "image_size", None)
    if msize is not None and tuple(msize) != tuple(size):
        if not rescale:
            raise ValueError(f"{path}: the model was made for {msize[0]}x{msize[1]} images, "
                             f"the input is {size[0]}x{size[1]}; expected the same size "
                             f"(or pass rescale_model=True)")
        return rescale_model(model, size)
    return model


def as_model(model):
    if isinstance(model, (str, os.PathLike)):
        from .models import load_model
        return load_model(model)
    return model


# -- input and output paths (the output goes through a temporary file beside it) -----------
def check_paths(src, dst, overwrite, sweep=True):
    """``(src, dst)`` as Paths: refused when ``dst`` is ``src`` (after ``..``, symlinks, hard
    links), exists without ``overwrite``, or lies in no folder; stale temporary files of
    killed runs beside ``dst`` are removed when ``sweep`` (a batch sweeps its folder once
    instead, :func:`gpudist._atomic.sweep_stale_folder`)."""
    src, dst = as_path(src, "src"), as_output_path(dst, "dst")
    if os.path.realpath(src) == os.path.realpath(dst) or (
            src.exists() and dst.exists() and os.path.samefile(src, dst)):
        raise ValueError(f"{dst}: the output is the input; expected another path "
                         "(the input is never written)")
    if dst.exists() and not overwrite:
        raise ValueError(f"{dst}: exists; expected a new path (or pass overwrite=True)")
    if not dst.parent.is_dir():
        raise FileNotFoundError(f"{dst.parent}: no such directory for the output")
    if sweep:
        sweep_stale(dst)
    return src, dst


def undistort_image(src, dst, model, *, interpolation="linear", fill=0, output="same",
                    overwrite=False, rescale_model=False, device=None, undistorters=None,
                    sweep=True, **_ignored):
    """Undistort the image file ``src`` into ``dst`` (format by extension); returns a summary
    dict (``frames`` = 1, ``size``, ``dtype``, ``channels``, ``seconds``).

    ``fill`` is an RGB colour (or a grey level) on the image's scale (0..255, 0..65535).
    Encoder options of the video path are ignored for images. ``undistorters``, called as
    :class:`~gpudist.Undistorter` is, returns the Undistorter to use (a cache of maps, as the
    batch keeps); None: a new one. ``sweep``: as :func:`check_paths`.
    """
    import time
    t0 = time.perf_counter()
    src, dst = check_paths(src, dst, overwrite, sweep)
    img = read_image(src)
    if img.dtype not in (np.uint8, np.uint16, np.float32):
        raise ValueError(f"{src}: expected 8-bit, 16-bit or float32 samples, got {img.dtype}")
    h, w = img.shape[:2]
    model = check_model_size(as_model(model), (w, h), rescale_model, src)
    channels = 1 if img.ndim == 2 else img.shape[2]
    if channels == 2:
        raise ValueError(f"{src}: expected 1, 3 or 4 channels, got 2")
    try:
        fills = np.atleast_1d(np.asarray(fill, dtype=np.float64)).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"fill: expected a number or 1, 3 or 4 of them (RGB(A) on the "
                         f"image's scale), got {fill!r}") from None
    if channels >= 3 and fills.size >= 3:            # RGB(A) colour -> OpenCV's BGR(A)
        fills = np.concatenate([fills[2::-1], fills[3:]])
    if channels == 4 and fills.size == 3:
        fills = np.append(fills, np.iinfo(img.dtype).max if img.dtype.kind == "u" else 1.0)
    u = (undistorters or Undistorter)(model, (w, h), interpolation=interpolation,
                                      fill=tuple(fills), output=output, device=device)
    write_image(dst, u(img), overwrite=overwrite)
    return {"input": str(src), "output": str(dst), "frames": 1, "size": tuple(u.out_size),
            "dtype": str(img.dtype), "channels": channels,
            "seconds": time.perf_counter() - t0}


def undistort_file(src, dst, model, **options):
    """Undistort an image or a video, decided by probing ``src`` (the extension only when
    PyAV is absent); returns the summary of :func:`undistort_image` or
    :func:`~gpudist.video.pipeline.undistort_video` with ``kind`` added. ``model`` may be a
    :class:`gpudist.profiles.source.LensSource`: the file's model is resolved for its size
    (and its EXIF)."""
    from .video.pipeline import undistort_video
    path = Path(src)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        from .video.probe import probe
        info = probe(path)
        kind = info.kind
    except ImportError:
        info, kind = None, "image" if path.suffix.lower() in _IMAGE_EXT else "video"
    lens = None
    if hasattr(model, "model_for"):      # a LensSource: this file's model, for its size
        size = info.size if info is not None else read_image(path).shape[1::-1]
        lens, model = model.describe(path), model.model_for(path, size)
    if kind == "image":
        summary = undistort_image(src, dst, model, **options)
    else:                                # probed once: the result goes down
        summary = undistort_video(src, dst, model, info=info, **options)
    summary["kind"] = kind
    if lens is not None:
        summary["lens"] = lens
    return summary

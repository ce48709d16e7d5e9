"""Optional dependencies, imported on first use: one place names the extra that installs each,
so a missing one raises :class:`~gpudist.errors.MissingDependency` saying what to install."""
import importlib

from .errors import MissingDependency

#: module -> (what it is called, the gpudist extra that installs it)
EXTRAS = {
    "cv2": ("OpenCV", "calib"),
    "av": ("PyAV", "video"),
    "tqdm": ("tqdm", "video"),
    "lensfunpy": ("lensfunpy", "lensfun"),
    "distributed": ("Dask's distributed", "batch"),
}


def require(module, purpose):
    """The module ``module`` (a key of :data:`EXTRAS`), imported; MissingDependency when it
    is not installed, e.g. "chessboard detection needs OpenCV: pip install 'gpudist[calib]'".
    """
    label, extra = EXTRAS[module]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependency(f"{purpose} needs {label}: pip install 'gpudist[{extra}]'",
                                name=module, extra=extra) from exc


def optional(module):
    """The module ``module``, or None when it is not installed (for a fallback path)."""
    try:
        return importlib.import_module(module)
    except ImportError:
        return None

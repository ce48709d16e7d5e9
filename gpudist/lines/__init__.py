"""Automatic line extraction: sub-pixel edges and a distortion-aware Hough transform on the
OpenCL device; :mod:`gpudist.autofit` makes them a LineSet (``detect_lines``) and fits a
model to a photo with them."""
from .detect import Detection, LineDetector, overlay, write_overlay
from .edges import EdgeDetector, EdgePoints
from .hough import HoughEngine, StrengthSearch

__all__ = ["LineDetector", "Detection", "EdgeDetector",
           "EdgePoints", "HoughEngine", "StrengthSearch", "overlay", "write_overlay"]

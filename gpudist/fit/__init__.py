"""Line-based distortion estimation: LineSet (data) and the LineMoments engine of its energies
(device), the seed's algebraic step (host), least-squares refinement with the centre, fit_lines."""
from .fit import FitResult, fit_lines, zoom_factor
from .io import read_lines, write_lines
from .lineset import LineSet

__all__ = ["LineSet", "read_lines", "write_lines", "fit_lines", "FitResult", "zoom_factor"]

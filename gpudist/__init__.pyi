# The names of gpudist/__init__.py, for IDEs and type checkers and for the package itself: every
# name imported here from a module __init__.py does not load is loaded on first use.
from .autofit import ImageFit as ImageFit, detect_lines as detect_lines, fit_image as fit_image
from .calib import (CalibrationResult as CalibrationResult, calibrate as calibrate,
                    find_chessboard as find_chessboard)
from .errors import (DeviceError as DeviceError, GpudistError as GpudistError,
                     KernelBuildError as KernelBuildError,
                     MissingDependency as MissingDependency)
from .fit import (LineSet as LineSet, fit_lines as fit_lines, read_lines as read_lines,
                  write_lines as write_lines)
from .models import (CameraModel as CameraModel, FisheyeModel as FisheyeModel,
                     LensfunModel as LensfunModel, RadialModel as RadialModel)
from .models.convert import convert as convert
from .profiles import read_profile as read_profile
from .undistort import Undistorter as Undistorter
from .video import undistort_video as undistort_video

__version__: str
__all__: list[str]

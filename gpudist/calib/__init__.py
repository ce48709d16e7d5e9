"""Camera calibration from a planar target: homographies, Zhang's closed form, refinement,
projection matrices by DLT on undistorted points, chessboard detection. Host maths only
(images.py hands the undistortion of image files to the Undistorter; the corner fit's sums may
run on the device, corner_sums.py)."""
from .calibrate import calibrate
from .images import calibrate_images, parse_board, parse_markers, undistort_images
from .result import CalibrationResult
from .targets import board_points, detect_boards, find_chessboard

__all__ = ["calibrate", "CalibrationResult", "find_chessboard", "detect_boards", "board_points",
           "calibrate_images", "undistort_images", "parse_board", "parse_markers"]

"""Calibration targets: chessboards found by OpenCV's detectors (the `calib` extra), their
inner corners placed by our X-junction fit (corners.py), in a fixed row-major order; the
board's model points."""
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._checks import choice
from .._optional import require
from ..imageio import read_image
from ..errors import DeviceError
from .corners import HostSums, refine_corners
from .partial import detect_partial

#: the detectors tried, in order: OpenCV's sector-based detector, then the classic one
DETECTORS = ("sb", "classic")
#: who places the corners: our X-junction fit, or the detector itself (its own refinement)
REFINEMENTS = ("fit", "opencv")
#: where the fit's per-pixel sums run: the OpenCL device where it has float64 ("auto": else
#: the host), the device whatever its precision, or the host (numpy)
FIT_ON = ("auto", "device", "host")


def _cv2():
    return require("cv2", "chessboard detection")


#: the smallest side of an image the detectors accept (the classic one's threshold window)
MIN_SIDE = 16


def _as_pattern(pattern):
    try:
        cols, rows = (int(v) for v in pattern)
    except (TypeError, ValueError):
        raise TypeError(f"pattern: expected (cols, rows) inner corners, got {pattern!r}") \
            from None
    if cols < 2 or rows < 2:
        raise ValueError(f"pattern: expected at least 2x2 inner corners, got {cols}x{rows}")
    return cols, rows


def _as_gray(image):
    cv2 = _cv2()
    if not isinstance(image, np.ndarray):
        raise TypeError(f"gray: expected a numpy image array, got {type(image).__name__}")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3
                             else cv2.COLOR_BGRA2GRAY)
    if image.ndim != 2 or image.size == 0:
        raise ValueError(f"gray: expected an (h, w) grey image, got shape {image.shape}")
    if min(image.shape) < MIN_SIDE:                       # OpenCV's adaptive threshold
        raise ValueError(f"gray: expected an image of at least {MIN_SIDE}x{MIN_SIDE} px, "
                         f"got shape {image.shape}")
    if image.dtype != np.uint8:
        if image.dtype == np.uint16:
            image = (image >> 8).astype(np.uint8)
        elif image.dtype.kind == "f":
            if not np.isfinite(image).all():
                raise ValueError("gray: expected finite pixel values, got NaN or inf")
            image = np.clip(np.rint(image * (255.0 if image.max() <= 1.0 else 1.0)), 0,
                            255).astype(np.uint8)
        else:
            raise TypeError(f"gray: expected uint8, uint16 or float pixels, got {image.dtype}")
    return np.ascontiguousarray(image)


def _detect(cv2, gray, pattern, detector):
    if detector == "sb":
        flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=flags)
        return corners if ok else None
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags=flags)
    if not ok:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    return cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)


def fit_sums(fit_on, refine="fit"):
    """The ``sums`` of :func:`gpudist.calib.corners.refine_corners` for ``fit_on`` (FIT_ON):
    the device's (kernels/corners.cl) or the host's; "auto" falls back to the host when there
    is no OpenCL device or it lacks float64 (float32 sums move corners by up to 1e-4 px and
    leave some unconverged). None when ``refine`` is "opencv" (no fit)."""
    choice(fit_on, "fit_on", FIT_ON)
    if refine != "fit":
        return None
    if fit_on == "host":
        return HostSums
    try:
        from .corner_sums import corner_sums        # OpenCL only when the device is asked for
        engine = corner_sums()
    except (DeviceError, ImportError):
        if fit_on == "device":
            raise
        return HostSums
    return HostSums if fit_on == "auto" and not engine.fp64 else engine.bind


def _find(gray, pattern, detectors, refine, sums=HostSums):
    """(corners, detector name, CornerFit or None), or (None, None, None); ``sums`` as for
    refine_corners (unused unless ``refine`` is "fit")."""
    cv2 = _cv2()
    for name in detectors:
        corners = _detect(cv2, gray, pattern, name)
        if corners is None:
            continue
        pts = corners.reshape(-1, 2).astype(np.float64)
        if pts.shape[0] != pattern[0] * pattern[1]:
            continue
        # fixed order: a row-major grid read backwards is the same grid turned by 180 degrees
        if pts[0].sum() > pts[-1].sum():
            pts = pts[::-1].copy()
        if refine == "opencv":
            return pts, name, None
        fit = refine_corners(gray, pts, pattern, sums=sums)
        return fit.points, name, fit
    return None, None, None


def find_chessboard(gray, pattern, detectors=DETECTORS, return_detector=False, refine="fit",
                    fit_on="auto"):
    """Inner corners of a chessboard, sub-pixel, or None when the board is not found.

    Parameters
    ----------
    gray : (h, w) uint8 image (colour, uint16 and float images are converted)
    pattern : (cols, rows)
        Inner corners per row and per column, e.g. (9, 6).
    detectors : sequence of {"sb", "classic"}
        Tried in order; the first that finds the board is kept ("sb":
        findChessboardCornersSB with its accuracy mode; "classic": findChessboardCorners then
        cornerSubPix).
    return_detector : bool
        Also return the name of the detector that found it (None if none).
    refine : {"fit", "opencv"}
        "fit": the corners are placed by :func:`gpudist.calib.corners.refine_corners` (a
        corner whose fit is rejected keeps the detector's position; :func:`detect_boards`
        leaves such corners out); "opencv": the detector's own positions.
    fit_on : {"auto", "device", "host"}
        Where the fit's per-pixel sums run (:func:`fit_sums`; the same corners to 1e-9 px).

    Returns
    -------
    (cols * rows, 2) float64 pixels, row-major (``cols`` corners per row), starting at the
    end of the board nearest the image's top-left corner; or None.
    """
    pattern = _check_options(pattern, detectors, refine)
    sums = fit_sums(fit_on, refine)
    pts, name, _ = _find(_as_gray(gray), pattern, detectors, refine, sums)
    return (pts, name) if return_detector else pts


def _check_options(pattern, detectors, refine):
    """The pattern as (cols, rows), after checking the detectors and the refinement named."""
    _cv2()
    pattern = _as_pattern(pattern)
    if min(pattern) < 3:                    # OpenCV's detectors need more than 2 per side
        raise ValueError(f"pattern: expected at least 3x3 inner corners for the detectors, "
                         f"got {pattern[0]}x{pattern[1]}")
    unknown = [d for d in detectors if d not in DETECTORS]
    if unknown or not detectors:
        raise ValueError(f"detectors: expected some of {', '.join(map(repr, DETECTORS))}, "
                         f"got {list(detectors)!r}")
    if refine not in REFINEMENTS:
        raise ValueError(f"refine: expected one of {', '.join(map(repr, REFINEMENTS))}, got "
                         f"{refine!r}")
    return pattern


def board_points(pattern, square=1.0):
    """Model points of a chessboard's inner corners, (cols * rows, 3) with Z = 0, in the
    row-major order of :func:`find_chessboard`: (i * square, j * square, 0) for row j,
    column i."""
    cols, rows = _as_pattern(pattern)
    if isinstance(square, bool) or not (isinstance(square, numbers.Real)
                                        and np.isfinite(square) and square > 0):
        raise ValueError(f"square: expected a positive size, got {square!r}")
    j, i = np.mgrid[0:rows, 0:cols]
    return np.column_stack([i.ravel() * square, j.ravel() * square,
                            np.zeros(i.size)]).astype(np.float64)


@dataclass
class Detections:
    """Boards found in a set of images.

    Attributes
    ----------
    names : names of the images where the board was found
    corners : list of (cols * rows, 2) arrays, one per found image
    detectors : which detector found each
    rejected : dict name -> reason, for the images where it was not found
    image_size : (w, h) of the images
    ids : list of (n_i,) indices into the board's row-major corners: the corners kept in
        each found image (all, less those whose fit was rejected)
    dropped : dict name -> {corner index: reason} for the corners left out of a found image
    partial : dict name -> number of corners kept, for the images showing part of the board
    """

    names: list = field(default_factory=list)
    corners: list = field(default_factory=list)
    detectors: list = field(default_factory=list)
    rejected: dict = field(default_factory=dict)
    image_size: tuple = None
    ids: list = field(default_factory=list)
    dropped: dict = field(default_factory=dict)
    partial: dict = field(default_factory=dict)

    def object_points(self, pattern, square=1.0):
        """Per found image, the model points of its kept corners (:func:`board_points`)."""
        board = board_points(pattern, square)
        return [board[i] for i in self.ids]


def detect_boards(images, pattern, names=None, detectors=DETECTORS, refine="fit",
                  markers=None, fit_on="auto"):
    """Find the board in each image (paths or arrays); images of another size than the first
    are rejected, as are those where no detector finds the board and those where fewer than
    half the corners have a good fit. Corners whose fit is rejected are left out (``ids``,
    ``dropped``).

    ``markers`` (squares (ci, cj) with a dot, :mod:`gpudist.calib.partial`): the board is
    found by the SB detector's marker mode, also when only part of it is in view, and each
    view is indexed by the markers. Without markers only whole boards are used; a view
    showing part of the board is rejected (its place on the board is unknown).
    ``fit_on``: where the corner fit's sums run, as for :func:`find_chessboard`.
    """
    pattern = _check_options(pattern, detectors, refine)
    sums = fit_sums(fit_on, refine)
    markers = _as_markers(markers, pattern)
    out = Detections()
    for k, img in enumerate(images):
        name = (names[k] if names is not None else
                Path(img).name if isinstance(img, (str, Path)) else f"image {k}")
        gray = read_image(img, grey=True) if isinstance(img, (str, Path)) else _as_gray(img)
        size = (gray.shape[1], gray.shape[0])
        if out.image_size is None:
            out.image_size = size
        elif size != out.image_size:
            out.rejected[name] = (f"size {size[0]}x{size[1]}, expected "
                                  f"{out.image_size[0]}x{out.image_size[1]}")
            continue
        gray = _as_gray(gray)
        if markers is None:
            pts, det, fit, ids, why = _find_whole(gray, pattern, detectors, refine, sums)
        else:
            pts, det, fit, ids, why = _find_marked(gray, pattern, markers, refine, sums)
        if pts is None:
            out.rejected[name] = why
            continue
        keep = np.arange(len(pts)) if fit is None else np.nonzero(fit.ok)[0]
        if 2 * keep.size < len(pts):
            out.rejected[name] = (f"board found by {det}, but only {keep.size} of {len(pts)} "
                                  f"corners fit well")
            continue
        order = np.argsort(ids[keep], kind="stable")                # board order
        keep = keep[order]
        if keep.size < len(pts):
            out.dropped[name] = {int(ids[i]): str(fit.reason[i]) for i in np.nonzero(~fit.ok)[0]}
        if len(pts) < pattern[0] * pattern[1]:
            out.partial[name] = int(keep.size)
        out.names.append(name)
        out.corners.append(pts[keep])
        out.ids.append(ids[keep])
        out.detectors.append(det)
    return out


def _find_whole(gray, pattern, detectors, refine, sums):
    """(corners, detector, CornerFit or None, board ids, reason) of a whole board; when there
    is none, the reason says whether part of one is in view."""
    pts, det, fit = _find(gray, pattern, detectors, refine, sums)
    if pts is not None:
        return pts, det, fit, np.arange(len(pts)), ""
    part = detect_partial(gray, pattern)
    why = f"no {pattern[0]}x{pattern[1]} chessboard found"
    if part is not None:
        r, c = part.grid
        why += (f"; {c}x{r} of its corners are in view, but on a board without markers "
                "a part cannot be placed (give the board's markers to use it)")
    return None, None, None, None, why


def _find_marked(gray, pattern, markers, refine, sums):
    """:func:`_find_whole` for a board with markers, whole or partial
    (:func:`gpudist.calib.partial.detect_partial`)."""
    part = detect_partial(gray, pattern, markers)
    if part is None:
        plain = detect_partial(gray, pattern)
        why = f"no {pattern[0]}x{pattern[1]} chessboard with its markers found"
        if plain is not None:
            why += f" ({plain.grid[1]}x{plain.grid[0]} corners in view, but no marker)"
        return None, None, None, None, why
    if part.ids is None:
        return None, None, None, None, part.reason
    if refine == "opencv":
        return part.corners, "sb-marker", None, part.ids, ""
    fit = refine_corners(gray, part.corners, (part.grid[1], part.grid[0]), sums=sums)
    return fit.points, "sb-marker", fit, part.ids, ""


def _as_markers(markers, pattern):
    """None, or the marker squares as a tuple of (ci, cj) inside the (cols, rows) board."""
    if markers is None:
        return None
    try:
        out = tuple((int(a), int(b)) for a, b in markers)
    except (TypeError, ValueError):
        raise TypeError(f"markers: expected (ci, cj) squares, got {markers!r}") from None
    cols, rows = pattern
    bad = [m for m in out if not (0 <= m[0] <= cols and 0 <= m[1] <= rows)]
    if not out or bad:
        raise ValueError(f"markers: expected squares (ci, cj) with 0 <= ci <= {cols}, "
                         f"0 <= cj <= {rows}, got {list(out)!r}")
    return out

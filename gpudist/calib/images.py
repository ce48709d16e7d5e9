"""Calibration from image files: detect the chessboard in each, calibrate on the views where it
was found (the others are reported as rejected), and undistort the images with the result."""
from pathlib import Path

from ..imageio import read_image, write_image
from .calibrate import MIN_VIEWS, calibrate
from .targets import detect_boards


def parse_board(text):
    """'9x6' -> (9, 6): inner corners per row x per column."""
    try:
        cols, rows = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ValueError(f"board: expected COLSxROWS inner corners such as 9x6, got "
                         f"{text!r}") from None
    if not (3 <= cols <= 1000 and 3 <= rows <= 1000):
        raise ValueError(f"board: expected 3 to 1000 inner corners per side, got {text!r}")
    return cols, rows


def parse_markers(text):
    """'5,4,5,5,6,5' -> ((5, 4), (5, 5), (6, 5)): marker squares as column,row pairs."""
    try:
        v = [int(t) for t in str(text).replace(" ", "").split(",")]
    except ValueError:
        v = []
    if not v or len(v) % 2:
        raise ValueError(f"markers: expected column,row pairs of squares such as 5,4,5,5,6,5, "
                         f"got {text!r}")
    return tuple(zip(v[0::2], v[1::2]))


def _as_paths(paths):
    """``paths`` as a list of Paths; a single path (whose characters would be iterated) is
    refused."""
    if isinstance(paths, (str, Path)):
        raise TypeError(f"paths: expected a sequence of image files, got the single path "
                        f"{str(paths)!r}")
    return [Path(p) for p in paths]


def calibrate_images(paths, pattern, square=1.0, markers=None, fit_on="auto", **options):
    """Detect a (cols, rows) chessboard of ``square`` units in each image and calibrate.

    Parameters
    ----------
    paths : sequence of image files (all of one size)
    pattern : (cols, rows) inner corners
    square : side of a square, in the unit wanted for the translations
    markers : squares (ci, cj) of the board with a marker dot, or None
        With markers, views showing part of the board are used too
        (:func:`gpudist.calib.detect_boards`).
    fit_on : {"auto", "device", "host"}
        Where the corner fit's per-pixel sums run (:func:`gpudist.calib.find_chessboard`).
    **options : passed to :func:`gpudist.calibrate` (distortion, fix_skew, ...)

    Returns
    -------
    CalibrationResult, with ``rejected`` naming the images left out and why, and
    ``partial`` the images that show part of the board (name -> corners used).

    Raises
    ------
    ValueError
        Fewer than 3 images show the board (the message names those that do not).
    """
    paths = _as_paths(paths)
    if not paths:
        raise ValueError("images: expected at least 3 image files, got none")
    det = detect_boards(paths, pattern, names=[str(p) for p in paths], markers=markers,
                        fit_on=fit_on)
    if len(det.names) < MIN_VIEWS:
        why = "; ".join(f"{n}: {r}" for n, r in det.rejected.items())
        raise ValueError(f"expected at least {MIN_VIEWS} images showing the "
                         f"{pattern[0]}x{pattern[1]} chessboard, got {len(det.names)} "
                         f"(rejected: {why})")
    res = calibrate(det.object_points(pattern, square), det.corners, det.image_size,
                    names=det.names, **options)
    res.rejected = dict(det.rejected)
    res.dropped = dict(det.dropped)
    res.partial = dict(det.partial)
    res.detectors = dict(zip(det.names, det.detectors))
    return res


def undistort_images(camera, paths, out_dir, alpha=None, device=None, overwrite=True,
                     targets=None, output="same"):
    """Undistort image files through ``camera`` on the device into ``out_dir`` (same names;
    each written atomically by :func:`gpudist.imageio.write_image`).

    Parameters
    ----------
    camera : CameraModel
    paths : sequence of image files (8/16-bit or float32, grey or colour), all of the
        camera's image_size when it has one
    out_dir : folder, created when missing
    alpha : float in [0, 1] or None
        The new camera matrix as OpenCV's getOptimalNewCameraMatrix (0: only valid pixels,
        1: every source pixel); None: the ``output`` framing.
    device : OpenCL device of the Undistorter
    overwrite : bool
        Replace existing files (False: FileExistsError, nothing replaced).
    targets : sequence of paths or None
        Where each image goes (default ``out_dir / name``).
    output : {"same", "fit", "crop"}
        Framing of the undistorted images when ``alpha`` is None (:class:`Undistorter`).

    Returns
    -------
    list of the written paths.

    Raises
    ------
    ValueError
        An output would be an input, or two inputs share a name (one output would replace
        the other).
    """
    from ..undistort import Undistorter
    paths = _as_paths(paths)
    out_dir = Path(out_dir)
    targets = _targets(paths, out_dir, targets)
    out_dir.mkdir(parents=True, exist_ok=True)
    new_k = None if alpha is None else camera.optimal_new_camera_matrix(alpha)
    engines = {}
    written = []
    for p, target in zip(paths, targets):
        img = read_image(p)
        size = (img.shape[1], img.shape[0])
        if camera.image_size is not None and size != camera.image_size:
            raise ValueError(f"{p}: expected a {camera.image_size[0]}x{camera.image_size[1]} "
                             f"image (the calibration's size), got {size[0]}x{size[1]}")
        u = engines.get(size)
        if u is None:
            u = engines[size] = Undistorter(camera, size, new_camera_matrix=new_k,
                                            device=device, output=output)
        written.append(write_image(target, u(img), overwrite=overwrite))
    return written


def _targets(paths, out_dir, targets):
    """The output path of each input, refused when one is an input or two coincide."""
    import os
    targets = [out_dir / p.name for p in paths] if targets is None else \
        [Path(t) for t in targets]
    if len(targets) != len(paths):
        raise ValueError(f"targets: expected {len(paths)} paths (one per image), got "
                         f"{len(targets)}")
    real_in = {os.path.realpath(p): p for p in paths}
    seen = {}
    for p, t in zip(paths, targets):
        real = os.path.realpath(t)
        if real in real_in or (t.exists() and any(q.exists() and os.path.samefile(t, q)
                                                  for q in paths)):
            raise ValueError(f"{t}: is an input image; expected an output folder other than "
                             "the inputs' (inputs are never written)")
        if real in seen:
            raise ValueError(f"{seen[real]} and {p} would both be written as {t}; expected "
                             "inputs of distinct names")
        seen[real] = p
    return targets

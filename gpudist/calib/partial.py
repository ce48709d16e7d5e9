"""Partial chessboards: OpenCV's sector-based detector allowed a board larger than a minimal
pattern (CALIB_CB_LARGER) and, on boards with marker dots, made to find them
(CALIB_CB_MARKER); the grid it returns is placed on the full board where the colours of its
squares and its markers match, so that every view indexes the board's corners alike.

A board's squares: square (ci, cj), 0 <= ci <= cols, 0 <= cj <= rows, is the one whose
bottom-right inner corner is (ci, cj) (inner corner (i, j) at (i, j) squares); it is white
when ci + cj is even (the squares at the board's corners are white), and a marker is a dot of
the other colour at a square's centre (OpenCV's "radon" checkerboard: one white square with a
black dot, the origin, and two black squares with white dots next to it).

The detector's meta output labels each corner of its grid by the square to its lower right in
the grid's own frame: 1 black, 2 white, 3 black with a white dot, 4 white with a black dot, 0
none. Needs cv2 (the ``calib`` extra).
"""
from dataclasses import dataclass

import numpy as np

from .._optional import require

#: the smallest grid the detector is asked for (CALIB_CB_LARGER finds any larger one)
MIN_PATTERN = (3, 3)
#: the 8 orientations of a grid on the board: signed permutations of (x, y)
_ORIENTATIONS = tuple(np.array(m) for m in (
    [[1, 0], [0, 1]], [[-1, 0], [0, -1]], [[0, -1], [1, 0]], [[0, 1], [-1, 0]],
    [[1, 0], [0, -1]], [[-1, 0], [0, 1]], [[0, 1], [1, 0]], [[0, -1], [-1, 0]]))


@dataclass(frozen=True)
class PartialBoard:
    """A grid found by the detector and its place on the board.

    Attributes
    ----------
    corners : (n, 2) the detector's corners, row-major in its grid
    grid : (rows, cols) of the detector's grid
    ids : (n,) indices of the corners in the full board's row-major order, or None when the
        grid could not be placed
    reason : why it could not be placed ('' when it was)
    """

    corners: np.ndarray
    grid: tuple
    ids: np.ndarray = None
    reason: str = ""


def square_labels(pattern, markers=()):
    """The meta label (1 to 4) of every square of the board: (rows + 1, cols + 1) indexed
    [cj, ci] (module docstring)."""
    cols, rows = pattern
    cj, ci = np.mgrid[0:rows + 1, 0:cols + 1]
    white = (ci + cj) % 2 == 0
    labels = np.where(white, 2, 1)
    for mi, mj in markers:
        labels[mj, mi] = 4 if white[mj, mi] else 3
    return labels


def place_grid(meta, pattern, markers=()):
    """Every placement of a detector grid on the board that agrees with its meta labels.

    Parameters
    ----------
    meta : (r, c) the detector's labels (module docstring)
    pattern : (cols, rows) of the full board; markers : squares (ci, cj) with a dot

    Returns
    -------
    list of (r * c,) arrays: for each placement, the board index (j * cols + i) of each of
    the grid's corners in its row-major order.
    """
    cols, rows = pattern
    labels = square_labels(pattern, markers)
    r, c = meta.shape
    y, x = np.mgrid[0:r, 0:c]
    seen = meta > 0
    out = []
    for A in _ORIENTATIONS:
        ij = np.einsum("ab,byx->ayx", A, np.stack([x, y]))          # (2, r, c), offset 0
        # the square to the grid's lower right: its four corners' largest (i, j)
        step = A @ np.array([1, 1])
        sq = ij + np.maximum(step, 0)[:, None, None]
        for oj in range(-ij[1].min(), rows - ij[1].max()):
            for oi in range(-ij[0].min(), cols - ij[0].max()):
                si, sj = sq[0][seen] + oi, sq[1][seen] + oj
                if np.array_equal(labels[sj, si], meta[seen]):
                    out.append(((ij[1] + oj) * cols + ij[0] + oi).reshape(-1))
    return out


#: largest second difference along a grid line, as a fraction of the smallest step there
MAX_BEND = 0.3


def regular_grid(g):
    """Whether an (r, c, 2) grid of corners is one (a view of a plane, mildly distorted):
    every corner within MAX_BEND of the step from the midpoint of its two neighbours along
    each grid line, and no two neighbours closer than a pixel."""
    for axis in (0, 1):
        d = np.diff(g, axis=axis)
        step = np.linalg.norm(d, axis=-1)
        if step.min() < 1.0:
            return False
        bend = np.linalg.norm(np.diff(d, axis=axis), axis=-1)
        near = np.minimum(np.delete(step, -1, axis=axis), np.delete(step, 0, axis=axis))
        if bend.size and np.any(bend > MAX_BEND * near):
            return False
    return True


def front_facing(placements, points, cols):
    """The placements (board indices, see :func:`place_grid`) under which the board is seen
    from its printed side: its +i and +j directions in the image (x right, y down) turn the
    same way as the image's axes (positive cross product, as in every view of a board; a
    mirrored placement turns them the other way). ``points`` (n, 2): the grid's pixels."""
    out = []
    for ids in placements:
        ij = np.column_stack([ids % cols, ids // cols, np.ones(len(ids))]).astype(np.float64)
        B = np.linalg.lstsq(ij, points, rcond=None)[0][:2]          # d pixel / d (i, j)
        if np.linalg.det(B) > 0:
            out.append(ids)
    return out


def detect_partial(gray, pattern, markers=()):
    """The largest grid the SB detector finds (at least MIN_PATTERN; with CALIB_CB_MARKER
    when the board has markers), placed on the (cols, rows) board; None when there is none.

    A grid is placed when exactly one placement agrees with its labels; otherwise ``ids``
    is None and ``reason`` says why (no marker seen: a part of a plain board fits many places).
    """
    cv2 = require("cv2", "chessboard detection")
    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | \
        cv2.CALIB_CB_LARGER | (cv2.CALIB_CB_MARKER if markers else 0)
    ok, corners, meta = cv2.findChessboardCornersSBWithMeta(gray, MIN_PATTERN, flags)
    if not ok or corners is None or meta is None:
        return None
    meta = np.asarray(meta, dtype=np.int64)
    pts = corners.reshape(-1, 2).astype(np.float64)
    if len(pts) != meta.size:
        return None
    r, c = meta.shape
    if not regular_grid(pts.reshape(r, c, 2)):
        return PartialBoard(pts, meta.shape, None,
                            f"the detector's {c}x{r} grid is not a regular grid (corners out "
                            "of place or coincident)")
    found = front_facing(place_grid(meta, pattern, markers), pts, pattern[0])
    unique = {tuple(f) for f in found}
    if len(unique) == 1:
        return PartialBoard(pts, meta.shape, found[0])
    if not found:
        why = (f"the {c}x{r} corners seen fit no place on the {pattern[0]}x{pattern[1]} "
               f"board{' with its markers' if markers else ''}")
    else:
        why = (f"the {c}x{r} corners seen fit {len(unique)} places on the "
               f"{pattern[0]}x{pattern[1]} board " +
               ("(no marker seen)" if markers else "(a plain board: without markers a part "
                                                    "of it cannot be placed)"))
    return PartialBoard(pts, meta.shape, None, why)

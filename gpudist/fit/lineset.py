"""LineSet: the points of a set of (distorted) straight lines, packed line after line, as
plain immutable data (no device: :mod:`gpudist.fit.moments` computes their moments)."""
from dataclasses import dataclass

import numpy as np

from .._checks import as_points

#: fewest points a line may have (a line through two points is always straight)
MIN_POINTS = 3


def as_line_list(lines, name="lines"):
    """``lines`` (a sequence of (N_i, 2) arrays) as a list of read-only float64 copies,
    checked: at least one line, each of at least MIN_POINTS finite points."""
    if isinstance(lines, np.ndarray) and lines.ndim == 3:
        lines = list(lines)
    elif isinstance(lines, np.ndarray):
        raise ValueError(f"{name}: expected a sequence of (N, 2) point arrays (one per line) "
                         f"or an (L, N, 2) array, got an array of shape {lines.shape}"
                         + (" (a single line goes in a list)" if lines.ndim == 2 else ""))
    if isinstance(lines, (str, bytes)) or not hasattr(lines, "__len__"):
        raise TypeError(f"{name}: expected a sequence of (N, 2) point arrays, got "
                        f"{type(lines).__name__}")
    if len(lines) == 0:
        raise ValueError(f"{name}: expected at least one line, got none")
    out = []
    for i, arr in enumerate(lines):
        pts = as_points(arr, name=f"{name}[{i}]")
        if pts.shape[0] < MIN_POINTS:
            raise ValueError(f"{name}[{i}]: expected at least {MIN_POINTS} points on a line, "
                             f"got {pts.shape[0]}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"{name}[{i}]: expected finite coordinates, got NaN or inf")
        pts.flags.writeable = False
        out.append(pts)
    return out


def _scores(scores, n_lines):
    """Per-line scores as a read-only (L,) copy (None stays None)."""
    if scores is None:
        return None
    arr = np.asarray(scores)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise TypeError(f"scores: expected real numbers, one per line, got {arr.dtype}")
    if arr.shape != (n_lines,):
        raise ValueError(f"scores: expected one per line, shape ({n_lines},), got shape "
                         f"{arr.shape}")
    arr = arr.copy()
    arr.flags.writeable = False
    return arr


def _read_only(arr):
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False, init=False)
class LineSet:
    """Points on straight 3D lines, seen distorted: immutable data, packed once.

    >>> import numpy as np
    >>> ls = LineSet([np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.1]]),
    ...               np.array([[5.0, 0.0], [5.0, 1.0], [5.1, 2.0], [5.0, 3.0]])])
    >>> len(ls), ls.n_points, ls.offsets.tolist()
    (2, 7, [0, 3, 7])
    >>> ls.energy(model, kind="point")     # mean squared distance, pixels^2  # doctest: +SKIP

    Parameters
    ----------
    lines : sequence of (N_i, 2) float arrays, or a LineSet
        Distorted pixel points (x, y) of each line, at least MIN_POINTS per line (copied).
        From a LineSet, its ``scores`` and ``detection`` are kept unless given.
    scores : (L,) real array or None
        Optional per-line scores (e.g. the Hough votes of detected lines; larger is stronger).
    detection : object or None
        Optional record of where the lines came from (:func:`gpudist.detect_lines` puts its
        :class:`gpudist.lines.detect.Detection` here: edge points and line indices).

    Attributes
    ----------
    lines : tuple of (N_i, 2) float64 arrays (read-only)
    points : (N, 2) float64, all points line after line (read-only)
    offsets : (L + 1,) int64, line l is points[offsets[l]:offsets[l + 1]]
    counts : (L,) int64
    scores : (L,) read-only array or None
    detection : object or None
    """

    lines: tuple
    points: np.ndarray
    offsets: np.ndarray
    counts: np.ndarray
    scores: object
    detection: object

    def __init__(self, lines, scores=None, detection=None):
        if isinstance(lines, LineSet):
            scores = lines.scores if scores is None else scores
            detection = lines.detection if detection is None else detection
            lines = lines.lines
        arrays = tuple(as_line_list(lines))
        counts = np.array([a.shape[0] for a in arrays], dtype=np.int64)
        points = np.concatenate(arrays, axis=0)
        if points.shape[0] >= 2**31:
            raise ValueError(f"lines: expected fewer than 2^31 points, got {points.shape[0]}")
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        values = {"lines": arrays, "points": _read_only(points),
                  "offsets": _read_only(offsets), "counts": _read_only(counts),
                  "scores": _scores(scores, len(arrays)), "detection": detection}
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __len__(self):
        return len(self.lines)

    @property
    def n_points(self):
        return int(self.points.shape[0])

    def energy(self, model, kind="algebraic", device=None):
        """Straightness energy of the points corrected by ``model`` (gpudist.fit.energy),
        computed by the calling thread's :class:`gpudist.fit.moments.LineMoments` engine.

        Parameters
        ----------
        model : RadialModel
        kind : {"algebraic", "distance", "point"}
            ``"algebraic"``: (1/L) sum_l det S_l (pixels^4); ``"distance"``: (1/L) sum_l
            lambda_min(S_l); ``"point"``: sum of squared point-to-line distances / N (pixels^2).
        device
            As for :class:`gpudist.cl.Engine` (None: the default device).
        """
        from .moments import line_moments
        return line_moments(device).energy(self, model, kind)

    def energies(self, model, device=None):
        """All three energies and the RMS straightness of ``model`` from one kernel pass
        (:meth:`gpudist.fit.moments.LineMoments.energies`)."""
        from .moments import line_moments
        return line_moments(device).energies(self, model)

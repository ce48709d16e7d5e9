"""Reading and writing line point sets in the primitives text format of the seed's code.

Format: the number of lines, then for each line its number of points followed by that many
``x y`` pairs (pixels); numbers separated by any whitespace.
"""
import math

import numpy as np

from .._atomic import write_text
from .._checks import as_output_path, as_path
from .lineset import MIN_POINTS, LineSet, as_line_list


def _tokens(text):
    """(token, line number) for every whitespace-separated token of ``text``."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        for tok in line.split():
            yield tok, lineno


def read_lines(path):
    """Read a primitives file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of (N_i, 2) float64 arrays, one per line, distorted pixel points (x, y).

    Raises
    ------
    ValueError
        naming the file, the line of the file and what was expected there: missing numbers,
        counts that do not match, non-numbers, NaN/inf, lines of fewer than 3 points.
    """
    path = as_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such lines file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: expected a text file of numbers, got bytes that are not "
                         f"UTF-8 text ({exc})") from None
    toks = list(_tokens(text))
    pos = 0

    def where():
        if pos < len(toks):
            return f"{path}:{toks[pos][1]}"
        return f"{path}: end of file"

    def take_int(what):
        nonlocal pos
        if pos >= len(toks):
            raise ValueError(f"{where()}: expected {what}, got the end of the file")
        tok = toks[pos][0]
        try:
            value = int(tok)
        except ValueError:
            raise ValueError(f"{where()}: expected {what} (an integer), got {tok!r}") from None
        if value < 0:
            raise ValueError(f"{where()}: expected {what} (>= 0), got {value}")
        pos += 1
        return value

    n_lines = take_int("the number of lines")
    lines = []
    for li in range(n_lines):
        n = take_int(f"the point count of line {li + 1} of {n_lines}")
        if n < MIN_POINTS:
            raise ValueError(f"{path}:{toks[pos - 1][1]}: line {li + 1} has {n} point(s); "
                             f"expected at least {MIN_POINTS}")
        if pos + 2 * n > len(toks):
            raise ValueError(f"{path}: line {li + 1} announces {n} points ({2 * n} numbers), "
                             f"got only {len(toks) - pos} numbers before the end of the file")
        vals = np.empty(2 * n)
        for j in range(2 * n):
            tok, lineno = toks[pos + j]
            try:
                v = float(tok)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: line {li + 1}: expected a coordinate "
                                 f"(a number), got {tok!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}:{lineno}: line {li + 1}: expected a finite "
                                 f"coordinate, got {tok!r}")
            vals[j] = v
        pos += 2 * n
        lines.append(vals.reshape(n, 2))
    if pos != len(toks):
        raise ValueError(f"{where()}: expected the end of the file after {n_lines} lines, got "
                         f"{len(toks) - pos} more token(s) starting with {toks[pos][0]!r}")
    return lines


def write_lines(path, lines, overwrite=True):
    """Write ``lines`` (a LineSet or a sequence of (N_i, 2) arrays) in the primitives format,
    atomically (a temporary file renamed into place); coordinates with 17 significant digits
    so that :func:`read_lines` gives back the same float64 values. With ``overwrite`` False
    an existing file is never replaced (FileExistsError)."""
    path = as_output_path(path)
    arrays = lines.lines if isinstance(lines, LineSet) else as_line_list(lines)
    out = [str(len(arrays))]
    for arr in arrays:
        out.append(str(arr.shape[0]))
        out.extend(f"{x:.17g} {y:.17g}" for x, y in arr)
    write_text(path, "\n".join(out) + "\n", overwrite)

"""Where the output grid of an undistorted image lies: the output modes same, fit and crop.

Host maths only. An output grid is (origin, step): output pixel p shows the undistorted point
origin + step * p. It works for any model with ``undistort_points`` (distorted -> undistorted)
and ``distort_points`` (undistorted -> distorted, NaN where there is no source).
"""
import numpy as np

from ._checks import choice

OUTPUT_MODES = ("same", "fit", "crop")


def frame_corners(size, origin=(0.0, 0.0), step=1.0):
    """(4, 2) outer corners of the pixel squares of a (w, h) grid whose pixel p is the point
    origin + step * p (the frame itself by default)."""
    w, h = size
    unit = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    return np.asarray(origin, dtype=np.float64) + step * unit


def far_radius(center, size, origin=(0.0, 0.0), step=1.0):
    """Distance from ``center`` to the farthest outer pixel corner of a (w, h) grid (the frame
    itself by default): the largest radius a model must cover over it."""
    corners = frame_corners(size, origin, step)
    return float(np.max(np.hypot(*(corners - np.asarray(center, dtype=np.float64)).T)))


def frame_boundary(size, per_side=256):
    """Points along the outer edges of a (w, h) frame (pixel edges, -0.5 .. w - 0.5), as four
    (per_side, 2) arrays: left, right, top, bottom."""
    w, h = size
    xs = np.linspace(-0.5, w - 0.5, per_side)
    ys = np.linspace(-0.5, h - 0.5, per_side)
    left = np.column_stack([np.full_like(ys, -0.5), ys])
    right = np.column_stack([np.full_like(ys, w - 0.5), ys])
    top = np.column_stack([xs, np.full_like(xs, -0.5)])
    bottom = np.column_stack([xs, np.full_like(xs, h - 0.5)])
    return left, right, top, bottom


def grid_for_box(box, size, fit_inside):
    """(origin, step) showing the box (x0, y0, x1, y1) centred in a (w, h) output: all of it
    (fit_inside=False: step large enough) or filled by it (True: step small enough)."""
    w, h = size
    x0, y0, x1, y1 = box
    sx, sy = (x1 - x0) / w, (y1 - y0) / h
    step = min(sx, sy) if fit_inside else max(sx, sy)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    origin = centre - step * (np.array([w, h], dtype=np.float64) - 1) / 2
    return origin, float(step)


def grid_is_covered(model, size, origin, step, src_size, samples=256):
    """True when every point of the output grid's boundary has a source inside the source
    frame, and so does a dense set of radii out to the grid's farthest corner (validity of a
    radial inverse depends only on the radius)."""
    w, h = size
    sw, sh = src_size
    pts = np.concatenate(frame_boundary((w, h), samples)) * step + origin
    src = model.distort_points(pts)
    inside = (np.isfinite(src).all(axis=1) & (src[:, 0] >= -0.5) & (src[:, 0] <= sw - 0.5)
              & (src[:, 1] >= -0.5) & (src[:, 1] <= sh - 0.5))
    if not inside.all():
        return False
    center = getattr(model, "center", None)
    if center is not None:
        r_far = far_radius(center, (w, h), origin, step)
        radii = np.linspace(0, r_far, 4 * samples)
        probe = np.column_stack([center[0] + radii, np.full_like(radii, center[1])])
        if not np.isfinite(model.distort_points(probe)).all():
            return False
    return True


def output_grid(model, size, mode="same", out_size=None):
    """(origin, step) of the output grid for output mode ``mode``.

    same: the input grid itself (origin (0, 0), step 1), as the reference code.
    fit:  the whole source frame is visible (bounding box of its undistorted boundary).
    crop: the largest scale at which every output pixel has a valid source inside the frame.

    Parameters
    ----------
    model : RadialModel (or any model with undistort_points / distort_points)
    size : (w, h)
        Source size, pixels.
    out_size : (w, h) or None
        Output size (``size`` when None); ``same`` keeps the input's grid over it.
    """
    choice(mode, "output", OUTPUT_MODES)
    out_size = size if out_size is None else out_size
    if mode == "same":
        return np.zeros(2), 1.0
    sides = [model.undistort_points(p) for p in frame_boundary(size)]
    if not np.isfinite(np.concatenate(sides)).all():
        raise ValueError(f"output={mode!r}: the model sends part of the frame boundary to "
                         "infinity; expected a model defined over the whole image")
    return grid_from_boundary(sides, out_size, mode, lambda origin, step: grid_is_covered(
        model, out_size, origin, step, size))


def grid_from_boundary(sides, size, mode, is_covered):
    """(origin, step) of the ``fit`` or ``crop`` grid of a (w, h) output, from the undistorted
    frame boundary ``sides`` = (left, right, top, bottom) point arrays (N, 2).

    fit: the bounding box of the boundary; crop: its inner box, shrunk about its centre until
    ``is_covered(origin, step)`` (every output pixel has a source in the frame)."""
    left, right, top, bottom = sides
    if mode == "fit":
        allpts = np.concatenate(sides)
        box = (allpts[:, 0].min(), allpts[:, 1].min(), allpts[:, 0].max(), allpts[:, 1].max())
        return grid_for_box(box, size, fit_inside=False)
    box = np.array([left[:, 0].max(), top[:, 1].max(), right[:, 0].min(), bottom[:, 1].min()])
    if not (box[2] > box[0] and box[3] > box[1]):
        raise ValueError("output='crop': the undistorted frame has no inner rectangle; "
                         "expected a model that keeps the frame's interior together")
    centre = np.tile([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2], 2)
    for _ in range(200):
        origin, step = grid_for_box(box, size, fit_inside=True)
        if is_covered(origin, step):
            return origin, step
        box = centre + 0.99 * (box - centre)
    raise ValueError("output='crop': found no rectangle whose every pixel has a source; "
                     "expected a model invertible near the centre")

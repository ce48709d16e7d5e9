"""Rendered chessboard views with exactly known corners, for measuring corner detectors and
calibrations on truth: perspective, lens distortion, blur, vignetting, noise. Host maths only.

Each sample of a supersampled grid is traced back through the camera (iterative undistortion,
ray-plane intersection) to the board; its grey level is the checker pattern with edges
smoothed over one sample (so the pattern is not aliased); the supersampled image is blurred,
averaged down to pixels, shaded, noised and quantised. The corners are the board's inner
corners projected forward through the same camera (exact up to the 1e-12 px of the inverse).
"""
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.special import erf

from ..models.camera import CameraModel  # noqa: F401 (CameraModel: doctest)
from ..models.rotations import rodrigues


@dataclass(frozen=True)
class RenderedView:
    """A rendered chessboard view.

    Attributes
    ----------
    image : (h, w) uint8
    corners : (cols * rows, 2) float64 true pixels of the inner corners, row-major as
        :func:`gpudist.calib.find_chessboard` orders them
    rvec, tvec : (3,) board -> camera pose (board units)
    """

    image: np.ndarray
    corners: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray


def _bilinear(grid, h, w, ss):
    """Values of a (h + 2, w + 2, ...) grid on the pixel centres -1 .. w, -1 .. h at the
    samples of an ``ss`` x ``ss`` supersampled (h ss, w ss) grid."""
    f = (np.arange(ss) + 0.5) / ss - 0.5                        # sample offsets in a pixel
    frac = np.where(f < 0, 1 + f, f)
    i0 = np.arange(h)[:, None] + (f >= 0)                       # (h, ss): lower padded row
    a = frac[None, :, None, None]
    rows = ((1 - a) * grid[i0] + a * grid[i0 + 1]).reshape(h * ss, w + 2, -1)
    j0 = np.arange(w)[:, None] + (f >= 0)                       # (w, ss)
    b = frac[None, None, :, None]
    return ((1 - b) * rows[:, j0] + b * rows[:, j0 + 1]).reshape(h * ss, w * ss, -1)


def _board_coordinates(camera, R, t, size, ss):
    """Board-plane coordinates (u, v) in board units of every sample of an ``ss`` x ``ss``
    supersampled grid of pixels ((h ss, w ss, 2); NaN where the ray misses the board's
    side), and the board units per pixel along each (for the edge smoothing). Sample
    (i, j) sits at pixel ((j + 0.5) / ss - 0.5, (i + 0.5) / ss - 0.5).

    The undistortion (iterative, exact) is computed on the pixel centres of a grid one pixel
    wider than the image and is bilinear in between (the lens map is smooth: the
    interpolation error stays below 1e-3 px for mild distortion, tests hold it); the
    ray-plane intersection is exact at every sample."""
    w, h = size
    xs, ys = np.arange(-1.0, w + 1), np.arange(-1.0, h + 1)
    px = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    xy, _ = camera.undistort(camera.to_normalized(px), tol=1e-12)
    xy = _bilinear(xy.reshape(h + 2, w + 2, 2), h, w, ss)
    origin = -R.T @ t                                           # camera centre, board frame
    # R^T (x, y, 1): the ray in the board frame
    ray = xy[..., 0:1] * R[0] + xy[..., 1:2] * R[1] + R[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -origin[2] / ray[..., 2]
    lam[~(lam > 0)] = np.nan
    uv = origin[:2] + lam[..., None] * ray[..., :2]
    # units per pixel: the samples are 1 / ss pixel apart
    scale = np.hypot(*np.gradient(uv, axis=(0, 1))) * ss
    return uv, scale


#: radius of a marker dot, in squares
MARKER_RADIUS = 0.25


def _checker(uv, scale, pattern, ss, margin, markers=()):
    """Checker value in [-1, 1] per sample (inner corner (i, j) at (u, v) = (i, j), square
    units): sign(sin(pi u)) sign(sin(pi v)) with each factor's edge smoothed by erf over
    about one sample (``scale``: board units per pixel); +1 (white) on the margin around the
    squares, NaN (background) beyond it."""
    cols, rows = pattern
    u, v = uv[..., 0], uv[..., 1]
    out = np.ones(u.shape)
    for k, last in ((0, cols - 1), (1, rows - 1)):
        a = uv[..., k]
        frac = a - np.floor(a)
        # to the nearest inner line (the squares' outer border is a hard edge to the margin)
        d = np.where(a < 0, -a, np.where(a > last, a - last, np.minimum(frac, 1.0 - frac)))
        with np.errstate(invalid="ignore", divide="ignore"):
            out *= np.where(np.floor(a) % 2 == 0, 1.0, -1.0) * erf(d / scale[..., k] * ss)
    # a dot of the other colour at the centre of square (ci, cj) (the square whose
    # bottom-right inner corner is (ci, cj)): white squares are those with ci + cj even
    for ci, cj in markers:
        colour = -1.0 if (ci + cj) % 2 == 0 else 1.0
        d = np.hypot(u - (ci - 0.5), v - (cj - 0.5))
        with np.errstate(invalid="ignore"):
            dot = 0.5 * (1.0 + erf((MARKER_RADIUS - d) / scale.mean(axis=-1) * ss))
        dot = np.where(np.isfinite(dot), dot, 0.0)
        out = out * (1.0 - dot) + colour * dot
    inside = (u > -1) & (u < cols) & (v > -1) & (v < rows)
    on_board = (u > -1 - margin) & (u < cols + margin) & (v > -1 - margin) & \
        (v < rows + margin)
    out = np.where(inside, out, 1.0)
    out[~on_board | ~np.isfinite(u)] = np.nan
    return out


def render_chessboard(camera, rvec, tvec, pattern, blur=0.7, noise=2.0, vignetting=0.3,
                      levels=(40.0, 215.0), background=120.0, supersample=4, margin=0.6,
                      seed=0, markers=()):
    """Render a chessboard seen by ``camera`` from pose (rvec, tvec).

    >>> cam = CameraModel([[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]], (-0.2, 0.05),
    ...                   (320, 240))
    >>> view = render_chessboard(cam, (0.2, -0.3, 0.05), (-3.5, -2.5, 14.0), (8, 6))
    >>> view.image.shape, view.corners.shape
    ((240, 320), (48, 2))

    Parameters
    ----------
    camera : CameraModel with an image_size (w, h)
    rvec, tvec : (3,) board -> camera; board units are squares (inner corner (i, j) at
        (i, j, 0), as :func:`gpudist.calib.board_points` with square 1)
    pattern : (cols, rows) inner corners
    blur : Gaussian blur sigma, pixels (on top of the one-pixel box of the sensor)
    noise : Gaussian noise sigma, grey levels
    vignetting : relative darkening at the image corners (cos^4-like falloff 1 - v r^2)
    levels : (black, white) grey levels; background : grey level off the board
    supersample : samples per pixel side
    margin : white border around the squares, in squares
    seed : noise seed
    markers : squares (ci, cj) with a dot of the other colour at their centre (OpenCV's
        radon checkerboard; square (ci, cj) has inner corner (ci, cj) at its bottom right,
        :mod:`gpudist.calib.partial`)

    Returns
    -------
    RenderedView
    """
    if camera.image_size is None:
        raise ValueError("camera: expected a CameraModel with an image_size, got None")
    rvec = np.asarray(rvec, dtype=np.float64)
    tvec = np.asarray(tvec, dtype=np.float64)
    cols, rows = pattern
    size = camera.image_size
    ss = int(supersample)
    uv, scale = _board_coordinates(camera, rodrigues(rvec), tvec, size, ss)
    c = _checker(uv, scale, (cols, rows), ss, margin, markers)
    black, white = levels
    img = np.where(np.isnan(c), background, black + (white - black) * 0.5 * (c + 1.0))
    if blur > 0:
        img = gaussian_filter(img, blur * ss, mode="nearest")
    w, h = size
    img = img.reshape(h, ss, w, ss).mean(axis=(1, 3))            # the pixel's box
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 +
                                                               ((h - 1) / 2) ** 2)
    img = img * (1.0 - vignetting * r2)
    img = img + np.random.default_rng(seed).normal(scale=noise, size=img.shape)
    j, i = np.mgrid[0:rows, 0:cols]
    board = np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]).astype(np.float64)
    corners = camera.project(board, rvec, tvec)
    return RenderedView(np.clip(np.rint(img), 0, 255).astype(np.uint8), corners, rvec, tvec)


def random_views(camera, pattern, n_views, seed=0, fill=(0.45, 0.8), tilt=(10.0, 45.0),
                 **render_options):
    """``n_views`` renders of the board from seeded random poses whose corners all lie inside
    the image (at least 2 squares' worth from its border), board filling ``fill`` of the
    image width, tilted ``tilt`` degrees."""
    rng = np.random.default_rng(seed)
    cols, rows = pattern
    w, h = camera.image_size
    centre = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0, 0.0])
    out = []
    for _ in range(200 * n_views):
        if len(out) == n_views:
            break
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        axis /= np.linalg.norm(axis)
        rvec = axis * np.deg2rad(rng.uniform(*tilt))
        R = rodrigues(rvec)
        depth = camera.fx * (cols + 1) / (rng.uniform(*fill) * w)
        off = rng.uniform(-0.15, 0.15, size=2) * depth * np.array([w, h]) / camera.fx
        t = np.array([off[0], off[1], depth]) - R @ centre
        j, i = np.mgrid[-1:rows + 1, -1:cols + 1]
        outline = np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]).astype(float)
        uv = camera.project(outline, rvec, t)
        if np.all(np.isfinite(uv)) and np.all((uv > 4) & (uv < np.array([w, h]) - 5)):
            out.append(render_chessboard(camera, rvec, t, pattern,
                                         seed=int(rng.integers(2 ** 31)), **render_options))
    if len(out) < n_views:
        raise ValueError(f"expected {n_views} views of the board inside the image, found "
                         f"only {len(out)} poses")
    return out


"""Synthetic planar-calibration data shared by the calibration tests: a known camera, a
board and seeded random poses (host maths only)."""
import numpy as np

from gpudist.models.camera import CameraModel
from gpudist.models.rotations import rodrigues

K_TRUE = np.array([[820.0, 0.0, 331.0], [0.0, 805.0, 247.0], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.28, 0.11, 0.0012, -0.0008, -0.02])
SIZE = (640, 480)


def board(cols=10, rows=7, square=30.0):
    j, i = np.mgrid[0:rows, 0:cols]
    return np.column_stack([i.ravel() * square, j.ravel() * square]).astype(np.float64)


def poses(rng, n_views, board_pts, camera):
    """Seeded views whose board fills a good part of the image, tilted 15-45 degrees."""
    centre = board_pts.mean(axis=0)
    out = []
    while len(out) < n_views:
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        axis /= np.linalg.norm(axis)
        angle = np.deg2rad(rng.uniform(15, 45))
        rvec = axis * angle
        R = rodrigues(rvec)
        dist = rng.uniform(450, 700)
        off = rng.uniform(-60, 60, size=2)
        # board centre at (off, dist) in the camera frame
        t = np.array([off[0], off[1], dist]) - R @ np.array([centre[0], centre[1], 0.0])
        uv = camera.project(board_pts, rvec, t)
        w, h = camera.image_size
        if np.all((uv[:, 0] > 5) & (uv[:, 0] < w - 6) & (uv[:, 1] > 5) & (uv[:, 1] < h - 6)):
            out.append((rvec, t, uv))
    return out


def dataset(seed=7, n_views=8, K=K_TRUE, dist=DIST_TRUE, noise=0.0):
    rng = np.random.default_rng(seed)
    cam = CameraModel(K, dist, SIZE)
    pts = board()
    views = poses(rng, n_views, pts, cam)
    images = [uv + rng.normal(scale=noise, size=uv.shape) if noise else uv
              for _, _, uv in views]
    return cam, pts, views, images

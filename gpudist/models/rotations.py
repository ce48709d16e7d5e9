"""Rotations: the rotation matrix of a rotation vector (Rodrigues) and back."""
import numpy as np

from .._checks import as_finite_vector


def rodrigues(rvec):
    """Rotation matrix of a rotation vector (axis * angle, radians): (3,) -> (3, 3)."""
    v = as_finite_vector(rvec, "rvec", length=3)
    theta = np.linalg.norm(v)
    if theta < 1e-300:
        return np.eye(3)
    k = v / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * (kx @ kx)


def rotation_vector(R):
    """Rotation vector of a rotation matrix (inverse of :func:`rodrigues`), angle in [0, pi].

    theta = atan2(|w| / 2, (tr R - 1) / 2) with w the axial vector of R - R^T; the axis is
    w / |w| up to pi / 2 and, beyond, the dominant column of k k^T = (sym(R) - cos I) /
    (1 - cos) (well conditioned near pi), signed by w.
    """
    R = np.asarray(R, dtype=np.float64)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s, c = np.linalg.norm(w) / 2.0, (np.trace(R) - 1.0) / 2.0
    theta = np.arctan2(s, c)
    if theta < 1e-8:
        return 0.5 * w
    if c >= 0:
        return w * (theta / (2.0 * s))
    kk = ((R + R.T) / 2.0 - c * np.eye(3)) / (1.0 - c)
    i = int(np.argmax(np.diag(kk)))
    axis = kk[:, i] / np.sqrt(kk[i, i])
    if np.dot(axis, w) < 0:
        axis = -axis
    return axis * theta

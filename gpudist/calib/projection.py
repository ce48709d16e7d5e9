"""Step 2 of the seed note: each view's projection matrix P_i (3 x 4) by normalised DLT on the
control points undistorted with the calibrated lens (eq. 27), then refined.

Host maths only. For a planar target (Z = 0) the DLT determines the columns 1, 2, 4 of P (the
plane homography); the third column, invisible in the data, is completed from the calibrated A
as P ~ A [r1 r2 r1 x r2 t].
"""
import numpy as np

from .dlt import dlt, refine
from .homography import find_homographies, find_homography


def project_with(P, X):
    """Pixels (N, 2) of 3-D points (N, 3) through P (3, 4)."""
    q = np.column_stack([X, np.ones(len(X))]) @ P.T
    return q[:, :2] / q[:, 2:3]


def dlt_projection(X, u):
    """Normalised DLT of P (3, 4) from N >= 6 non-coplanar 3-D points X (N, 3) and pixels
    u (N, 2) (Hartley & Zisserman, algorithm 7.1; :func:`gpudist.calib.dlt.dlt`);
    ||P||_F = 1."""
    return dlt(X, u)


def refine_projection(P, X, u):
    """Least-squares refinement of a full P (11 degrees of freedom: the entry of largest
    magnitude held) minimising the reprojection error |u - P(X)|^2 (pixels^2;
    :func:`gpudist.calib.dlt.refine`); ||P||_F = 1."""
    return refine(P, X, u)


def _oriented(P, X):
    """P with the sign that gives the points positive depth."""
    w = np.column_stack([X, np.ones(len(X))]) @ P[2]
    return -P if np.median(w) < 0 else P


def projection_matrix(object_points, undistorted_points, K=None):
    """P (3, 4) of one view, ||P||_F = 1, points in front (positive third coordinate).

    Parameters
    ----------
    object_points : (N, 3) or (N, 2) (plane Z = 0)
    undistorted_points : (N, 2) ideal pixels (lens distortion removed)
    K : (3, 3), needed for a planar target (the third column of P), ignored otherwise
    """
    X = np.asarray(object_points, dtype=np.float64)
    if X.shape[1] == 2:
        X = np.column_stack([X, np.zeros(len(X))])
    u = np.asarray(undistorted_points, dtype=np.float64)
    if np.all(X[:, 2] == 0):
        if K is None:
            raise ValueError("K: expected the camera matrix for a planar target (the DLT "
                             "cannot see the third column of P), got None")
        H = find_homography(X[:, :2], u)                        # DLT + refinement
        M = np.linalg.solve(K, H)
        # the sign of l puts the plane in front of the camera (t_z = l m3_z > 0)
        lam = np.sign(M[2, 2]) / np.sqrt(np.linalg.norm(M[:, 0]) * np.linalg.norm(M[:, 1]))
        # P ~ K [l m1, l m2, l^2 m1 x m2, l m3] = l [h1, h2, l K (m1 x m2), h3]
        p3 = lam * (K @ np.cross(M[:, 0], M[:, 1]))
        P = np.column_stack([H[:, 0], H[:, 1], p3, H[:, 2]])
    else:
        P = refine_projection(dlt_projection(X, u), X, u)
    P = _oriented(P / np.linalg.norm(P), X)
    return P


def compare_up_to_scale(P, Q):
    """Relative difference |P/|P| - s Q/|Q||_F, s = +-1 the best sign."""
    a = P / np.linalg.norm(P)
    b = Q / np.linalg.norm(Q)
    return float(min(np.linalg.norm(a - b), np.linalg.norm(a + b)))


def planar_projection_matrices(plane_points, undistorted_points, K, start=None):
    """:func:`projection_matrix` of many views of a planar target at once (the homographies
    by :func:`gpudist.calib.homography.find_homographies`).

    Parameters
    ----------
    plane_points : sequence of V (N_i, 2) target points (Z = 0)
    undistorted_points : sequence of V (N_i, 2) ideal pixels
    K : (3, 3)
    start : (V, 3, 3), optional
        Homographies near the solution (e.g. K [r1 r2 t] of a calibration), where their
        refinement starts.

    Returns
    -------
    (V, 3, 4), each ||P||_F = 1 with the points in front.
    """
    H = find_homographies(plane_points, undistorted_points, start=start)
    M = np.linalg.solve(K, H)
    # P ~ K [l m1, l m2, l^2 m1 x m2, l m3] = l [h1, h2, l K (m1 x m2), h3], sign(l) = that
    # of m3_z (t_z > 0)
    lam = np.sign(M[:, 2, 2]) / np.sqrt(np.linalg.norm(M[:, :, 0], axis=1) *
                                        np.linalg.norm(M[:, :, 1], axis=1))
    p3 = lam[:, None] * (np.cross(M[:, :, 0], M[:, :, 1]) @ K.T)
    P = np.stack([H[:, :, 0], H[:, :, 1], p3, H[:, :, 2]], axis=2)
    P /= np.linalg.norm(P, axis=(1, 2))[:, None, None]
    # the sign that gives the points positive depth (as _oriented, per view)
    counts = [len(p) for p in plane_points]
    X = np.concatenate(plane_points)
    view = np.repeat(np.arange(len(P)), counts)
    w = np.einsum("nj,nj->n", P[view][:, 2, [0, 1, 3]], np.column_stack([X, np.ones(len(X))]))
    if len(set(counts)) == 1:
        med = np.median(w.reshape(len(P), -1), axis=1)
    else:
        med = np.array([np.median(part) for part in np.split(w, np.cumsum(counts)[:-1])])
    return P * np.where(med < 0, -1.0, 1.0)[:, None, None]


def compare_up_to_scale_many(P, Q):
    """:func:`compare_up_to_scale` of (V, 3, 4) stacks: (V,)."""
    a = P / np.linalg.norm(P, axis=(1, 2))[:, None, None]
    b = Q / np.linalg.norm(Q, axis=(1, 2))[:, None, None]
    return np.minimum(np.linalg.norm(a - b, axis=(1, 2)), np.linalg.norm(a + b, axis=(1, 2)))

"""The result of a calibration: the camera, the per-view poses and projection matrices, the
reprojection errors and the parameters' standard deviations, with a printable report."""
from dataclasses import dataclass, field

import numpy as np

from ..models.camera import CameraModel


@dataclass(eq=False)
class CalibrationResult:
    """What :func:`gpudist.calibrate` returns.

    Attributes
    ----------
    camera : CameraModel (FisheyeModel for model="fisheye")
    K : (3, 3) camera matrix; dist : (5,) k1, k2, p1, p2, k3 (OpenCV order; fisheye: (4,)
        k1..k4, cv::fisheye's D)
    rms : float
        sqrt of the mean squared 2-D reprojection error over all points, pixels (OpenCV's).
    per_view_rms : (V,) the same per view
    R : (V, 3, 3), rvecs : (V, 3), t : (V, 3): target -> camera, X_c = R X + t
    P : (V, 3, 4) projection matrices by DLT on the undistorted points, ||P||_F = 1
    projection_rms : (V,) reprojection error of P_i on the undistorted points, pixels
    projection_deviation : (V,) |P_i - s A [R_i t_i]| after normalising both (up to scale)
    std : dict name -> standard deviation (fx, fy, cx, cy, skew, k1, k2, p1, p2, k3; 0 when
        held fixed); std_extrinsics : (V, 6) of (rvec, t)
    names : view names; rejected : views left out before calibration (name -> reason);
    detectors : view name -> the chessboard detector that found it (image calibration)
    dropped : view name -> {corner index: reason} for corners left out of a found view
    partial : view name -> corners used, for views showing part of the board
    image_points : list of (N_i, 2) the observed pixels; residuals : list of (N_i, 2)
        projected minus observed, pixels
    covariance_named : (10, 10) covariance of (fx, fy, cx, cy, skew, k1, k2, p1, p2, k3)
        (zero rows and columns for those held fixed)
    covariance : (n_params, n_params) covariance of every free parameter (the global ones,
        then 6 per view), assembled on first use from ``covariance_fn``
    """

    camera: CameraModel
    rms: float
    per_view_rms: np.ndarray
    rvecs: np.ndarray
    tvecs: np.ndarray
    R: np.ndarray
    P: np.ndarray
    projection_rms: np.ndarray
    projection_deviation: np.ndarray
    std: dict
    std_extrinsics: np.ndarray
    names: list
    distortion: str
    fixed: dict
    n_points: int
    iterations: int
    initial_K: np.ndarray
    covariance_fn: object
    homographies: np.ndarray
    rejected: dict = field(default_factory=dict)
    detectors: dict = field(default_factory=dict)
    dropped: dict = field(default_factory=dict)
    partial: dict = field(default_factory=dict)
    image_points: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    covariance_named: np.ndarray = None
    _covariance: np.ndarray = field(default=None, init=False, repr=False)

    @property
    def covariance(self):
        if self._covariance is None:
            self._covariance = self.covariance_fn()
        return self._covariance

    @property
    def K(self):
        return self.camera.K.copy()

    @property
    def dist(self):
        return self.camera.dist.copy()

    @property
    def t(self):
        return self.tvecs

    @property
    def image_size(self):
        return self.camera.image_size

    def report(self):
        """A human-readable summary: K, dist, rms, per-view rms, std devs, rejected views."""
        c = self.camera
        s = self.std
        lines = [f"camera calibration: {len(self.names)} views, {self.n_points} points, "
                 f"image {c.image_size[0]}x{c.image_size[1]}, distortion {self.distortion}, "
                 f"fixed: {', '.join(k for k, v in self.fixed.items() if v) or 'nothing'}",
                 f"rms reprojection error: {self.rms:.6f} px"]
        lines.append("intrinsics (value +- std):")
        for name, val in (("fx", c.fx), ("fy", c.fy), ("cx", c.cx), ("cy", c.cy),
                          ("skew", c.skew)):
            lines.append(f"  {name:5s} {val:14.6f} +- {s[name]:.6f}")
        lines.append("distortion (value +- std):")
        dist_names = ("k1", "k2", "k3", "k4") if self.distortion == "fisheye" else \
            ("k1", "k2", "p1", "p2", "k3")
        for name, val in zip(dist_names, c.dist):
            lines.append(f"  {name:5s} {val:14.8f} +- {s[name]:.8f}")
        K = c.K
        lines.append("K = " + np.array2string(K, precision=6, suppress_small=True,
                                              separator=", ").replace("\n", "\n    "))
        lines.append("per view: rms (px), P rms on undistorted points (px), |P - A[R t]|")
        width = max(len(n) for n in self.names)
        for n, r, pr, pd in zip(self.names, self.per_view_rms, self.projection_rms,
                                self.projection_deviation):
            lines.append(f"  {n:{width}s}  {r:.6f}  {pr:.6f}  {pd:.2e}")
        if self.partial:
            lines.append(f"partial views ({len(self.partial)}): " + ", ".join(
                f"{n} ({k} corners)" for n, k in self.partial.items()))
        if self.rejected:
            lines.append(f"rejected views ({len(self.rejected)}):")
            for n, why in self.rejected.items():
                lines.append(f"  {n}: {why}")
        else:
            lines.append("rejected views: none")
        return "\n".join(lines)

    def __repr__(self):
        return (f"CalibrationResult(rms={self.rms:.6g}, views={len(self.names)}, "
                f"camera={self.camera!r})")

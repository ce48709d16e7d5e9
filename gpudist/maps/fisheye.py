"""The map of a FisheyeModel on the device (kernels/fisheye_map.cl): closed form per output
pixel, with a rectification R and a new projection N (cv::fisheye::initUndistortRectifyMap)."""
import numpy as np

from ..cl.engine import round_up
from . import camera


def fisheye_parameters(model, N, R=None):
    """The 27 doubles of fisheye_map: N^-1, R^T, fx, skew, cx, fy, cy, k1..k4."""
    RT = np.eye(3) if R is None else np.asarray(R, dtype=np.float64).T
    return np.concatenate([np.linalg.inv(N).ravel(), RT.ravel(),
                           [model.fx, model.skew, model.cx, model.fy, model.cy],
                           model.D]).astype(np.float64)


def grid(u):
    """The output grid of a pinhole camera (:func:`gpudist.maps.camera.grid`)."""
    return camera.grid(u)


def build(u):
    """Fill the DistortionMap ``u`` with the source of every output pixel of its (w, h) grid
    of camera matrix ``u.new_camera_matrix`` seen through rotation ``u.R`` (None: identity)."""
    w, h = u.out_size
    kernel = u.kernel("fisheye_map.cl", "fisheye_map")
    prm = fisheye_parameters(u.model, u.new_camera_matrix, u.R)
    u.run(kernel, (round_up(w, 16), round_up(h, 4)), (16, 4), u.buffer, np.int32(w),
          np.int32(h), u.to_device(prm), np.float64(u.model.theta_max), label="fisheye_map")

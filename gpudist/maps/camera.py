"""The map of a CameraModel on the device (kernels/camera_map.cl): the forward pinhole camera with
OpenCV's distortion per output pixel, in closed form; and the output grid of a pinhole camera."""
import numpy as np

from ..cl.engine import round_up
from ..models.pinhole import as_camera_matrix

#: output pixels per work-item of camera_map (kernels/camera_map.cl, LANES)
LANES = 8


def grid(u):
    """A camera's output grid (origin, step) on the DistortionMap ``u``: P's left 3x3 block or
    the new camera matrix N given, else that of the output mode
    (:meth:`PinholeModel.output_camera_matrix`, seen through R), kept in
    ``u.new_camera_matrix``."""
    if u.P is not None:
        if u.given_camera_matrix is not None:
            raise ValueError("P: expected either P or new_camera_matrix, got both")
        u.new_camera_matrix = u.P
    elif u.given_camera_matrix is not None:
        u.new_camera_matrix = as_camera_matrix(u.given_camera_matrix, "new_camera_matrix")
    else:
        u.new_camera_matrix = u.model.output_camera_matrix(u.size, u.output, u.out_size, u.R)
    return u.model.grid_of(u.new_camera_matrix)


def cl_defines(model, hinv=None):
    """The build options of kernels/camera_map.cl for ``model``: the terms it uses, and
    whether the output rays ``hinv`` (N R)^-1 need the projective division (not when its last
    row is exactly (0, 0, 1))."""
    affine = hinv is not None and np.array_equal(hinv[2], (0.0, 0.0, 1.0))
    return dict(DIST_TERMS=model.dist.size, PROJECTIVE=0 if affine else 1)


def build(u):
    """Fill the DistortionMap ``u``: the forward pinhole camera with OpenCV's distortion per
    output pixel, through (N R)^-1 (kernels/camera_map.cl)."""
    m = u.model
    NR = u.new_camera_matrix if u.R is None else u.new_camera_matrix @ u.R
    tilt = np.eye(3) if m.tilt is None else m.tilt
    hinv = np.linalg.inv(NR)
    prm = np.concatenate([hinv.ravel(), [m.fx, m.skew, m.cx, m.fy, m.cy],
                          m.dist_full, tilt.ravel()]).astype(np.float64)
    kernel = u.kernel("camera_map.cl", "camera_map", **cl_defines(m, hinv))
    w, h = u.out_size
    u.run(kernel, (round_up(-(-w // LANES), 8), round_up(h, 4)), (8, 4), u.buffer, np.int32(w),
          np.int32(h), u.to_device(prm), np.float64(m.fold_radius2), label="camera_map")

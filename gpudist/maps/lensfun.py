"""The map of a LensfunModel on the device (kernels/lensfun_map.cl): closed form per output
pixel of an (origin, step) grid (lensfun's models map undistorted to distorted radii)."""
import numpy as np
import pyopencl.cltypes as cltypes

from ..cl.engine import round_up

#: LensfunModel.kind -> LENSFUN_KIND of the kernel
KIND_CODES = {"poly3": 0, "poly5": 1, "ptlens": 2}


def build(u):
    """Fill the DistortionMap ``u`` with the source of every output pixel of its (w, h) grid
    'pixel p shows the undistorted point origin + step p'."""
    model, origin, step = u.model, u.origin, u.step
    w, h = u.out_size
    terms = np.zeros(4)
    terms[:model.terms.size] = model.terms
    ru_max = model.max_radius / model.scale
    kernel = u.kernel("lensfun_map.cl", "lensfun_map", LENSFUN_KIND=KIND_CODES[model.kind])
    u.run(kernel, (round_up(w, 16), round_up(h, 4)), (16, 4), u.buffer, np.int32(w),
          np.int32(h), cltypes.make_double2(*origin), np.float64(step),
          cltypes.make_double2(*model.center), np.float64(1.0 / model.scale),
          cltypes.make_double4(*terms), np.float64(ru_max), label="lensfun_map")

"""The map of a RadialModel on the device (kernels/radial_map.cl): the per-pixel inverse of the
radial model, a certified interpolant of it where the model is smooth over the output grid,
else solved per pixel guided by a table of the selected roots over the grid's radii."""
import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from ..cl.engine import round_up
from ..framing import far_radius
from ..models.radial import LAMBDA_MAX

#: radii in the table that guides the per-pixel root solve of the radial map, and the pixels of
#: a row each work-item of its full-selection pass scans
RADIUS_TABLE_SIZE = 4096
FULL_SPAN = 64
#: output pixels per work-item of radial_map / radial_map_even (LANES of the kernel)
LANES = 8
#: cells of the table the interpolated map reads (32 bytes each: 32 KiB, L1-sized) and the
#: largest error of its interpolant, checked at t = 1/4, 1/2, 3/4 of every cell (px, in the
#: source radius; the float32 map rounds by up to 1e-6 px at 16 px, 6e-5 px at 1000 px)
HERMITE_CELLS = 1024
HERMITE_TOL_PX = 1e-8
#: pixels per lane group of radial_hermite_map_grouped that read one cell, widest first
GROUPS = (8, 4)


def cl_defines(model):
    """The build options of kernels/radial_map.cl for ``model``: its structure."""
    return dict(NCOEF=model.coeffs.size, MODEL_KIND=0 if model.kind == "polynomial" else 1)


def build(u):
    """Per-pixel inverse of the radial model (kernels/radial_map.cl). Where a table of lambda
    (over the radius, or its square for an even model) is smooth enough, on one interval of
    monotony per cell, each pixel evaluates its Hermite interpolant (:func:`build_interpolated`);
    elsewhere every pixel solves its own root guided by a table of the roots, and the pixels it
    cannot take run the full selection (:func:`build_solved`). ``u``: the DistortionMap to fill
    (its model, output grid and buffer)."""
    model = u.model
    even = not np.any(model.coeffs[1::2])
    k_buf = u.to_device(model.coeffs.astype(np.float64))
    iv = np.ascontiguousarray(model.monotone_intervals(), dtype=np.float64)
    iv_buf = u.to_device(iv)
    r_max = max(far_radius(model.center, u.out_size, u.origin, u.step), 1.0)
    if not r_max < 1e12:
        raise ValueError(f"model: the output grid reaches {r_max:.3g} px from the distortion "
                         "centre; expected a centre within 1e12 px of the image")
    if not build_interpolated(u, even, k_buf, iv_buf, iv.shape[0], r_max):
        build_solved(u, even, k_buf, iv_buf, iv, r_max)


def build_interpolated(u, even, k_buf, iv_buf, n_iv, r_max):
    """The map from the cubic Hermite interpolant of lambda over HERMITE_CELLS cells
    (kernels/radial_map.cl, radial_hermite_*), when every cell keeps one interval of monotony
    and its interpolant is within HERMITE_TOL_PX of the root at its quarter points (the
    midpoint bounds the h^4 remainder); False (nothing written to the map) when some cell
    does not. Where every cell also passes on its widening by the reach of a lane group
    (:func:`group_reach`), each group of 8 (else 4) pixels reads one cell."""
    model = u.model
    defines = dict(cl_defines(model), EVEN=int(even))
    n = HERMITE_CELLS + 2       # the last cell, past the farthest corner, is never read
    ds = (r_max ** 2 if even else r_max) * (1 + 1e-9) / (n - 2)
    table, which, cells = u.empty(n * 16), u.empty(n * 4), u.empty(n * 32)
    status = np.empty(n - 1, np.uint8)
    status_buf = u.empty(status.nbytes)
    u.run(u.kernel("radial_map.cl", "radial_hermite_table", **defines), (round_up(n, 64),),
          (64,), table, which, np.int32(n), np.float64(ds), k_buf, iv_buf, np.int32(n_iv),
          np.float64(LAMBDA_MAX), label="radial_hermite_table")
    reach = [group_reach(g, even, u.step, r_max, ds) for g in (8, 4)]
    u.run(u.kernel("radial_map.cl", "radial_hermite_cells", **defines), (round_up(n, 64),),
          (64,), table, which, cells, status_buf, np.int32(n), np.float64(ds),
          np.float64(HERMITE_TOL_PX), k_buf, cltypes.make_double2(*reach),
          label="radial_hermite_cells")
    cl.enqueue_copy(u.queue, status, status_buf)      # blocking: the choice is the host's
    passed = np.bitwise_and.reduce(status[:-1])
    if not passed & 1:
        return False
    group = next((g for g, bit in ((8, 2), (4, 4)) if g in GROUPS and passed & bit), None)
    name = "radial_hermite_map" if group is None else "radial_hermite_map_grouped"
    if group is not None:
        defines["GROUP"] = group
    w, h = u.out_size
    u.run(u.kernel("radial_map.cl", name, **defines),
          (round_up(-(-w // LANES), 8), round_up(h, 8)), (8, 8), u.buffer, np.int32(w),
          np.int32(h), cltypes.make_double2(*u.origin), np.float64(u.step),
          cltypes.make_double2(*model.center), cells, np.int32(n), np.float64(1.0 / ds),
          label=name if group is None else f"{name} GROUP={group}")
    return True


def group_reach(group, even, step, r_max, ds):
    """How far (in cells) the s of ``group`` consecutive pixels of a row, spanning L = (group
    - 1) step, may lie from their centre s_c = (s_first + s_last) / 2. Both s are convex along
    the row. rh is 1-Lipschitz: |s - s_c| <= L / 2. u = rh^2 has |u_last - u_first| <= 2 r_max L
    and lies at most (L / 2)^2 below its chord: |s - s_c| <= r_max L + L^2 / 4. With a
    relative margin for rounding."""
    span = (group - 1) * step
    half = span * r_max + span ** 2 / 4 if even else span / 2
    return half / ds * (1 + 1e-6) + 1e-6


def build_solved(u, even, k_buf, iv_buf, iv, r_max):
    """Every pixel solves its root, guided by a table of the selected roots (in the radius, or
    in its square for an even model); the pixels it cannot take run the full selection."""
    model, origin, step = u.model, u.origin, u.step
    defines = cl_defines(model)
    w, h = u.out_size
    n = RADIUS_TABLE_SIZE
    # table spacing: in rh, or in rh^2 for an even model (covering the farthest corner)
    dr = (r_max ** 2 if even else r_max) * (1 + 1e-9) / (n - 2)
    table, which, cells = u.empty(n * 16), u.empty(n * 4), u.empty(n * (16 if even else 32))
    common = (k_buf, iv_buf, np.int32(iv.shape[0]), np.float64(LAMBDA_MAX))
    suffix = "_even" if even else ""
    u.run(u.kernel("radial_map.cl", "radial_table" + suffix, **defines), (round_up(n, 64),),
          (64,), table, which, np.int32(n), np.float64(dr), *common, label="radial_table")
    u.run(u.kernel("radial_map.cl", "radial_table_cells" + suffix), (round_up(n, 64),), (64,),
          table, which, cells, np.int32(n), label="radial_table_cells")
    groups = round_up(-(-w // LANES), 8)          # the map kernels' work-items per row
    slow = u.scratch((h, groups), np.uint8)
    geometry = (np.int32(w), np.int32(h), cltypes.make_double2(*origin), np.float64(step),
                cltypes.make_double2(*model.center), k_buf)
    u.run(u.kernel("radial_map.cl", "radial_map" + suffix, **defines),
          (groups, round_up(h, 8)), (8, 8), u.buffer, slow, *geometry, cells,
          np.int32(n), np.float64(dr), np.float64(1.0 / dr), label="radial_map")
    u.run(u.kernel("radial_map.cl", "radial_map_full", FULL_SPAN=FULL_SPAN, **defines),
          (round_up(-(-w // FULL_SPAN), 8), h), (8, 1), u.buffer, slow, np.int32(groups),
          *geometry, iv_buf, np.int32(iv.shape[0]), np.float64(LAMBDA_MAX),
          label="radial_map_full")

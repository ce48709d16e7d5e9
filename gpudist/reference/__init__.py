"""The CPU reference: plain numpy in float64, written independently of the kernels.

Every OpenCL kernel has its twin here, one module per subsystem; tests hold them together and
benchmarks time them.
"""
from .corners import corner_cost, corner_normal
from .edges import (edge_blur, edge_gradient, edge_grey, edge_histogram, edge_hysteresis,
                    edge_nms, edge_points, edges, hough_peaks, hough_votes)
from .maps import camera_map, fisheye_map, inverse_factor_roots, lensfun_map, radial_map
from .moments import basis_covariances, corrected_points, line_covariances, line_energy
from .planes import pack_plane_map, remap_plane_fixed, scale_map
from .resample import pack_taps, pack_weights, remap, to_dtype

__all__ = ["corner_cost", "corner_normal", "edge_blur", "edge_gradient", "edge_grey", "edge_histogram", "edge_hysteresis",
           "edge_nms", "edge_points", "edges", "hough_peaks", "hough_votes", "camera_map",
           "fisheye_map", "inverse_factor_roots", "lensfun_map", "radial_map",
           "basis_covariances", "corrected_points", "line_covariances", "line_energy",
           "pack_plane_map", "remap_plane_fixed", "scale_map", "pack_taps", "pack_weights", "remap",
           "to_dtype"]

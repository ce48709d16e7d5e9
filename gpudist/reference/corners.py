"""Float64 twins of kernels/corners.cl: the corner fit's per-corner sums, which are the host path
of the fit itself (gpudist.calib.corners.HostSums)."""
from ..calib.corners import HostSums


def corner_normal(image, theta, centre, radius):
    """Twin of corner_normal: per corner H (N, 9, 9), g (N, 9), cost (N,)."""
    return HostSums(image).normal(theta, centre, radius)


def corner_cost(image, theta, centre, radius):
    """Twin of corner_cost: per corner the cost and the sum of weights ((N,), (N,))."""
    return HostSums(image).cost(theta, centre, radius)

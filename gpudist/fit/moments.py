"""The host side of kernels/moments.cl: its work-group size and the per-line covariances
formed from the kernel's shifted sums."""
import numpy as np

#: work-group size of the moments kernel (at most) and points per work-item of one chunk
WG = 64
POINTS_PER_ITEM = 32


def work_group_size(nlane, local_mem_bytes, max_work_group=WG):
    """The moments kernel's work-group size: the largest power of two <= WG (and <=
    ``max_work_group``) whose local reduction buffer, NLANE doubles per work-item, fits in
    ``local_mem_bytes`` (many coefficients need 100+ lanes; GPUs offer 32-64 KiB)."""
    wg = WG
    while wg > 1 and (wg > max_work_group or nlane * wg * 8 > local_mem_bytes):
        wg //= 2
    return wg


def _covariances(n, sums, prods, nv):
    """Per-line covariance (L, nv, nv) from the shifted sums of the kernel's lanes."""
    mean = sums / n[:, None]
    second = np.empty((n.size, nv, nv))
    lane = 0
    for a in range(nv):
        for b in range(a, nv):
            second[:, a, b] = second[:, b, a] = prods[:, lane] / n
            lane += 1
    return second - mean[:, :, None] * mean[:, None, :]

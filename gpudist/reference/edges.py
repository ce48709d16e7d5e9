"""Float64 twins of the edge and Hough kernels (kernels/edges.cl, kernels/hough.cl)."""
import numpy as np


def edge_grey(image, channel_weights):
    """Grey float64 (h, w) image: sum_c w_c image_c (a 2-D image is returned as float64)."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 2:
        return img
    w = np.asarray(channel_weights, dtype=np.float64)[:img.shape[2]]
    return np.tensordot(img, w, axes=([2], [0]))


def edge_blur(grey, weights):
    """Separable convolution with the (2R + 1,) taps ``weights`` along x then y, borders
    replicated (clamp to edge)."""
    g = np.asarray(weights, dtype=np.float64)
    r = g.size // 2
    h, w = grey.shape
    pad = np.pad(grey, ((0, 0), (r, r)), mode="edge")
    rows = sum(g[t] * pad[:, t:t + w] for t in range(g.size))
    pad = np.pad(rows, ((r, r), (0, 0)), mode="edge")
    return sum(g[t] * pad[t:t + h, :] for t in range(g.size))


def edge_gradient(blur):
    """Central differences (gx, gy) with replicated borders and the magnitude: (h, w, 2), (h, w)."""
    p = np.pad(blur, 1, mode="edge")
    gx = 0.5 * (p[1:-1, 2:] - p[1:-1, :-2])
    gy = 0.5 * (p[2:, 1:-1] - p[:-2, 1:-1])
    return np.stack([gx, gy], axis=-1), np.hypot(gx, gy)


def edge_nms(grad, mag, border):
    """Candidates of non-maximum suppression along the axis nearest to the gradient: m where
    m > a and m >= b (a, b the magnitudes before and after on that axis) and m > 0, farther than
    ``border`` - 1 pixels from the frame; 0 elsewhere."""
    h, w = mag.shape
    horiz = np.abs(grad[..., 0]) >= np.abs(grad[..., 1])
    p = np.pad(mag, 1, mode="edge")
    a = np.where(horiz, p[1:-1, :-2], p[:-2, 1:-1])
    b = np.where(horiz, p[1:-1, 2:], p[2:, 1:-1])
    ys, xs = np.mgrid[0:h, 0:w]
    inside = (xs >= border) & (xs < w - border) & (ys >= border) & (ys < h - border)
    return np.where(inside & (mag > a) & (mag >= b) & (mag > 0), mag, 0.0)


def edge_histogram(cand, max_m, nbins):
    """Counts of the non-zero candidates in bins min(floor(m nbins / max_m), nbins - 1)."""
    m = cand[cand > 0]
    idx = np.minimum((m * (nbins / max_m)).astype(np.int64), nbins - 1)
    return np.bincount(idx, minlength=nbins)


def edge_hysteresis(cand, low, high):
    """Strong mask: the 8-connected components of {cand >= low} holding a pixel >= high."""
    from scipy import ndimage
    weak = cand >= low
    labels, n = ndimage.label(weak, structure=np.ones((3, 3), dtype=bool))
    keep = np.zeros(n + 1, dtype=bool)
    keep[np.unique(labels[cand >= high])] = True
    keep[0] = False
    return keep[labels]


def edge_points(strong, grad, mag, subpixel="parabola"):
    """Edge points of the strong pixels, row-major: (N, 4) (x, y, nx, ny) and (N,) pixel indices.

    The position moves along the axis nearest to the gradient by the vertex of the parabola
    through the three magnitudes on it (``"parabola"``) or through their logarithms
    (``"gaussian"``), clamped to [-0.5, 0.5]."""
    h, w = mag.shape
    ys, xs = np.nonzero(strong)
    m = mag[ys, xs]
    gx, gy = grad[ys, xs, 0], grad[ys, xs, 1]
    horiz = np.abs(gx) >= np.abs(gy)
    a = np.where(horiz, mag[ys, np.maximum(xs - 1, 0)], mag[np.maximum(ys - 1, 0), xs])
    b = np.where(horiz, mag[ys, np.minimum(xs + 1, w - 1)], mag[np.minimum(ys + 1, h - 1), xs])
    with np.errstate(divide="ignore", invalid="ignore"):
        if subpixel == "gaussian":
            la, lb = np.log(np.maximum(a, 1e-30) / m), np.log(np.maximum(b, 1e-30) / m)
        else:
            la, lb = a - m, b - m
        den = la + lb
        off = np.where(den < 0, 0.5 * (la - lb) / den, 0.0)
    off = np.clip(off, -0.5, 0.5)
    x = xs + np.where(horiz, off, 0.0)
    y = ys + np.where(horiz, 0.0, off)
    return np.column_stack([x, y, gx / m, gy / m]), ys * w + xs


def edges(image, sigma=1.5, channel_order="bgr", low=None, high=None, subpixel="parabola",
          border=None):
    """The whole edge stage in float64: (N, 4) (x, y, nx, ny), (N,) magnitudes, (N,) pixel
    indices, (low, high) -- the twin of :class:`gpudist.lines.edges.EdgeDetector`."""
    from ..lines.edges import (HIGH_QUANTILE, LOW_RATIO, NBINS, auto_thresholds,
                              channel_weights, gaussian_weights)
    img = np.asarray(image)
    channels = 1 if img.ndim == 2 else img.shape[2]
    g = gaussian_weights(sigma)
    border = g.size // 2 + 1 if border is None else border
    grad, mag = edge_gradient(edge_blur(edge_grey(img, channel_weights(channels,
                                                                        channel_order)), g))
    cand = edge_nms(grad, mag, border)
    if low is None and high is None:
        max_m = cand.max()
        low, high = auto_thresholds(edge_histogram(cand, max_m, NBINS), max_m, HIGH_QUANTILE,
                                    LOW_RATIO) if max_m > 0 else (np.inf, np.inf)
    elif high is None:
        high = low / LOW_RATIO
    elif low is None:
        low = LOW_RATIO * high
    strong = edge_hysteresis(cand, low, high)
    pts, idx = edge_points(strong, grad, mag, subpixel)
    return pts, mag.reshape(-1)[idx], idx, (low, high)


def hough_votes(points, normals, center, ks, radius, n_theta, n_rho, win):
    """(Q, n_theta, n_rho) int64 accumulators of the distortion-aware Hough vote in float64
    (the twin of hough.cl's hough_vote): for strength k_q the point is corrected by
    x_u = c + d / (1 + k r^2), its tangent by the differential t' = t / L - (2 k / L^2) (d . t) d,
    and it votes in theta bins j0 - win .. j0 + win around its corrected normal's bin j0 (taken
    mod n_theta), at rho = u . n_j, bin floor(rho n_rho / (2 R_q) + n_rho / 2) clamped."""
    p = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    ks = np.atleast_1d(np.asarray(ks, dtype=np.float64))
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), ks.shape)
    theta_c = (np.arange(n_theta) + 0.5) * np.pi / n_theta
    cos_t, sin_t = np.cos(theta_c), np.sin(theta_c)
    acc = np.zeros((ks.size, n_theta, n_rho), dtype=np.int64)
    d = p - np.asarray(center, dtype=np.float64)
    r2 = np.sum(d * d, axis=1)
    t = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    dt = np.sum(d * t, axis=1)
    for q, k in enumerate(ks):
        lr = 1.0 + k * r2
        ok = lr > 0
        lr_ok = np.where(ok, lr, 1.0)
        u = d / lr_ok[:, None]
        tc = t / lr_ok[:, None] - (2.0 * k * dt / lr_ok ** 2)[:, None] * d
        nc = np.column_stack([tc[:, 1], -tc[:, 0]])
        flip = (nc[:, 1] < 0) | ((nc[:, 1] == 0) & (nc[:, 0] < 0))
        nc[flip] *= -1
        theta = np.arctan2(nc[:, 1], nc[:, 0])
        j0 = np.clip((theta * (n_theta / np.pi)).astype(np.int64), 0, n_theta - 1)
        bins = n_rho / (2.0 * radius[q])
        for o in range(-win, win + 1):
            j = np.mod(j0 + o, n_theta)
            rho = u[:, 0] * cos_t[j] + u[:, 1] * sin_t[j]
            b = np.clip(np.floor(rho * bins + 0.5 * n_rho).astype(np.int64), 0, n_rho - 1)
            np.add.at(acc[q], (j[ok], b[ok]), 1)
    return acc


def hough_peaks(acc, min_votes):
    """(M, 4) int64 (q, j, b, V) local maxima of (Q, n_theta, n_rho) accumulators smoothed along
    rho (V = acc[b - 1] + acc[b] + acc[b + 1]), sorted by q, then V descending, then j, b (the
    twin of hough.cl's hough_peaks): V >= min_votes, b at least two bins from the rho border,
    and no 8-neighbour (theta wrapping with rho mirrored) with a larger V, or the same V at a
    smaller flat index j n_rho + b."""
    acc = np.asarray(acc, dtype=np.int64)
    nq, nt, nr = acc.shape
    idx = np.arange(nt * nr).reshape(nt, nr)
    out = []
    for q in range(nq):
        a = acc[q]
        sm = np.zeros_like(a)
        sm[:, 1:-1] = a[:, :-2] + a[:, 1:-1] + a[:, 2:]
        # pad theta by one row each side: row -1 is row nt - 1 mirrored, row nt is row 0 mirrored
        pa = np.concatenate([sm[-1:, ::-1], sm, sm[:1, ::-1]], axis=0)
        pi = np.concatenate([idx[-1:, ::-1], idx, idx[:1, ::-1]], axis=0)
        v = sm[:, 2:-2]
        me = idx[:, 2:-2]
        beaten = np.zeros(v.shape, dtype=bool)
        for dj in (-1, 0, 1):
            for db in (-1, 0, 1):
                if dj == 0 and db == 0:
                    continue
                vo = pa[1 + dj:1 + dj + nt, 2 + db:nr - 2 + db]
                io = pi[1 + dj:1 + dj + nt, 2 + db:nr - 2 + db]
                beaten |= (vo > v) | ((vo == v) & (io < me))
        j, b = np.nonzero(~beaten & (v >= max(1, int(min_votes))))
        out.append(np.column_stack([np.full(j.size, q), j, b + 2, v[j, b]]))
    out = np.concatenate(out) if out else np.zeros((0, 4), np.int64)
    order = np.lexsort((out[:, 2], out[:, 1], -out[:, 3], out[:, 0]))
    return out[order].astype(np.int64)



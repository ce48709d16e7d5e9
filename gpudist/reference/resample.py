"""Float64 twin of the frame resampler (kernels/remap.cl): nearest, linear, Keys cubic."""
import numpy as np


def _cubic_weights(t, a=-0.5):
    """Keys' cubic convolution weights for the taps at offsets -1, 0, 1, 2 of fraction t."""
    d = np.stack([t + 1, t, 1 - t, 2 - t], axis=-1)
    near = ((a + 2) * d - (a + 3)) * d * d + 1
    far = ((a * d - 5 * a) * d + 8 * a) * d - 4 * a
    return np.where(d <= 1, near, far)


def remap(frame, map_xy, interpolation="linear", fill=0.0):
    """Resample ``frame`` ((h, w) or (h, w, C)) at ``map_xy`` ((ho, wo, 2) source points) in
    float64; taps outside the frame and NaN map entries take ``fill``. Returns float64
    (ho, wo[, C]) before any rounding."""
    src = np.asarray(frame, dtype=np.float64)
    squeeze = src.ndim == 2
    if squeeze:
        src = src[..., None]
    h, w, c = src.shape
    fill = np.broadcast_to(np.asarray(fill, dtype=np.float64).ravel(), (c,)) if np.ndim(
        fill) else np.full(c, float(fill))
    mx = map_xy[..., 0].astype(np.float64)
    my = map_xy[..., 1].astype(np.float64)
    bad = ~(np.isfinite(mx) & np.isfinite(my))
    mx = np.where(bad, -10.0, mx)
    my = np.where(bad, -10.0, my)
    if interpolation == "nearest":
        offsets, bx, by = [0], np.floor(mx + 0.5), np.floor(my + 0.5)
        wx, wy = np.ones(mx.shape + (1,)), np.ones(my.shape + (1,))
    elif interpolation == "linear":
        bx, by = np.floor(mx), np.floor(my)
        tx, ty = mx - bx, my - by
        offsets = [0, 1]
        wx, wy = np.stack([1 - tx, tx], -1), np.stack([1 - ty, ty], -1)
    elif interpolation == "cubic":
        fx, fy = np.floor(mx), np.floor(my)
        bx, by = fx - 1, fy - 1
        offsets = [0, 1, 2, 3]
        wx, wy = _cubic_weights(mx - fx), _cubic_weights(my - fy)
    else:
        raise ValueError(f"interpolation: expected 'nearest', 'linear' or 'cubic', got "
                         f"{interpolation!r}")
    bx, by = bx.astype(np.int64), by.astype(np.int64)
    out = np.zeros(mx.shape + (c,))
    for j, oy in enumerate(offsets):
        yy = by + oy
        iny = (yy >= 0) & (yy < h)
        yc = np.clip(yy, 0, h - 1)
        for i, ox in enumerate(offsets):
            xx = bx + ox
            inside = iny & (xx >= 0) & (xx < w)
            xc = np.clip(xx, 0, w - 1)
            wgt = (wx[..., i] * wy[..., j])[..., None]
            tap = np.where(inside[..., None], src[yc, xc], fill)
            out += wgt * tap
    out[bad] = fill
    return out[..., 0] if squeeze else out


def to_dtype(values, dtype):
    """Round and saturate float64 values to an integer dtype (half to even), or cast to
    float32: how the kernels store their results."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return values.astype(dtype)
    info = np.iinfo(dtype)
    return np.clip(np.rint(values), info.min, info.max).astype(dtype)


def pack_taps(map_xy, size, interpolation, channels):
    """Float64 twin of kernels/remap.cl pack_taps: per output pixel of ``map_xy`` ((ho, wo, 2)
    source points in a frame of ``size`` (w, h)), the element offset ``(by * w + bx) *
    channels`` of its footprint's top-left tap (bx, by) = floor(x, y) - (TAPS/2 - 1), TAPS 2
    (linear) or 4 (cubic), where the footprint lies inside the frame, -1 where not (and, with 3
    channels, where it ends at the frame's last element: the kernel's 8-element loads read two
    elements past it); and the fractions (x - floor x, y - floor y), after points outside
    [-8, n + 8] (NaN: -8) are moved to that bound. Returns (off (ho, wo) int64, frac (ho, wo, 2)
    float64)."""
    w, h = size
    taps = {"linear": 2, "cubic": 4}[interpolation]
    frac, base = [], []
    for v, n in ((map_xy[..., 0], w), (map_xy[..., 1], h)):
        v = np.asarray(v, dtype=np.float64)
        v = np.where(v >= -8, np.minimum(v, n + 8), -8.0)
        fl = np.floor(v)
        frac.append(v - fl)
        base.append(fl.astype(np.int64) - (taps // 2 - 1))
    bx, by = base
    inside = (bx >= 0) & (bx <= w - taps) & (by >= 0) & (by <= h - taps)
    if channels == 3:
        inside &= (bx < w - taps) | (by < h - taps)
    return np.where(inside, (by * w + bx) * channels, -1), np.stack(frac, -1)


def pack_weights(map_xy, size, channels):
    """Float64 twin of kernels/remap.cl pack_weights (the 8-bit linear path of 3 and 4
    channels): pack_taps's offsets (linear) and, per output pixel, the weights (w00, w01, w10,
    w11) of its four taps in units of 2^-15 from the fractions (tx, ty): w01 = rint(tx (1 - ty)
    2^15), w10 = rint((1 - tx) ty 2^15), w11 = rint(tx ty 2^15), w00 = 2^15 - the others
    (at least 0). Returns (off (ho, wo) int64, wts (ho, wo, 4) int64)."""
    off, frac = pack_taps(map_xy, size, "linear", channels)
    tx, ty = frac[..., 0], frac[..., 1]
    one = 2.0 ** 15
    w01, w10, w11 = (np.rint(v * one) for v in (tx * (1 - ty), (1 - tx) * ty, tx * ty))
    w00 = np.maximum(one - w01 - w10 - w11, 0)
    return off, np.stack([w00, w01, w10, w11], -1).astype(np.int64)

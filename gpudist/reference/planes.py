"""Float64 twins of the video plane kernels (kernels/planes.cl): chroma maps and the
padded-plane fixed-point resampler."""
import numpy as np


def scale_map(luma_map, plane_size, sub, offset):
    """(hc, wc, 2) float64 map of a subsampled plane from the luma map (plane_map.cl scale_map):
    chroma sample (i, j) sits at luma position P = (sx i + ox, sy j + oy); its source is the
    luma map at P (bilinear, linear extrapolation past the last row/column, zero-weight
    neighbours ignored) taken to chroma coordinates ((X - ox) / sx, (Y - oy) / sy)."""
    lm = np.asarray(luma_map, dtype=np.float64)
    hl, wl = lm.shape[:2]
    wc, hc = plane_size
    (sx, sy), (ox, oy) = sub, offset

    def axis(n_out, s, o, n_l):
        p = s * np.arange(n_out, dtype=np.float64) + o
        i0 = np.clip(np.floor(p).astype(np.int64), 0, max(n_l - 2, 0))
        i1 = np.minimum(i0 + 1, n_l - 1)
        t = np.where(i1 == i0, 0.0, p - i0)
        return i0, i1, t

    x0, x1, tx = axis(wc, sx, ox, wl)
    y0, y1, ty = axis(hc, sy, oy, hl)

    def lerp(a, b, t):
        return np.where(t[..., None] == 0, a, a + t[..., None] * (b - a))

    txx = np.broadcast_to(tx[None, :], (hc, wc))
    tyy = np.broadcast_to(ty[:, None], (hc, wc))
    top = lerp(lm[y0][:, x0], lm[y0][:, x1], txx)
    bot = lerp(lm[y1][:, x0], lm[y1][:, x1], txx)
    s = lerp(top, bot, tyy)
    return np.stack([(s[..., 0] - ox) / sx, (s[..., 1] - oy) / sy], axis=-1)


def pack_plane_map(map_xy, src_size, nearest=False, frac_bits=10):
    """Integer tap (x0, y0) and fractions (fx, fy) in 2^-frac_bits px per entry, as
    planes.cl pack_plane_map: the map rounded to the fixed-point grid (or to the nearest
    pixel), source points beyond [-1, w-1] x [-1, h-1] parked on the border pixel -1 or w
    with no fraction, invalid entries on (-1, -1). Returns four int64 arrays."""
    w, h = src_size
    m = np.asarray(map_xy, dtype=np.float32)
    bad = ~np.isfinite(m).all(axis=-1)
    s = np.where(bad[..., None], np.float32(-1), np.clip(m, -8, w + h + 8)).astype(np.float64)
    one = float(1 << frac_bits)
    if nearest:
        fl = np.floor(s + 0.5)
        frac = np.zeros_like(fl)
    else:
        f = np.floor(s * one + 0.5) / one
        fl = np.floor(f)
        frac = np.rint((f - fl) * one)
    x0, y0 = fl[..., 0].astype(np.int64), fl[..., 1].astype(np.int64)
    fx, fy = frac[..., 0].astype(np.int64), frac[..., 1].astype(np.int64)
    outx, outy = (x0 < -1) | (x0 > w - 1), (y0 < -1) | (y0 > h - 1)
    x0 = np.where(outx, np.where(x0 < 0, -1, w), x0)
    y0 = np.where(outy, np.where(y0 < 0, -1, h), y0)
    return x0, y0, np.where(outx, 0, fx), np.where(outy, 0, fy)


def remap_plane_fixed(plane, map_xy, fill=0, nearest=False, frac_bits=10):
    """Exact twin of planes.cl remap_plane: (h, w) or (h, w, C) integer plane resampled on
    the fixed-point map of :func:`pack_plane_map`, taps outside the plane read ``fill`` (one
    value per channel); integer blend (a ONE + (b - a) fx) rows, then
    (top ONE + (bot - top) fy + 2^(2 frac_bits - 1)) >> 2 frac_bits. Returns int64."""
    src = np.asarray(plane)
    squeeze = src.ndim == 2
    src = (src[..., None] if squeeze else src).astype(np.int64)
    h, w, c = src.shape
    padded = np.empty((h + 2, w + 2, c), dtype=np.int64)
    padded[...] = np.broadcast_to(np.asarray(fill, dtype=np.int64).reshape(-1), (c,))
    padded[1:-1, 1:-1] = src
    x0, y0, fx, fy = pack_plane_map(map_xy, (w, h), nearest, frac_bits)
    one, shift = 1 << frac_bits, 2 * frac_bits
    xi, yi = x0 + 1, y0 + 1
    xj = np.minimum(xi + 1, w + 1)
    yj = np.minimum(yi + 1, h + 1)
    a, b = padded[yi, xi], padded[yi, xj]
    cc, d = padded[yj, xi], padded[yj, xj]
    fx, fy = fx[..., None], fy[..., None]
    top = a * one + (b - a) * fx
    bot = cc * one + (d - cc) * fx
    out = (top * one + (bot - top) * fy + (1 << (shift - 1))) >> shift
    return out[..., 0] if squeeze else out

/* planes.cl -- plane-wise resampling of planar / semi-planar video frames (YUV) through
 * resident maps (a subsampled plane's own map: kernels/plane_map.cl, scale_map).
 *
 * Design: every source plane lives on the device inside a border of PAD pixels on each side
 * (PAD rows above and below, PAD pixels left and right), preset once to the plane's fill value;
 * each frame only overwrites the interior. The packed map addresses that padded plane directly:
 * per output pixel the element offset of its top-left tap and the fixed-point fractions. The
 * packing clamps every source point into [-1, w] x [-1, h] (zeroing the fraction when it
 * clamps) and sends invalid (NaN) entries to the border pixel (-1, -1), so a tap outside the
 * frame reads the fill value: the same constant-border rule as remap.cl (a source point at
 * x = -0.3 blends 70 % of pixel 0 with 30 % fill), with no clamps, masks or branches per tap.
 * The grid of work-items is padded to whole work-groups; the map's padding entries point at
 * the border, and they write into padded output planes, or are skipped (GUARD) when the
 * output is a frame's own plane, narrower than the grid.
 *
 * Needs (build options, with defaults):
 *   PIXEL_T    uchar or ushort                                        (default uchar)
 *   PIXEL_BITS 8 for uchar, 16 for ushort (bits per element)           (default 8)
 *   CHANNELS   1, or 2 for interleaved pairs (NV12's UV plane)        (default 1)
 *   NPLANES    1, or 2: two planes of the same geometry share one map (U and V)  (default 1)
 *   FRAC_BITS  fraction bits of the packed map                        (default 10)
 *   PAD        border width, pixels (>= 4 for the cubic kernel)       (default 4)
 *   NEAREST    1: pack_plane_map rounds to the nearest pixel          (default 0)
 *   GUARD      1: skip work-items beyond (w_out, h_out) (outputs written in place into
 *              frames narrower than the grid); 0: they write padding    (default 0)
 *   WIDE_TAPS  1: fetch the two horizontal taps of a row with one 32/64-bit load (CPU devices,
 *              where an unaligned load is legal: PoCL then emits vector gathers)  (default 0)
 * Kernels:
 *   pack_plane_map     fixed-point map addressing a padded plane (for remap_plane)
 *   pad_plane_map      float map in padded-plane coordinates, clamped (for remap_plane_cubic)
 *   remap_plane        nearest / linear on the packed map, integer arithmetic; exact: the
 *                      bilinear blend of the four taps in 2^-2*FRAC_BITS units, rounded half up
 *   remap_plane_block  the same values, 16 consecutive output pixels of a row per work-item
 *                      (CHANNELS 1; for CPU devices, unaligned loads: see its comment)
 *   remap_plane_cubic  Keys cubic (a = -0.5) on the padded float map, float32 arithmetic,
 *                      rounded half up
 * Convention: pixel (0, 0) is the centre of the top-left pixel of a plane; a plane's rows are
 * contiguous; strides below are in elements (PIXEL_T), offsets in elements.
 */
#include "resample.clh"

#ifndef PIXEL_T
#define PIXEL_T uchar
#endif
#ifndef PIXEL_BITS
#define PIXEL_BITS 8
#endif
#ifndef CHANNELS
#define CHANNELS 1
#endif
#ifndef NPLANES
#define NPLANES 1
#endif
#ifndef FRAC_BITS
#define FRAC_BITS 10
#endif
#ifndef PAD
#define PAD 4
#endif
#ifndef NEAREST
#define NEAREST 0
#endif
#ifndef WIDE_TAPS
#define WIDE_TAPS 0
#endif
#ifndef GUARD
#define GUARD 0
#endif

#define ONE (1 << FRAC_BITS)
#define SHIFT (2 * FRAC_BITS)
#define HALF (1 << (SHIFT - 1))

/* Map entry of grid cell (x, y) as scalars *sx, *sy; returns false for cells beyond the
 * (w_out, h_out) map and non-finite entries. (Scalar code: float2 library calls keep PoCL
 * from vectorising the packing kernels, which then took 0.27 s per 1080p map.) */
inline bool grid_entry(__global const float2 *map, const int x, const int y, const int w_out,
                       const int h_out, float *sx, float *sy)
{
    __global const float *m = (__global const float *)map;
    const int i = min(y, h_out - 1) * w_out + min(x, w_out - 1);
    *sx = m[2 * i];
    *sy = m[2 * i + 1];
    return x < w_out && y < h_out && isfinite(*sx) && isfinite(*sy);
}

/* One axis of a packed entry: the top-left tap of source coordinate s (finite) on a plane of
 * n pixels, and its fraction in 2^-FRAC_BITS px (*frac), from s rounded to that grid (to the
 * nearest pixel with NEAREST): q = floor(s 2^FRAC_BITS + 1/2), tap q >> FRAC_BITS, fraction
 * q mod 2^FRAC_BITS. Beyond [-1, n-1] both taps would be outside: parked on the border pixel
 * (-1 or n), no fraction. */
inline int axis_tap(float s, const int n, int *frac)
{
    s = fmin(fmax(s, -8.0f), (float)(n + 8));
#if NEAREST
    int t = (int)floor(s + 0.5f);
    int f = 0;
#else
    const int q = (int)floor(s * (float)ONE + 0.5f);
    int t = q >> FRAC_BITS;
    int f = q & (ONE - 1);
#endif
    const bool out = t < -1 || t > n - 1;
    *frac = out ? 0 : f;
    return out ? ((t < 0) ? -1 : n) : t;
}

/* Packed map for remap_plane.
 * Arguments:
 *   map            float2 source points of the plane's output pixels, w_out * h_out
 *   packed         out, int2 per entry of a (w_grid, h_grid) grid (w_grid >= w_out,
 *                  h_grid >= h_out): x = element offset of the top-left tap in the padded
 *                  source plane, y = fx | fy << 16 (fractions in 2^-FRAC_BITS px)
 *   w_src, h_src   size of the source plane, pixels; its padded row has stride_px pixels
 * Entries outside (w_out, h_out) and invalid ones address the border pixel (-1, -1).
 */
__kernel void pack_plane_map(__global const float2 *map, const int w_out, const int h_out,
                             __global int2 *packed, const int w_grid, const int h_grid,
                             const int w_src, const int h_src, const int stride_px)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= w_grid || y >= h_grid)
        return;
    float sx, sy;
    const bool good = grid_entry(map, x, y, w_out, h_out, &sx, &sy);
    int fx, fy;
    const int x0 = axis_tap(good ? sx : -1.0f, w_src, &fx);
    const int y0 = axis_tap(good ? sy : -1.0f, h_src, &fy);
    const int off = ((y0 + PAD) * stride_px + (x0 + PAD)) * CHANNELS;
    __global int *out = (__global int *)packed + 2 * (y * w_grid + x);
    out[0] = off;
    out[1] = fx | (fy << 16);
}

/* Float map in padded-plane coordinates for remap_plane_cubic: (x + PAD, y + PAD) with (x, y)
 * clamped to [-2, w + 1] x [-2, h + 1] (farther out every tap is border anyway); invalid and
 * padding entries go to (-2, -2), where the cubic weights (0, 1, 0, 0) read the border only. */
__kernel void pad_plane_map(__global const float2 *map, const int w_out, const int h_out,
                            __global float2 *padded, const int w_grid, const int h_grid,
                            const int w_src, const int h_src)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= w_grid || y >= h_grid)
        return;
    float sx, sy;
    const bool good = grid_entry(map, x, y, w_out, h_out, &sx, &sy);
    sx = good ? fmin(fmax(sx, -2.0f), (float)(w_src + 1)) : -2.0f;
    sy = good ? fmin(fmax(sy, -2.0f), (float)(h_src + 1)) : -2.0f;
    __global float *out = (__global float *)padded + 2 * (y * w_grid + x);
    out[0] = sx + (float)PAD;
    out[1] = sy + (float)PAD;
}

#define PIXEL_MASK ((1u << PIXEL_BITS) - 1u)

#if WIDE_TAPS
/* the two horizontal taps of a row, all channels, in one load (2 * CHANNELS elements) */
#if CHANNELS * 2 * (PIXEL_BITS / 8) <= 4
#define TAPS_T uint
#else
#define TAPS_T ulong
#endif
#define ROW_T TAPS_T
#define LOAD_TAPS(p, o) (*((__global const TAPS_T *)((p) + (o))))
#define TAP(v, k, c) ((int)(((v) >> (PIXEL_BITS * ((k) * CHANNELS + (c)))) & PIXEL_MASK))
#else
#define ROW_T __global const PIXEL_T *
#define LOAD_TAPS(p, o) ((p) + (o))
#define TAP(v, k, c) ((int)(v)[(k) * CHANNELS + (c)])
#endif

/* 16-bit samples: the vertical blend needs 16 + 2 FRAC_BITS bits plus sign */
#if PIXEL_BITS == 16
#define ACC_T long
#else
#define ACC_T int
#endif

/* Bilinear blend of taps a b / c d in exact integers: top = a ONE + (b - a) fx, bot likewise,
 * value = (top ONE + (bot - top) fy + HALF) >> SHIFT, equal to sum_k w_k p_k with
 * w00 = (ONE - fx)(ONE - fy) etc. (channel loops are written out: PoCL vectorises them) */
inline PIXEL_T blend(const int a, const int b, const int c, const int d, const int fx,
                     const int fy)
{
    const ACC_T top = (ACC_T)a * ONE + (ACC_T)(b - a) * fx;
    const ACC_T bot = (ACC_T)c * ONE + (ACC_T)(d - c) * fx;
    return (PIXEL_T)((top * ONE + (bot - top) * fy + HALF) >> SHIFT);
}

#define BLEND_CHANNEL(r0, r1, dst, c) \
    (dst)[i * CHANNELS + (c)] = blend(TAP(r0, 0, c), TAP(r0, 1, c), TAP(r1, 0, c), TAP(r1, 1, c), fx, fy)
#if CHANNELS == 1
#define BLEND_PLANE(src, dst)                                                              \
    {                                                                                      \
        ROW_T r0 = LOAD_TAPS(src, o);                                                      \
        ROW_T r1 = LOAD_TAPS(src, o + stride);                                             \
        BLEND_CHANNEL(r0, r1, dst, 0);                                                     \
    }
#else
#define BLEND_PLANE(src, dst)                                                              \
    {                                                                                      \
        ROW_T r0 = LOAD_TAPS(src, o);                                                      \
        ROW_T r1 = LOAD_TAPS(src, o + stride);                                             \
        BLEND_CHANNEL(r0, r1, dst, 0);                                                     \
        BLEND_CHANNEL(r0, r1, dst, 1);                                                     \
    }
#endif

/* Arguments:
 *   src0, src1     padded source planes (src1: the second plane when NPLANES == 2, else
 *                  ignored), rows of `stride` elements
 *   map            packed map (pack_plane_map), one int2 per output pixel of the grid, rows
 *                  of `map_stride` entries (the grid width)
 *   dst0, dst1     output planes, rows of `dst_stride` pixels (the grid width, or the line of
 *                  a host frame written in place)
 *   w_out, h_out   output plane size: with GUARD, work-items beyond it write nothing
 * Global size: (grid width, grid height), both multiples of the work-group size.
 */
__kernel void remap_plane(__global const PIXEL_T *src0, __global const PIXEL_T *src1,
                          const int stride, __global const int2 *map,
                          __global PIXEL_T *dst0, __global PIXEL_T *dst1, const int dst_stride,
                          const int map_stride, const int w_out, const int h_out)
{
    const int gx = get_global_id(0), gy = get_global_id(1);
#if GUARD
    if (gx >= w_out || gy >= h_out)
        return;
#endif
    const int i = gy * dst_stride + gx;
    const int2 m = map[gy * map_stride + gx];
    const int o = m.x, fx = m.y & 0xffff, fy = m.y >> 16;
    BLEND_PLANE(src0, dst0)
#if NPLANES == 2
    BLEND_PLANE(src1, dst1)
#endif
}

/* remap_plane_block: remap_plane's values (CHANNELS 1, linear or nearest), 16 consecutive
 * output pixels of a row per work-item, for CPU devices. PoCL vectorises remap_plane across
 * work-items, fetching the taps with vector gathers (vpgatherdd), which cost several times
 * as much as scalar loads on the Xeon measured (issue 14: 14-18 ms of CPU per 1080p luma
 * plane against 6-8 ms here, on a loaded 2-core machine). Here the sixteen map entries are
 * vector loads, each pixel's two horizontal taps of a row one scalar (unaligned) load
 * inserted into a vector, the blend vector integer arithmetic (explicit vectors: PoCL leaves
 * the work-item loop scalar), the result one unaligned vector store. */
#define BLOCK 16
#if PIXEL_BITS == 16
#define PAIR_T uint                      /* the two horizontal taps of a row */
#define PAIRS_T uint16
#define BLEND_T long16                   /* 16 + 2 FRAC_BITS bits plus sign */
#define CONVERT_BLEND convert_long16
#define OUT_T ushort16
#define CONVERT_OUT convert_ushort16
#else
#define PAIR_T ushort
#define PAIRS_T ushort16
#define BLEND_T int16
#define CONVERT_BLEND convert_int16
#define OUT_T uchar16
#define CONVERT_OUT convert_uchar16
#endif
typedef OUT_T __attribute__((aligned(PIXEL_BITS / 8))) out_unaligned_t;
typedef __global const PAIR_T *pair_ptr;

#define PAIR(src, o) (*(pair_ptr)((src) + (o)))
#define PAIRS(src, o) (PAIRS_T)(PAIR(src, o.s0), PAIR(src, o.s1), PAIR(src, o.s2), \
    PAIR(src, o.s3), PAIR(src, o.s4), PAIR(src, o.s5), PAIR(src, o.s6), PAIR(src, o.s7), \
    PAIR(src, o.s8), PAIR(src, o.s9), PAIR(src, o.sa), PAIR(src, o.sb), PAIR(src, o.sc), \
    PAIR(src, o.sd), PAIR(src, o.se), PAIR(src, o.sf))

/* blend() of 16 pixels: rows r0 (taps a b) and r1 (c d) of each pixel's 2 x 2 taps */
inline OUT_T blend16(const PAIRS_T r0, const PAIRS_T r1, const int16 fx, const int16 fy)
{
    const PAIRS_T mask = (PAIRS_T)PIXEL_MASK;
    const int16 a = convert_int16(r0 & mask), b = convert_int16(r0 >> PIXEL_BITS);
    const int16 c = convert_int16(r1 & mask), d = convert_int16(r1 >> PIXEL_BITS);
    const BLEND_T top = CONVERT_BLEND(a * ONE + (b - a) * fx);
    const BLEND_T bot = CONVERT_BLEND(c * ONE + (d - c) * fx);
    return CONVERT_OUT((top * ONE + (bot - top) * CONVERT_BLEND(fy) + HALF) >> SHIFT);
}

/* Write the 16 pixels v at dst[i..i+15]; with GUARD only those left of the row's end
 * (x < w_out) where the block runs past the line (dst_stride elements). */
inline void store16(__global PIXEL_T *dst, const int i, const OUT_T v, const int x,
                    const int dst_stride, const int w_out)
{
#if GUARD
    if (x + BLOCK > dst_stride) {
        PIXEL_T lanes[BLOCK];
        vstore16(v, 0, lanes);
        for (int k = 0; k < min(BLOCK, w_out - x); ++k)
            dst[i + k] = lanes[k];
        return;
    }
#endif
    *((__global out_unaligned_t *)(dst + i)) = v;
}

/* Arguments as remap_plane; the rows of `map` (map_stride entries) and, without GUARD, of
 * the output planes hold whole blocks.
 * Global size: (grid width / BLOCK, grid height), multiples of the work-group size. */
__kernel void remap_plane_block(__global const PIXEL_T *src0, __global const PIXEL_T *src1,
                                const int stride, __global const int2 *map,
                                __global PIXEL_T *dst0, __global PIXEL_T *dst1,
                                const int dst_stride, const int map_stride, const int w_out,
                                const int h_out)
{
    const int x = get_global_id(0) * BLOCK, y = get_global_id(1);
#if GUARD
    if (x >= w_out || y >= h_out)
        return;
#endif
    __global const int *m = (__global const int *)(map + y * map_stride + x);
    const int16 lo = vload16(0, m), hi = vload16(1, m);
    const int16 o = (int16)(lo.even, hi.even), packed = (int16)(lo.odd, hi.odd);
    const int16 fx = packed & 0xffff, fy = packed >> 16;
    const int i = y * dst_stride + x;
    store16(dst0, i, blend16(PAIRS(src0, o), PAIRS(src0 + stride, o), fx, fy), x, dst_stride,
            w_out);
#if NPLANES == 2
    store16(dst1, i, blend16(PAIRS(src1, o), PAIRS(src1 + stride, o), fx, fy), x, dst_stride,
            w_out);
#endif
}

/* Keys' cubic convolution weights: KEYS_NEAR, KEYS_FAR of resample.clh. Scalar code only in
 * this kernel: vector types and library calls keep PoCL from vectorising it. */
#define PIXEL_MAX ((float)((1 << PIXEL_BITS) - 1))

#if WIDE_TAPS
/* the four taps of a row, all channels, in one or two loads (words of TPW taps) */
#if CHANNELS * 4 * (PIXEL_BITS / 8) <= 4
#define W4_T uint
#else
#define W4_T ulong
#endif
#define TPW ((int)(sizeof(W4_T) * 8) / (PIXEL_BITS * CHANNELS))
#define TAP4(w0, w1, k, c) \
    ((float)(int)((((k) < TPW ? (w0) : (w1)) >> (PIXEL_BITS * (((k) % TPW) * CHANNELS + (c)))) \
                  & PIXEL_MASK))
#else
#define TAP4(w0, w1, k, c) ((float)src[row + (k) * CHANNELS + (c)])
#endif

/* Keys cubic of one plane, channel c: sum over the 4 x 4 taps from `base` (element offset of
 * the top-left tap), weights wx* along x, wy* along y; saturated and rounded half up. */
inline PIXEL_T cubic_tap(__global const PIXEL_T *src, const int base, const int stride,
                         const int c, const float wx0, const float wx1, const float wx2,
                         const float wx3, const float wy0, const float wy1, const float wy2,
                         const float wy3)
{
    float acc = 0.0f;
    #pragma unroll
    for (int ty = 0; ty < 4; ++ty) {
        const int row = base + ty * stride;
#if WIDE_TAPS
        const W4_T w0 = *((__global const W4_T *)(src + row));
        const W4_T w1 = (TPW < 4) ? *((__global const W4_T *)(src + row + TPW * CHANNELS)) : w0;
#endif
        const float r = wx0 * TAP4(w0, w1, 0, c) + wx1 * TAP4(w0, w1, 1, c)
                      + wx2 * TAP4(w0, w1, 2, c) + wx3 * TAP4(w0, w1, 3, c);
        acc += (ty == 0 ? wy0 : ty == 1 ? wy1 : ty == 2 ? wy2 : wy3) * r;
    }
    acc = acc < 0.0f ? 0.0f : (acc > PIXEL_MAX ? PIXEL_MAX : acc);
    return (PIXEL_T)(int)(acc + 0.5f);
}

#define CUBIC_PLANE(src, dst, c) \
    (dst)[i * CHANNELS + (c)] = cubic_tap(src, base, stride, c, wx0, wx1, wx2, wx3, wy0, wy1, \
                                          wy2, wy3)

/* Arguments as remap_plane, with `map` the padded float map of pad_plane_map read as floats
 * (x, y interleaved; every coordinate >= PAD - 2 > 0, so truncation is floor). */
__kernel void remap_plane_cubic(__global const PIXEL_T *src0, __global const PIXEL_T *src1,
                                const int stride, __global const float *map,
                                __global PIXEL_T *dst0, __global PIXEL_T *dst1,
                                const int dst_stride, const int map_stride, const int w_out,
                                const int h_out)
{
    const int gx = get_global_id(0), gy = get_global_id(1);
#if GUARD
    if (gx >= w_out || gy >= h_out)
        return;
#endif
    const int i = gy * dst_stride + gx;
    const int mi = gy * map_stride + gx;
    const float sx = map[2 * mi], sy = map[2 * mi + 1];
    const int ix = (int)sx, iy = (int)sy;
    const float tx = sx - (float)ix, ty = sy - (float)iy;
    const float wx0 = KEYS_FAR(tx + 1.0f), wx1 = KEYS_NEAR(tx), wx2 = KEYS_NEAR(1.0f - tx),
                wx3 = KEYS_FAR(2.0f - tx);
    const float wy0 = KEYS_FAR(ty + 1.0f), wy1 = KEYS_NEAR(ty), wy2 = KEYS_NEAR(1.0f - ty),
                wy3 = KEYS_FAR(2.0f - ty);
    const int base = (iy - 1) * stride + (ix - 1) * CHANNELS;
    CUBIC_PLANE(src0, dst0, 0);
#if CHANNELS == 2
    CUBIC_PLANE(src0, dst0, 1);
#endif
#if NPLANES == 2
    CUBIC_PLANE(src1, dst1, 0);
#if CHANNELS == 2
    CUBIC_PLANE(src1, dst1, 1);
#endif
#endif
}

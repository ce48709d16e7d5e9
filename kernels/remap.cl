/* remap.cl -- resampling of a frame through a resident map (map[y, x] = source (x, y)).
 *
 * Taps outside the source frame, and every tap of an invalid (NaN) map entry, take the fill
 * value (constant border, like OpenCV's BORDER_CONSTANT): a source point at x = -0.3 blends
 * 70 % of pixel 0 with 30 % fill. Tap handling has no branch per tap: the grey 8-bit linear
 * path folds the border into its packed weights, the others clamp indices and mask weights (and
 * remap_taps and remap_u8_block skip both, with one branch per pixel or per block, where the
 * footprint is inside).
 *
 * Needs (build options, with defaults):
 *   CHANNELS   1, 3 or 4 interleaved channels                       (default 1)
 *   PIXEL_T    uchar, ushort or float                                (default uchar)
 *   IS_FLOAT   1 when PIXEL_T is float (no rounding/saturation)      (default 0)
 *   INTERP     0 nearest, 1 linear, 2 cubic (Keys, a = -0.5)         (default 1)
 *   WEIGHT_BITS  fixed-point bits of the 8-bit linear weights         (default 15)
 *   PIX_PER_WI consecutive output pixels per work-item               (default 1)
 *   U8_BLOCK   4: builds pack_weights and remap_u8_block (INTERP 1, PIXEL_T uchar, CHANNELS
 *              3 or 4; output pixels per work-item of remap_u8_block)  (default: not built)
 * Kernels:
 *   pack_map         the fixed-point map of the grey 8-bit linear path, from the float map
 *   remap_u8_linear  grey 8-bit linear path on that map: integer weights in 2^-WEIGHT_BITS
 *                    units computed from the float map's exact fractions
 *   remap_generic    any PIXEL_T, any INTERP, on the float map, float32 arithmetic (the
 *                    nearest path; kept as the plain form of the resampling rule)
 *   pack_taps        per output pixel, once per map: the element offset of its footprint
 *                    (or -1 where the footprint is not inside) and its exact fractions
 *   remap_taps       any PIXEL_T, INTERP 1 or 2, float32 arithmetic: the linear and cubic
 *                    paths (but 8-bit linear), one output pixel per work-item, channels
 *                    in vector lanes; footprints wholly inside the frame read pack_taps's
 *                    offset and fractions (no clamp, no mask), the others the float map
 *   pack_weights     per output pixel, once per map: pack_taps's offset and the four bilinear
 *                    weights in 2^-15 units, from the exact fractions
 *   remap_u8_block   RGB / RGBA 8-bit linear: 4 output pixels per work-item, the blend in
 *                    16-bit integer lanes (within 0.03 grey levels of float64 before its one
 *                    rounding); footprints not inside take remap_taps's border branch
 * Convention: pixel (0, 0) is the centre of the top-left pixel; rows are contiguous, row
 * stride = w * CHANNELS elements.
 */
#include "resample.clh"

#ifndef CHANNELS
#define CHANNELS 1
#endif
#if CHANNELS != 1 && CHANNELS != 3 && CHANNELS != 4
#error "remap.cl: CHANNELS must be 1, 3 or 4"
#endif
#ifndef PIXEL_T
#define PIXEL_T uchar
#endif
#ifndef IS_FLOAT
#define IS_FLOAT 0
#endif
#ifndef INTERP
#define INTERP 1
#endif
#ifndef WEIGHT_BITS
#define WEIGHT_BITS 15
#endif
#ifndef PIX_PER_WI
#define PIX_PER_WI 1
#endif

#define ONE (1 << WEIGHT_BITS)
#define HALF (1 << (WEIGHT_BITS - 1))

/* Fixed-point copy of a float map for the 8-bit linear path, with the frame border folded in.
 * Per output pixel: off = by * w_src + bx, the top-left pixel of a 2 x 2 block that lies inside
 * the frame, and the four block weights (w00, w01, w10, w11) in units of 2^-WEIGHT_BITS; the
 * rest of 2^WEIGHT_BITS is the fill's weight. On each axis the block meets the taps x0, x0 + 1
 * (x0 = floor(x), f = x - x0) in one of four ways:
 *   x0 in [0, w - 2]: the block is the taps          (weights 1 - f, f)
 *   x0 = -1:          only tap x0 + 1 = block 0       (weights f, 0)
 *   x0 = w - 1:       only tap x0 = block 1           (weights 0, 1 - f)
 *   otherwise (or an invalid entry): no tap inside   (weights 0, 0: all fill)
 * so that the resampler needs no clamp, no test and no branch per tap. Frames need w, h >= 2. */
inline float2 block_axis(const float s, const int n, int *base)
{
    const float fl = floor(s);
    const float f = s - fl;
    const int a0 = (int)clamp(fl, -2.0f, (float)n);
    *base = clamp(a0, 0, n - 2);
    if (a0 >= 0 && a0 <= n - 2)
        return (float2)(1.0f - f, f);
    if (a0 == -1)
        return (float2)(f, 0.0f);
    if (a0 == n - 1)
        return (float2)(0.0f, 1.0f - f);
    return (float2)(0.0f, 0.0f);
}

__kernel void pack_map(__global const float2 *map, __global int *off, __global ushort *wts,
                       const int n, const int w_src, const int h_src)
{
    const int i = get_global_id(0);
    if (i >= n)
        return;
    const float2 s = map[i];
    const bool bad = !(isfinite(s.x) && isfinite(s.y));
    int bx, by;
    const float2 wx = block_axis(bad ? -4.0f : s.x, w_src, &bx);
    const float2 wy = block_axis(bad ? -4.0f : s.y, h_src, &by);
    const float one = (float)(1 << WEIGHT_BITS);
    /* round three weights, the fourth from the rounded total: interior pixels sum exactly */
    const int w01 = (int)(wx.y * wy.x * one + 0.5f);
    const int w10 = (int)(wx.x * wy.y * one + 0.5f);
    const int w11 = (int)(wx.y * wy.y * one + 0.5f);
    const int total = (int)((wx.x + wx.y) * (wy.x + wy.y) * one + 0.5f);
    const int w00 = max(total - w01 - w10 - w11, 0);
    off[i] = by * w_src + bx;
    wts[4 * i] = (ushort)w00;
    wts[4 * i + 1] = (ushort)w01;
    wts[4 * i + 2] = (ushort)w10;
    wts[4 * i + 3] = (ushort)w11;
}

/* Arguments (the resampling kernels):
 *   src          input frame, h_src rows of w_src * CHANNELS elements
 *   w_src, h_src input size
 *   map          per output pixel: the float map (x, y); the 8-bit linear path takes pack_map's
 *                off and wts instead
 *   dst          output frame, h_out rows of w_out * CHANNELS elements
 *   w_out, h_out output size
 *   fill         fill value per channel (the first CHANNELS lanes are used)
 * Work-item (i, y) handles output pixels x = i * PIX_PER_WI .. + PIX_PER_WI - 1 of row y.
 * remap_u8_linear stays scalar on PoCL on purpose: widened across work-items, its byte gathers
 * cost more than they save (measured, bench/bench_undistort.py).
 */
__kernel void remap_u8_linear(__global const uchar *src, const int w_src, const int h_src,
                              __global const int *off, __global const ushort4 *wts,
                              __global uchar *dst, const int w_out, const int h_out,
                              const int4 fill)
{
    const int gx = get_global_id(0) * PIX_PER_WI;
    const int y = get_global_id(1);
    if (gx >= w_out)
        return;
    const int stride = w_src * CHANNELS;
    const int fillc[4] = {fill.x, fill.y, fill.z, fill.w};
    #pragma unroll
    for (int p = 0; p < PIX_PER_WI; ++p) {
        /* the last work-item of a row may redo its row's last pixel: same value, no branch */
        const int i = y * w_out + min(gx + p, w_out - 1);
        const ushort4 wv = wts[i];
        const int w00 = wv.x, w01 = wv.y, w10 = wv.z, w11 = wv.w;
        const int wf = ONE - w00 - w01 - w10 - w11;
        __global const uchar *p0 = src + off[i] * CHANNELS;
        __global const uchar *p1 = p0 + stride;
        #pragma unroll
        for (int c = 0; c < CHANNELS; ++c) {
            const int acc = p0[c] * w00 + p0[c + CHANNELS] * w01 + p1[c] * w10
                          + p1[c + CHANNELS] * w11 + fillc[c] * wf;
            dst[i * CHANNELS + c] = (uchar)((acc + HALF) >> WEIGHT_BITS);
        }
    }
}

#if INTERP == 2
/* Keys' cubic convolution weights (resample.clh) for the taps at t+1, t, 1-t, 2-t. */
inline float4 cubic_weights(const float t)
{
    return (float4)(KEYS_FAR(t + 1.0f), KEYS_NEAR(t), KEYS_NEAR(1.0f - t), KEYS_FAR(2.0f - t));
}
#endif

#if INTERP == 0
#define NTAP 1
#elif INTERP == 1
#define NTAP 2
#else
#define NTAP 4
#endif

__kernel void remap_generic(__global const PIXEL_T *src, const int w_src, const int h_src,
                            __global const float2 *map, __global PIXEL_T *dst,
                            const int w_out, const int h_out, const float4 fill)
{
    const int gx = get_global_id(0) * PIX_PER_WI;
    const int y = get_global_id(1);
    if (y >= h_out)
        return;
    const float fillc[4] = {fill.x, fill.y, fill.z, fill.w};
    for (int p = 0; p < PIX_PER_WI; ++p) {
        const int x = gx + p;
        if (x >= w_out)
            break;
        const int i = y * w_out + x;
        float2 s = map[i];
        const int bad = !(isfinite(s.x) && isfinite(s.y));
        s = bad ? (float2)(-4.0f, -4.0f) : clamp(s, -4.0f, (float)(2 * (w_src + h_src)));
#if INTERP == 0
        /* nearest: floor(s) + (frac >= 1/2), exact in float32 (floor(s + 0.5f) rounds up
         * 0.49999997 to 1) */
        const float2 fl0 = floor(s);
        const float2 base = fl0 + (float2)(s.x - fl0.x >= 0.5f ? 1.0f : 0.0f,
                                           s.y - fl0.y >= 0.5f ? 1.0f : 0.0f);
        const float wxs[1] = {1.0f}, wys[1] = {1.0f};
#elif INTERP == 1
        const float2 base = floor(s);
        const float2 t = s - base;
        const float wxs[2] = {1.0f - t.x, t.x}, wys[2] = {1.0f - t.y, t.y};
#else
        const float2 fl = floor(s);
        const float2 base = fl - 1.0f;
        const float4 cwx = cubic_weights(s.x - fl.x), cwy = cubic_weights(s.y - fl.y);
        const float wxs[4] = {cwx.x, cwx.y, cwx.z, cwx.w}, wys[4] = {cwy.x, cwy.y, cwy.z, cwy.w};
#endif
        const int bx = (int)base.x, by = (int)base.y;
        float acc[CHANNELS];
        #pragma unroll
        for (int c = 0; c < CHANNELS; ++c)
            acc[c] = 0.0f;
        #pragma unroll
        for (int ty = 0; ty < NTAP; ++ty) {
            const int yy = by + ty;
            const float vy = ((uint)yy < (uint)h_src) ? wys[ty] : 0.0f;
            const int row = clamp(yy, 0, h_src - 1) * w_src;
            #pragma unroll
            for (int tx = 0; tx < NTAP; ++tx) {
                const int xx = bx + tx;
                const float wgt = ((uint)xx < (uint)w_src) ? vy * wxs[tx] : 0.0f;
                const int o = (row + clamp(xx, 0, w_src - 1)) * CHANNELS;
                #pragma unroll
                for (int c = 0; c < CHANNELS; ++c)
                    acc[c] += wgt * ((float)src[o + c] - fillc[c]);
            }
        }
        #pragma unroll
        for (int c = 0; c < CHANNELS; ++c) {
            /* sum_t w_t (p_t - fill) + fill: taps outside weigh as fill (weights sum to 1) */
            const float v = bad ? fillc[c] : acc[c] + fillc[c];
#if IS_FLOAT
            dst[i * CHANNELS + c] = v;
#else
            dst[i * CHANNELS + c] = CONVERT_SAT(PIXEL_T)(v);
#endif
        }
    }
}


/* ---- remap_taps: linear and cubic, channels in vector lanes ----
 * Per output pixel: the float map's point (x, y), its integer part and float32 fraction
 * (exact for x >= 0); a footprint of TAPS x TAPS taps from (bx, by) = (floor(x), floor(y)) -
 * (TAPS/2 - 1). A point outside [-8, n + 8] (NaN and infinities included) is moved to that
 * bound: all its taps are then outside and it takes the fill. pack_taps stores, once per map,
 * the footprint's element offset where it lies inside the frame (the common case) and the
 * fractions; there remap_taps reads those (no floor, no clamp, no test but off >= 0) and loads
 * each row of taps in unaligned vector loads of all channels (FAST_SUM). Elsewhere it works
 * from the float map: taps outside weigh zero, their indices clamped, and the missing weight
 * goes to the fill: sum_t w_t p_t + (1 - sum_t w_t) fill. The loop is latency-bound on PoCL
 * (one pixel after the other, channels in SIMD lanes): fewer instructions per pixel let more
 * pixels overlap. Widened across work-items instead (a scalar kernel, 16 lanes), its
 * per-channel gathers ran 3-5x slower (measured, CPU time per 1080p frame). floor and rint go
 * through FLOORF / RINTF: PoCL's library versions are software sequences with branches, the
 * compiler's builtins one instruction each (objdump of PoCL's kernel cache). */
#if INTERP == 1 || INTERP == 2
#if defined(__has_builtin)
#if __has_builtin(__builtin_floorf) && __has_builtin(__builtin_rintf)
#define FLOORF(v) __builtin_floorf(v)
#define RINTF(v) __builtin_rintf(v)
#endif
#endif
#ifndef FLOORF
#define FLOORF(v) floor(v)
#define RINTF(v) rint(v)
#endif
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define PIXEL_MAXF ((float)(PIXEL_T)(-1))
#if IS_FLOAT
#define TO_PIXEL(v) (v)
#define TO_PIXEL4(v) (v)
#else
/* saturate, round half to even: (int)RINTF is exact on [0, PIXEL_MAXF]; the 4-lane form adds
 * 1.5 * 2^23 (float32's unit step there is 1: the addition rounds to an integer, half to even)
 * and reads the integer back from the bits */
#define SAT_(v) ((v) < 0.0f ? 0.0f : ((v) > PIXEL_MAXF ? PIXEL_MAXF : (v)))
#define TO_PIXEL(v) ((PIXEL_T)(int)RINTF(SAT_(v)))
inline CAT(PIXEL_T, 4) to_pixel4(float4 v)
{
    v = v < 0.0f ? (float4)(0.0f) : v;
    v = v > PIXEL_MAXF ? (float4)(PIXEL_MAXF) : v;
    return CAT(convert_, CAT(PIXEL_T, 4))(as_int4(v + 12582912.0f) - 0x4B400000);
}
#define TO_PIXEL4(v) to_pixel4(v)
#endif
#if CHANNELS == 1
#define TAP_T float
#define TAP_IN(p) ((float)*(p))
#define TAP_CL(p) ((float)*(p))
#define FILL_OF(f) ((f).x)
#define STORE_PIXEL(v, o) (dst[o] = TO_PIXEL(v))
#elif CHANNELS == 3
#define TAP_T float4
#define TAP_CL(p) convert_float4((CAT(PIXEL_T, 4))(vload3(0, (p)), 0))
#define FILL_OF(f) (f)
#define STORE_PIXEL(v, o) vstore3(TO_PIXEL4(v).xyz, 0, dst + (o))
#else
#define TAP_T float4
#define TAP_CL(p) convert_float4(vload4(0, (p)))
#define FILL_OF(f) (f)
#define STORE_PIXEL(v, o) vstore4(TO_PIXEL4(v), 0, dst + (o))
#endif
/* the 8-element loads of 3 channels (FAST_SUM) read two elements past a footprint row's last
 * tap: the footprint that ends at the frame's last element takes the clamped branch */
#if CHANNELS == 3
#define BEFORE_END(bx, by) ((bx) < w_src - TAPS || (by) < h_src - TAPS)
#else
#define BEFORE_END(bx, by) 1
#endif

#if INTERP == 2
#define TAPS 4
#define TAP_WEIGHTS(t, w) \
    w##0 = KEYS_FAR(t + 1.0f); w##1 = KEYS_NEAR(t); w##2 = KEYS_NEAR(1.0f - t); w##3 = KEYS_FAR(2.0f - t)
#define ROW_SUM(LD, p, X) (wx0 * LD((p) + X(0)) + wx1 * LD((p) + X(1)) + wx2 * LD((p) + X(2)) \
                           + wx3 * LD((p) + X(3)))
#define FOOT_SUM(LD, P, X) (wy0 * ROW_SUM(LD, P(0), X) + wy1 * ROW_SUM(LD, P(1), X) \
                            + wy2 * ROW_SUM(LD, P(2), X) + wy3 * ROW_SUM(LD, P(3), X))
#else
#define TAPS 2
#define TAP_WEIGHTS(t, w) w##0 = 1.0f - t; w##1 = t; w##2 = 0.0f; w##3 = 0.0f
#define ROW_SUM(LD, p, X) (wx0 * LD((p) + X(0)) + wx1 * LD((p) + X(1)))
#define FOOT_SUM(LD, P, X) (wy0 * ROW_SUM(LD, P(0), X) + wy1 * ROW_SUM(LD, P(1), X))
#endif
/* the fast branch's sum: for 3 and 4 channels the two taps of a footprint row come in one
 * 8-element load (for 3 channels its last 2 elements lie past the taps), the rows weighted
 * on 8 lanes, then the first tap's lanes times wx0 plus the second's times wx1; for 1 channel
 * tap by tap */
#if CHANNELS >= 3
/* a load through a type of alignment 1 is one instruction under clang (PoCL), where PoCL's
 * vload4 of bytes was two 2-byte loads and a shuffle (objdump of its kernel cache) */
#if defined(__clang__)
#define IS_BYTE_uchar 1
#if CAT(IS_BYTE_, PIXEL_T)            /* PIXEL_T is uchar (IS_BYTE_ushort, IS_BYTE_float: 0) */
typedef ulong __attribute__((aligned(1))) pixel8_unaligned;
#define LOAD8(p) as_uchar8(*(__global const pixel8_unaligned *)(p))
#else
typedef CAT(PIXEL_T, 8) __attribute__((aligned(1))) pixel8_unaligned;
#define LOAD8(p) (*(__global const pixel8_unaligned *)(p))
#endif
#else
#define LOAD8(p) vload8(0, (p))
#endif
#define PAIR(p) convert_float8(LOAD8(p))
/* the second tap of a pair: lanes 3-6 (3 channels) or 4-7 (4 channels) */
#if CHANNELS == 3
#define SECOND(a) ((a).s3456)
#else
#define SECOND(a) ((a).hi)
#endif
#define PAIR_SUM(a, wa, wb) ((wa) * (a).lo + (wb) * SECOND(a))
#if TAPS == 2
#define FAST_SUM(q) pair_sum(wy0 * PAIR(q) + wy1 * PAIR((q) + stride), wx0, wx1)
#else
#define COL_SUM(p) (wy0 * PAIR(p) + wy1 * PAIR((p) + stride) + wy2 * PAIR((p) + 2 * stride) \
                    + wy3 * PAIR((p) + 3 * stride))
#define FAST_SUM(q) (pair_sum(COL_SUM(q), wx0, wx1) + pair_sum(COL_SUM((q) + 2 * CHANNELS), \
                                                              wx2, wx3))
#endif
inline float4 pair_sum(const float8 a, const float wa, const float wb)
{
    return PAIR_SUM(a, wa, wb);
}
#else
#define FAST_SUM(q) FOOT_SUM(TAP_IN, P_IN, X_IN)
#endif
/* tap k of the footprint: inside, offsets from its top-left q; at the border, clamped */
#define X_IN(k) ((k) * CHANNELS)
#define P_IN(k) (q + (k) * stride)
#define X_CL(k) (cx##k)
#define P_CL(k) (src + ry##k)
/* clamped index and masked weight of tap k along one axis */
#define CLAMP_TAP(k, b, n, w, c, unit) \
    const int c##k = clamp((b) + (k), 0, (n) - 1) * (unit); \
    w##k = ((uint)((b) + (k)) < (uint)(n)) ? w##k : 0.0f

/* The footprint of source point (sx, sy): its top-left tap (*bx, *by) and exact fraction
 * (*tx, *ty); returns whether it lies inside the frame (the fast branch). A point outside
 * [-8, n + 8] (NaN and infinities included) is moved to that bound first. */
inline int footprint(float sx, float sy, const int w_src, const int h_src, int *bx, int *by,
                     float *tx, float *ty)
{
    const float lo = -8.0f, hix = (float)(w_src + 8), hiy = (float)(h_src + 8);
    sx = sx >= lo ? (sx <= hix ? sx : hix) : lo;                  /* NaN -> lo */
    sy = sy >= lo ? (sy <= hiy ? sy : hiy) : lo;
    const float flx = FLOORF(sx), fly = FLOORF(sy);
    *tx = sx - flx;                 /* exact in float32 for sx >= 0 (every inside footprint) */
    *ty = sy - fly;
    *bx = (int)flx - (TAPS / 2 - 1);
    *by = (int)fly - (TAPS / 2 - 1);
    return (uint)*bx <= (uint)(w_src - TAPS) && (uint)*by <= (uint)(h_src - TAPS)
           && BEFORE_END(*bx, *by);
}

/* pack_taps: once per map, what remap_taps's fast branch reads per output pixel: off[i], the
 * element offset (by * w_src + bx) * CHANNELS of the footprint's top-left tap, or -1 where
 * the footprint is not inside (remap_taps then works from the float map); frac[2i], frac[2i+1]
 * the exact fractions (tx, ty). */
__kernel void pack_taps(__global const float *map, __global int *off, __global float *frac,
                        const int n, const int w_src, const int h_src)
{
    const int i = get_global_id(0);
    if (i >= n)
        return;
    int bx, by;
    float tx, ty;
    const int inside = footprint(map[2 * i], map[2 * i + 1], w_src, h_src, &bx, &by, &tx, &ty);
    off[i] = inside ? (by * w_src + bx) * CHANNELS : -1;
    frac[2 * i] = tx;
    frac[2 * i + 1] = ty;
}

/* remap_taps's clamped branch for output pixel i (a footprint not wholly inside the frame):
 * taps outside weigh zero, their indices clamped, the missing weight goes to the fill. */
inline void remap_border(__global const PIXEL_T *src, const int w_src, const int h_src,
                         __global const float *map, __global PIXEL_T *dst, const int i,
                         const float4 fill)
{
    const int stride = w_src * CHANNELS;
    float wx0, wx1, wx2, wx3, wy0, wy1, wy2, wy3;
    int bx, by;
    float tx, ty;
    footprint(map[2 * i], map[2 * i + 1], w_src, h_src, &bx, &by, &tx, &ty);
    TAP_WEIGHTS(tx, wx);
    TAP_WEIGHTS(ty, wy);
    CLAMP_TAP(0, bx, w_src, wx, cx, CHANNELS);
    CLAMP_TAP(1, bx, w_src, wx, cx, CHANNELS);
    CLAMP_TAP(0, by, h_src, wy, ry, stride);
    CLAMP_TAP(1, by, h_src, wy, ry, stride);
#if TAPS == 4
    CLAMP_TAP(2, bx, w_src, wx, cx, CHANNELS);
    CLAMP_TAP(3, bx, w_src, wx, cx, CHANNELS);
    CLAMP_TAP(2, by, h_src, wy, ry, stride);
    CLAMP_TAP(3, by, h_src, wy, ry, stride);
#endif
    const float wsum = (wx0 + wx1 + wx2 + wx3) * (wy0 + wy1 + wy2 + wy3);
    const TAP_T fv = FILL_OF(fill);
    STORE_PIXEL(FOOT_SUM(TAP_CL, P_CL, X_CL) + (1.0f - wsum) * fv, i * CHANNELS);
}


/* remap_taps: off, frac from pack_taps on this map and CHANNELS; map the float map. */
__kernel void remap_taps(__global const PIXEL_T *src, const int w_src, const int h_src,
                         __global const float *map, __global const int *off,
                         __global const float *frac, __global PIXEL_T *dst,
                         const int w_out, const int h_out, const float4 fill)
{
    /* the last work-item of a row may redo the row's last pixel: same value, no branch */
    const int x = min((int)get_global_id(0), w_out - 1);
    const int i = (int)get_global_id(1) * w_out + x;
    const int stride = w_src * CHANNELS;
    const int o = off[i];
    float wx0, wx1, wx2, wx3, wy0, wy1, wy2, wy3;
    if (o >= 0) {
        const float tx = frac[2 * i], ty = frac[2 * i + 1];
        TAP_WEIGHTS(tx, wx);
        TAP_WEIGHTS(ty, wy);
        __global const PIXEL_T *q = src + o;
        STORE_PIXEL(FAST_SUM(q), i * CHANNELS);
        return;
    }
    remap_border(src, w_src, h_src, map, dst, i, fill);
}

/* ---- the 8-bit linear path of 3 and 4 channels (U8_BLOCK, with PIXEL_T uchar) ----
 * pack_weights: once per map, per output pixel: pack_taps's offset (-1 where the footprint is
 * not inside) and the bilinear weights of its four taps in units of 2^-15, from the exact
 * float32 fractions (tx, ty): w01 = rint(tx (1 - ty) 2^15), w10 = rint((1 - tx) ty 2^15),
 * w11 = rint(tx ty 2^15), w00 = max(2^15 - w01 - w10 - w11, 0): the four sum to 2^15, or to
 * 2^15 + 1 where the other three's roundings overshoot by one (then w00 is 0), and a flat frame
 * stays flat (k 2^15 + k + 67 < (k + 1) 2^15 in the blend below, for every level k <= 255;
 * checked in tests). The source point is not rounded (OpenCV's maps round it to 1/32 px):
 * only each weight is, once, to 2^-15.
 * remap_u8_block: U8_BLOCK = 4 consecutive output pixels of a row per work-item: their offsets
 * and weights in vector loads, each pixel's two footprint rows in two 8-byte loads, the blend
 * in 16-bit lanes, the four pixels in one store. Per tap p w / 2^8 (mul_hi of p 2^8 by w,
 * truncated), summed in units of 2^-7 levels, + 2^6 + 2 (half a level, and the truncations'
 * mean), >> 7: rounded half up from within 2/128 level of sum p w 2^-15, which is within
 * 255 * 1.5 / 2^15 level of the exact bilinear value (the weights' rounding; they sum to 1):
 * 0.03 grey levels in all before the one rounding. A block with a footprint not inside, and a
 * row's last pixels, go pixel by pixel (inside: the same integer blend; not: remap_border).
 * Against one pixel per work-item in float lanes (remap_taps) this does the frame in 0.72-0.74
 * of the time on PoCL (1080p and 4K RGB): fewer instructions per pixel (the blend in 16-bit
 * lanes, about 23), one store per four pixels. Measured and rejected: 8 pixels per work-item,
 * 32-bit lanes (exact sums), a float lerp, the rounding half folded into the taps. */
#if INTERP == 1 && defined(U8_BLOCK)
#if U8_BLOCK != 4 || CHANNELS == 1 || IS_FLOAT
#error "remap.cl: U8_BLOCK must be 4, with CHANNELS 3 or 4 and PIXEL_T uchar"
#endif
typedef char u8_block_needs_uchar_pixels[sizeof(PIXEL_T) == 1 ? 1 : -1];
#define W_ONE 32768                          /* 2^15, the weights' unit */

__kernel void pack_weights(__global const float *map, __global int *off, __global ushort4 *wts,
                           const int n, const int w_src, const int h_src)
{
    const int i = get_global_id(0);
    if (i >= n)
        return;
    int bx, by;
    float tx, ty;
    const int inside = footprint(map[2 * i], map[2 * i + 1], w_src, h_src, &bx, &by, &tx, &ty);
    off[i] = inside ? (by * w_src + bx) * CHANNELS : -1;
    const float one = (float)W_ONE;
    const int w01 = (int)RINTF(tx * (1.0f - ty) * one);
    const int w10 = (int)RINTF((1.0f - tx) * ty * one);
    const int w11 = (int)RINTF(tx * ty * one);
    wts[i] = (ushort4)((ushort)max(W_ONE - w01 - w10 - w11, 0), (ushort)w01, (ushort)w10,
                       (ushort)w11);
}

/* one pixel: taps from q (top-left) and q + stride, weights w = (w00, w01, w10, w11) */
inline ushort4 blend_u8(__global const uchar *q, const int stride, const ushort4 w)
{
    const ushort16 r = convert_ushort16((uchar16)(LOAD8(q), LOAD8(q + stride))) << (ushort)8;
#if CHANNELS == 3
    const ushort16 ww = (ushort16)(w.x, w.x, w.x, w.y, w.y, w.y, 0, 0,
                                   w.z, w.z, w.z, w.w, w.w, w.w, 0, 0);
#else
    const ushort16 ww = (ushort16)(w.xxxx, w.yyyy, w.zzzz, w.wwww);
#endif
    const ushort16 m = mul_hi(r, ww);
    const ushort8 s = m.lo + m.hi;                                  /* the two rows summed */
    return (s.lo + SECOND(s) + (ushort)(64 + 2)) >> (ushort)7;      /* the two columns */
}

#if CHANNELS == 3
#define STORE_ONE(v, p) vstore3(convert_uchar3((v).xyz), 0, (p))
#else
#define STORE_ONE(v, p) vstore4(convert_uchar4(v), 0, (p))
#endif
#if defined(__clang__)
typedef ulong __attribute__((aligned(1))) ulong_unaligned;
typedef uint __attribute__((aligned(1))) uint_unaligned;
#define STORE8(v, p) (*(__global ulong_unaligned *)(p) = as_ulong(v))
#define STORE4(v, p) (*(__global uint_unaligned *)(p) = as_uint(v))
#else
#define STORE8(v, p) vstore8((v), 0, (p))
#define STORE4(v, p) vstore4((v), 0, (p))
#endif

/* off, wts from pack_weights on this map and CHANNELS; map the float map (remap_border) */
__kernel void remap_u8_block(__global const uchar *src, const int w_src, const int h_src,
                             __global const float *map, __global const int *off,
                             __global const ushort4 *wts, __global uchar *dst,
                             const int w_out, const int h_out, const float4 fill)
{
    const int x0 = (int)get_global_id(0) * U8_BLOCK;
    if (x0 >= w_out)
        return;
    const int i0 = (int)get_global_id(1) * w_out + x0;
    const int stride = w_src * CHANNELS;
    if (x0 + U8_BLOCK <= w_out) {
        const int4 o = vload4(0, off + i0);
        if (all(o >= 0)) {
            const ushort16 v = (ushort16)(blend_u8(src + o.s0, stride, wts[i0]),
                                          blend_u8(src + o.s1, stride, wts[i0 + 1]),
                                          blend_u8(src + o.s2, stride, wts[i0 + 2]),
                                          blend_u8(src + o.s3, stride, wts[i0 + 3]));
            __global uchar *p = dst + i0 * CHANNELS;
#if CHANNELS == 3
            const uchar16 b = shuffle(convert_uchar16(v), (uchar16)(0, 1, 2, 4, 5, 6, 8, 9, 10,
                                                                  12, 13, 14, 15, 15, 15, 15));
            STORE8(b.lo, p);
            STORE4(b.s89ab, p + 8);
#else
            const uchar16 b = convert_uchar16(v);
            STORE8(b.lo, p);
            STORE8(b.hi, p + 8);
#endif
            return;
        }
    }
    const int end = min(x0 + U8_BLOCK, w_out) - x0 + i0;
    for (int i = i0; i < end; ++i) {
        const int oi = off[i];
        if (oi >= 0)
            STORE_ONE(blend_u8(src + oi, stride, wts[i]), dst + i * CHANNELS);
        else
            remap_border(src, w_src, h_src, map, dst, i, fill);
    }
}
#endif
#endif

/* corners.cl -- per-corner sums of the chessboard corner fit (gpudist/calib/corners.py): the
 * weighted Gauss-Newton normal equations of the blurred X-junction model and its cost.
 *
 * Model (corner k, pixel p, q = p - c, n_i = (cos a_i, sin a_i)):
 *     I(p) = m + gx qx + gy qy + A erf(n1 . q / s) erf(n2 . q / s)
 * parameters theta = (cx, cy, a1, a2, s, A, m, gx, gy); window weights
 *     w(p) = (1 - |p - o|^2 / rho^2)^2 for |p - o| < rho and p inside the image, else 0,
 * o the window's centre, rho its radius; residual r = I_image(p) - I(p); J = dI / dtheta.
 * corner_normal writes, per corner, the lanes
 *     [0, 45)   H = sum_p w J J^T, upper triangle row-major (a = 0: b = 0..8, a = 1: b = 1..8, ..)
 *     [45, 54)  g = sum_p w J r
 *     54        cost = sum_p w r^2
 *     55        sum_p w
 * corner_cost writes lanes 54 and 55 alone (cost of a trial theta on the same window).
 *
 * Parameters, NPAR REALs per corner, relative to an integer base pixel b (the window's centre
 * rounded half to even): (bx, by, cx - bx, cy - by, a1, a2, s, A, m, gx, gy, ox - bx, oy - by,
 * rho, 0, 0). Offsets from b keep q small, so that float32 (REAL float) stays precise.
 *
 * erf (and its derivative) from a table of polynomials in t = |x| - (k + 1/2) / ERF_INV_WIDTH on
 * ERF_NINT intervals k of [0, ERF_NINT / ERF_INV_WIDTH), ERF_NCOEF coefficients each (lowest
 * first; built by the host, gpudist/calib/corner_sums.py), erf = sign(x) beyond; erf' is the
 * polynomial's derivative. Within 2e-15 of erf (3e-13 for erf'); PoCL's own double erf took
 * 400 ns a call (exp 43 ns) on the shared 2-core CPU, most of a pixel's time.
 *
 * Needs (build options): REAL_DOUBLE (1: float64 maths and sums, needs cl_khr_fp64; 0: float32),
 * ERF_NCOEF, ERF_NINT, ERF_INV_WIDTH (the erf table's layout), ITEM_PER_CORNER, WG work-group
 * size. ITEM_PER_CORNER 0: work-group k serves corner k, its WG work-items (1 or a power of two;
 * the host lowers it until 56 WG REALs of local memory fit the device) striding over the pixels
 * of the box about b that holds the window, then a tree reduction; 1: work-item k serves
 * corner k alone, WG corners per work-group. Kernels: corner_normal, corner_cost.
 * Precision: REAL throughout; the grey levels are float (exact for 8- and 16-bit images).
 * Convention: pixel (0, 0) is the centre of the top-left pixel, x right, y down; image row-major.
 */
#ifndef REAL_DOUBLE
#error "corners.cl needs REAL_DOUBLE (1: float64, 0: float32)"
#endif
#ifndef WG
#error "corners.cl needs WG, the work-group size"
#endif
#if !defined(ERF_NCOEF) || !defined(ERF_NINT) || !defined(ERF_INV_WIDTH)
#error "corners.cl needs ERF_NCOEF, ERF_NINT and ERF_INV_WIDTH (the erf table's layout)"
#endif

#ifndef ITEM_PER_CORNER
#error "corners.cl needs ITEM_PER_CORNER (0: a work-group per corner, 1: a work-item per corner)"
#endif

/* which corner this work-item serves, and its first pixel and stride over the box */
#if ITEM_PER_CORNER
#define CORNER() ((int)get_global_id(0))
#define FIRST_PIXEL 0
#define PIXEL_STRIDE 1
#define REDUCE 0
#else
#define CORNER() ((int)get_group_id(0))
#define FIRST_PIXEL ((int)get_local_id(0))
#define PIXEL_STRIDE WG
#define REDUCE (WG > 1)
#endif

#if REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double REAL;
typedef double2 REAL2;
#else
typedef float REAL;
typedef float2 REAL2;
#endif

#define NPAR 16
#define NH 45
#define NLANE 56

/* The window's pixel i (row-major in the box of half-size `bh` about b): its offset from b
 * in (x, y) and its weight w; 0 when it is outside the window or the image. */
inline REAL window_pixel(__global const REAL *p, const int i, const int bh, const int w,
                         const int h, int2 *pix, REAL2 *off)
{
    const int side = 2 * bh + 1;
    const int ox = i % side - bh, oy = i / side - bh;
    const int x = (int)p[0] + ox, y = (int)p[1] + oy;
    *pix = (int2)(x, y);
    *off = (REAL2)((REAL)ox, (REAL)oy);
    if (x < 0 || x >= w || y < 0 || y >= h)
        return (REAL)0;
    const REAL dx = (REAL)ox - p[11], dy = (REAL)oy - p[12];
    const REAL r2 = (dx * dx + dy * dy) / (p[13] * p[13]);
    return r2 < (REAL)1 ? ((REAL)1 - r2) * ((REAL)1 - r2) : (REAL)0;
}

/* The box half-size that holds the window: |o - b| <= 1/2, so ceil(rho + 1/2). */
inline int box_half(__global const REAL *p)
{
    return (int)ceil(p[13] + (REAL)0.5);
}

/* (erf(x), erf'(x)) from the table (see the header). */
inline REAL2 erf_and_slope(const REAL x, __constant const REAL *tab)
{
    const REAL ax = fabs(x);
    const int k = (int)(ax * (REAL)ERF_INV_WIDTH);
    if (k >= ERF_NINT)
        return (REAL2)(x < (REAL)0 ? (REAL)-1 : (REAL)1, (REAL)0);
    const REAL t = ax - ((REAL)k + (REAL)0.5) / (REAL)ERF_INV_WIDTH;
    __constant const REAL *c = tab + k * ERF_NCOEF;
    REAL v = c[ERF_NCOEF - 1], dv = (REAL)0;
    #pragma unroll
    for (int j = ERF_NCOEF - 2; j >= 0; --j) {
        dv = dv * t + v;
        v = v * t + c[j];
    }
    return (REAL2)(x < (REAL)0 ? -v : v, dv);
}

/* The junction's parameters, with the edge normals and 1 / s formed once per corner. */
typedef struct {
    REAL c1, s1, c2, s2, inv_s, A, m, gx, gy;
    REAL2 c;                                     /* corner, offset from b */
} junction_t;

inline junction_t junction_of(__global const REAL *p)
{
    junction_t j;
    j.c1 = cos(p[4]);
    j.s1 = sin(p[4]);
    j.c2 = cos(p[5]);
    j.s2 = sin(p[5]);
    j.inv_s = (REAL)1 / p[6];
    j.A = p[7];
    j.m = p[8];
    j.gx = p[9];
    j.gy = p[10];
    j.c = (REAL2)(p[2], p[3]);
    return j;
}

/* Model value at offset `off` from b; J (9 REALs) filled when J != 0. */
inline REAL junction(const junction_t *j, const REAL2 off, __constant const REAL *tab, REAL *J)
{
    const REAL2 q = off - j->c;
    const REAL ua = (j->c1 * q.x + j->s1 * q.y) * j->inv_s;
    const REAL ub = (j->c2 * q.x + j->s2 * q.y) * j->inv_s;
    const REAL2 f1 = erf_and_slope(ua, tab), f2 = erf_and_slope(ub, tab);
    const REAL e1 = f1.x, e2 = f2.x;
    const REAL value = j->m + j->gx * q.x + j->gy * q.y + j->A * e1 * e2;
    if (J == 0)
        return value;
    /* erf' (= 2 / sqrt(pi) exp(-u^2)) times A / s */
    const REAL d1 = f1.y * j->A * j->inv_s, d2 = f2.y * j->A * j->inv_s;
    J[0] = -j->gx - (d1 * j->c1 * e2 + e1 * d2 * j->c2);
    J[1] = -j->gy - (d1 * j->s1 * e2 + e1 * d2 * j->s2);
    J[2] = d1 * e2 * (-j->s1 * q.x + j->c1 * q.y);
    J[3] = e1 * d2 * (-j->s2 * q.x + j->c2 * q.y);
    J[4] = -(d1 * ua * e2 + e1 * d2 * ub);
    J[5] = e1 * e2;
    J[6] = (REAL)1;
    J[7] = q.x;
    J[8] = q.y;
    return value;
}

/* Sum the first n lanes of acc over the work-group into out (n <= NLANE). */
inline void reduce_lanes(REAL *acc, const int n, __local REAL *red, __global REAL *out)
{
#if !REDUCE
    for (int a = 0; a < n; ++a)
        out[a] = acc[a];
#else
    const int lid = get_local_id(0);
    for (int a = 0; a < n; ++a)
        red[a * WG + lid] = acc[a];
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int step = WG / 2; step > 0; step >>= 1) {
        if (lid < step)
            for (int a = 0; a < n; ++a)
                red[a * WG + lid] += red[a * WG + lid + step];
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    for (int a = lid; a < n; a += WG)
        out[a] = red[a * WG];
#endif
}

/* The lanes of corner k (all NLANE when `full`, else lanes 54 and 55 alone, the model's value
 * without J) summed over its window into out (NLANE or 2 REALs). */
inline void corner_lanes(__global const float *img, const int w, const int h, const int n,
                         __global const REAL *par, __constant const REAL *tab, const int full,
                         __local REAL *red, __global REAL *out)
{
    const int k = CORNER();
#if ITEM_PER_CORNER
    if (k >= n)             /* the last work-group's spare work-items */
        return;
#endif
    __global const REAL *p = par + (size_t)k * NPAR;
    const int bh = box_half(p);
    const junction_t jn = junction_of(p);
    REAL acc[NLANE];
    #pragma unroll
    for (int a = 0; a < NLANE; ++a)
        acc[a] = (REAL)0;
    for (int i = FIRST_PIXEL; i < (2 * bh + 1) * (2 * bh + 1); i += PIXEL_STRIDE) {
        int2 pix;
        REAL2 off;
        const REAL wt = window_pixel(p, i, bh, w, h, &pix, &off);
        if (wt == (REAL)0)
            continue;
        REAL J[9];
        const REAL r = (REAL)img[(size_t)pix.y * w + pix.x] - junction(&jn, off, tab,
                                                                       full ? J : 0);
        if (full) {
            int lane = 0;
            #pragma unroll
            for (int a = 0; a < 9; ++a) {
                const REAL wa = wt * J[a];
                #pragma unroll
                for (int b = a; b < 9; ++b)
                    acc[lane++] += wa * J[b];
                acc[NH + a] += wa * r;
            }
        }
        acc[54] += wt * r * r;
        acc[55] += wt;
    }
    if (full)
        reduce_lanes(acc, NLANE, red, out + (size_t)k * NLANE);
    else
        reduce_lanes(acc + 54, 2, red, out + (size_t)k * 2);
}

/* Arguments (both kernels):
 *   img     grey levels, h rows of w floats
 *   w, h    image size, pixels
 *   n       number of corners
 *   par     NPAR REALs per corner (see the header)
 *   tab     the erf table, ERF_NINT rows of ERF_NCOEF REALs
 *   out     corner_normal: NLANE REALs per corner (H upper triangle, g, cost, sum of weights);
 *           corner_cost: 2 REALs per corner (cost, sum of weights)
 */
__kernel __attribute__((reqd_work_group_size(WG, 1, 1)))
void corner_normal(__global const float *img, const int w, const int h, const int n,
                   __global const REAL *par, __constant const REAL *tab, __global REAL *out)
{
    __local REAL red[REDUCE ? NLANE * WG : 1];
    corner_lanes(img, w, h, n, par, tab, 1, red, out);
}

__kernel __attribute__((reqd_work_group_size(WG, 1, 1)))
void corner_cost(__global const float *img, const int w, const int h, const int n,
                 __global const REAL *par, __constant const REAL *tab, __global REAL *out)
{
    __local REAL red[REDUCE ? 2 * WG : 1];
    corner_lanes(img, w, h, n, par, tab, 0, red, out);
}

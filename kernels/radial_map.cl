/* radial_map.cl -- per-pixel inverse of the seed's radial model (Alvarez, Gomez, Sendra,
 * section 5.4): the distorted source of every output (undistorted) pixel.
 *
 * For an output pixel p the undistorted point is xh = origin + step * p, at radius
 * rh = |xh - c|. Its distorted source is x = c + lambda (xh - c), where lambda is the positive
 * real root of P(lambda) nearest to 1. Writing rho = lambda rh (the distorted radius), the roots
 * are the solutions of g(rho) = rh with g the undistorted radius of common.clh, and "nearest to
 * 1" is "rho nearest to rh". The host splits (0, inf) at the critical points and poles of g
 * (they do not depend on rh), so g is monotone on each interval and holds at most one root
 * there; the kernel brackets it and solves by safeguarded Newton (Newton steps, bisection when
 * a step leaves the bracket), then keeps the root nearest to rh. No root: NaN (invalid).
 *
 * Needs: NCOEF, MODEL_KIND (common.clh).
 * Kernels: radial_table (the selected root at a table of radii), radial_table_cells (per
 * table cell, its two ends in one record, NaN where they lie on different intervals;
 * radial_table_cells_even, the 16-byte record of even models),
 * radial_map (per pixel, guided by the table; 8 pixels per work-item in double8 vectors),
 * radial_map_full (the full selection for the pixels radial_map left), and radial_table_even /
 * radial_map_even, the same in rh^2 for models without odd powers; the interpolated map
 * radial_hermite_table, radial_hermite_cells, radial_hermite_map (per lane) and
 * radial_hermite_map_grouped (per lane group) -- see their arguments.
 * Build options besides NCOEF, MODEL_KIND: FULL_SPAN, pixels per work-item of radial_map_full
 * (default 64); EVEN (radial_hermite_*: the table in rh^2, default 0); GROUP, lanes per cell
 * read of radial_hermite_map_grouped (4 or 8, default 8).
 * Precision: float64 throughout (root selection near folds needs it); the map is stored float32.
 */
#include "common.clh"

#define MAX_NEWTON 80
/* output pixels per work-item of radial_map and radial_map_even, and their x offsets */
#define LANES 8
#define LANE_X ((double8)(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0))

/* Root of g(rho) = rh on [a, b] where g is monotone, fa = g(a) - rh and fb = g(b) - rh have
 * opposite signs (or one is zero); start from x0 inside (a, b): never at an end, where a
 * pole of the division kind may evaluate with the wrong sign. */
inline double solve_monotone(__constant const double *k, const double rh, double a, double b,
                             const double fa, const double x0)
{
    /* keep lo on the side where f < 0 */
    double lo = (fa < 0.0) ? a : b;
    double hi = (fa < 0.0) ? b : a;
    double x = x0;
    double f_prev = INFINITY;
    for (int it = 0; it < MAX_NEWTON; ++it) {
        const double2 g = undistorted_radius(k, x);
        const double f = g.x - rh;
        if (f < 0.0) lo = x; else hi = x;
        double xn = x - f / g.y;
        /* rtsafe: bisect when Newton leaves the bracket, when |f| does not halve, or when it
         * stalls far from a root (next to a pole the step is tiny while f is huge) */
        const bool small_f = fabs(f) <= 1e-9 * fmax(1.0, rh);
        const bool stalled = !small_f && fabs(xn - x) <= 1e-13 * fmax(1.0, fabs(x));
        const bool newton = (xn - lo) * (xn - hi) <= 0.0 && isfinite(xn)
                            && fabs(f) <= 0.5 * fabs(f_prev) && !stalled;
        xn = newton ? xn : 0.5 * (lo + hi);
        f_prev = f;
        const double tol = 1e-13 * fmax(1.0, fabs(xn));
        const bool done = f == 0.0 || (small_f && fabs(xn - x) <= tol) || fabs(hi - lo) <= tol;
        x = xn;
        if (done)
            break;
    }
    return x;
}

/* The root of g(rho) = rh nearest to rh over every interval of monotony, 0 < rho <= rho_max;
 * NaN where none. *which receives the interval's index (-1: none). */
inline double select_root(__constant const double *k, __constant const double4 *iv,
                          const int n_iv, const double rh, const double lambda_max, int *which)
{
    const double rho_max = lambda_max * rh;
    double best = NAN;
    double best_dist = INFINITY;
    *which = -1;
    for (int m = 0; m < n_iv; ++m) {
        const double4 v = iv[m];
        if (v.x >= rho_max)
            break;
        const bool cut = v.y > rho_max;
        const double b = cut ? rho_max : v.y;
        const double gb = cut ? undistorted_radius(k, b).x : v.w;
        const double fa = v.z - rh, fb = gb - rh;
        const bool bracket = (fa <= 0.0 && fb >= 0.0) || (fa >= 0.0 && fb <= 0.0);
        if (!bracket)
            continue;
        const double root = solve_monotone(k, rh, v.x, b, fa,
                                           clamp(rh, v.x + 1e-9 * (b - v.x), b - 1e-9 * (b - v.x)));
        const double dist = fabs(root - rh);
        if (root > 0.0 && dist < best_dist) {
            best_dist = dist;
            best = root;
            *which = m;
        }
    }
    return best;
}

/* Radius table: the selected root at n radii rh_j = j * dr (j = 0 .. n - 1), with its slope
 * drho/drh = 1 / g'(rho) and its interval (-1: none). Arguments as radial_map's. */
__kernel void radial_table(__global double2 *table, __global int *which, const int n,
                           const double dr, __constant const double *k,
                           __constant const double4 *iv, const int n_iv, const double lambda_max)
{
    const int j = get_global_id(0);
    if (j >= n)
        return;
    const double rh = j * dr;
    int m;
    const double rho = select_root(k, iv, n_iv, rh, lambda_max, &m);
    const double2 g = undistorted_radius(k, isfinite(rho) ? rho : 0.0);
    table[j] = (double2)(rho, 1.0 / g.y);
    which[j] = (j == 0) ? -1 : m;    /* rh = 0 is always resolved per pixel */
}

/* The record of table cell j (j < n - 1), what a pixel between radii j and j + 1 reads in
 * one load: (value_j, slope_j, value_j+1, slope_j+1) of the table when both radii chose the
 * same interval, else (NaN, ...), which sends the pixel to radial_map_full. */
__kernel void radial_table_cells(__global const double *table, __global const int *which,
                                 __global double4 *cells, const int n)
{
    const int j = get_global_id(0);
    if (j >= n - 1)
        return;
    const bool ok = which[j] >= 0 && which[j] == which[j + 1];
    cells[j] = ok ? vload4(0, table + 2 * j) : (double4)(NAN);
}

/* The even models' record of cell j, 16 bytes: (lambda_j, and in the bits of the second double
 * the floats (lambda_j+1 - lambda_j, slope_j)), lambda_j NaN where the ends lie on different
 * intervals. Float32 is enough there: the difference is ~1e-5 and the slope only scales a
 * Newton step of ~1e-8. */
__kernel void radial_table_cells_even(__global const double *table, __global const int *which,
                                      __global double2 *cells, const int n)
{
    const int j = get_global_id(0);
    if (j >= n - 1)
        return;
    const bool ok = which[j] >= 0 && which[j] == which[j + 1];
    const double lam = table[2 * j];
    const float2 rest = (float2)((float)(table[2 * j + 2] - lam), (float)table[2 * j + 1]);
    cells[j] = (double2)(ok ? lam : NAN, as_double(rest));
}

/* Arguments:
 *   map       out, float2 per output pixel, row-major (w_out * h_out): source (x, y), NaN if none
 *   slow      out, one flag per LANES pixels of a row (ceil(w_out / LANES) per row): 1 where
 *             radial_map_full must solve some of them (those radial_map left NaN)
 *   w_out, h_out   output grid size
 *   origin, step   undistorted point of output pixel p: origin + step * p
 *   center         distortion centre c (pixels)
 *   k              NCOEF model coefficients
 *   iv             n_iv intervals of monotony of g, (a, b, g(a+), g(b-)), b = +inf on the last
 *   lambda_max     roots are sought in 0 < lambda <= lambda_max (rho <= lambda_max rh): a source
 *                  farther out is no source (docs/conventions.md)
 *   table, n_table, dr   the radius table of radial_table (n_table radii j dr), covering
 *                  every rh of the grid (the map kernels read only its cells)
 *   cells          its cell records (radial_table_cells)
 *   inv_dr         1 / dr
 *
 * Each pixel solves its own root. radial_map (eight pixels per work-item): when the two table
 * radii around the pixel's rh chose the same interval, a cubic Hermite guess from them is
 * polished by a Newton step on that interval, accepted when the guess's residual shows it was
 * already within ~1e-7 px. Every other pixel (a branch switch, a fold, no root, the centre) is
 * flagged, and radial_map_full runs the full selection over every interval for it.
 */
inline float2 source_point(const double2 center, const double2 d, const double rh,
                           const double rho, __constant const double *k)
{
    /* the centre maps to itself when L(0) > 0 (lambda = 1/k_0 or k_0 > 0) */
    const float2 none = (float2)(NAN, NAN);
    if (rh == 0.0)
        return k[0] > 0.0 ? convert_float2(center) : none;
    return isfinite(rho) ? convert_float2(center + (rho / rh) * d) : none;
}

/* Position t_raw (in table steps) clamped to the last cell: the host sizes the table to the
 * grid's farthest corner, and the clamp (which also sends NaN there) keeps an overflowing
 * radius from reading outside it. */
ALWAYS_INLINE double8 table_position8(const double8 t_raw, const int n_table)
{
    const double last = (double)(n_table - 2);
    return select((double8)(last), t_raw, t_raw < last);
}

/* The cell records of the eight lanes (one 32-byte load each), transposed: c.x holds the
 * lanes' value_j, c.y their slope_j, and so on. */
typedef struct { double8 x, y, z, w; } cells8;

ALWAYS_INLINE cells8 load_cells8(__global const double4 *cells, const int8 j)
{
    const double4 c0 = cells[j.s0], c1 = cells[j.s1], c2 = cells[j.s2], c3 = cells[j.s3];
    const double4 c4 = cells[j.s4], c5 = cells[j.s5], c6 = cells[j.s6], c7 = cells[j.s7];
    cells8 c;
    c.x = (double8)(c0.x, c1.x, c2.x, c3.x, c4.x, c5.x, c6.x, c7.x);
    c.y = (double8)(c0.y, c1.y, c2.y, c3.y, c4.y, c5.y, c6.y, c7.y);
    c.z = (double8)(c0.z, c1.z, c2.z, c3.z, c4.z, c5.z, c6.z, c7.z);
    c.w = (double8)(c0.w, c1.w, c2.w, c3.w, c4.w, c5.w, c6.w, c7.w);
    return c;
}

/* The even records of the eight lanes: lambda_j, its difference to lambda_j+1, the slope. */
ALWAYS_INLINE double8 load_cells8_even(__global const double2 *cells, const int8 j, double8 *dlam,
                                       double8 *slope)
{
    const double2 c0 = cells[j.s0], c1 = cells[j.s1], c2 = cells[j.s2], c3 = cells[j.s3];
    const double2 c4 = cells[j.s4], c5 = cells[j.s5], c6 = cells[j.s6], c7 = cells[j.s7];
    const float16 rest = as_float16((double8)(c0.y, c1.y, c2.y, c3.y, c4.y, c5.y, c6.y, c7.y));
    *dlam = convert_double8(rest.even);
    *slope = convert_double8(rest.odd);
    return (double8)(c0.x, c1.x, c2.x, c3.x, c4.x, c5.x, c6.x, c7.x);
}

/* Undistorted radius g(rho) (common.clh) of eight radii. */
ALWAYS_INLINE double8 undistorted_radius8(__constant const double *k, const double8 rho)
{
    double8 p = (double8)(k[NCOEF - 1]);
    #pragma unroll
    for (int m = NCOEF - 2; m >= 0; --m)
        p = p * rho + k[m];
#if MODEL_KIND == 0
    return rho * p;
#else
    return rho / p;
#endif
}

/* The eight map entries of a work-item (NaN where not fast) and its group flag (1: some pixel
 * of the eight is left to radial_map_full), stored from pixel i0 of the map and at *flag;
 * n lanes are inside the row. */
ALWAYS_INLINE void store_radial8(__global float *map, __global uchar *flag, const int i0,
                                 const int n, const double2 center, const double8 lam,
                                 const double8 dx, const double dy, const long8 fast)
{
    store_map8(map + 2 * i0, convert_float8(center.x + lam * dx),
               convert_float8(center.y + lam * dy), n);
    const long8 left = ~fast;
    const long any = (left.s0 | left.s1 | left.s2 | left.s3) | (left.s4 | left.s5 | left.s6
                                                                  | left.s7);
    *flag = any != 0 ? 1 : 0;
}

/* Work-item (i, y) maps the LANES output pixels x = LANES i .. LANES i + LANES - 1 of row y in
 * explicit double8 vectors (PoCL leaves the scalar form unvectorised). Global size:
 * (ceil(w_out / LANES), h_out), padded. */
__kernel void radial_map(__global float *map, __global uchar *slow, const int w_out,
                         const int h_out, const double2 origin, const double step,
                         const double2 center, __constant const double *k,
                         __global const double4 *cells, const int n_table, const double dr,
                         const double inv_dr)
{
    const int px0 = get_global_id(0) * LANES, py = get_global_id(1);
    if (px0 >= w_out || py >= h_out)
        return;
    const double8 dx = origin.x + step * (LANE_X + (double)px0) - center.x;
    const double dy = origin.y + step * py - center.y;
    const double8 rh = sqrt(dx * dx + dy * dy);
    const double8 t = table_position8(rh * inv_dr, n_table);
    const int8 j = convert_int8(t);
    const double8 u = t - convert_double8(j);
    const cells8 c = load_cells8(cells, j);
    const double8 r0 = c.x, s0 = c.y, r1 = c.z, s1 = c.w;
    const double8 h00 = (1.0 + 2.0 * u) * (1.0 - u) * (1.0 - u), h10 = u * (1.0 - u) * (1.0 - u);
    const double8 h01 = u * u * (3.0 - 2.0 * u), h11 = u * u * (u - 1.0);
    double8 rho = h00 * r0 + h01 * r1 + dr * (h10 * s0 + h11 * s1);
    /* Newton step with the interpolated slope 1/g' (no division): the guess is within ~1e-7
     * px and the slope within ~1e-4 relative, so the step lands at rounding level */
    const double8 f = undistorted_radius8(k, rho) - rh;
    rho -= f * ((1.0 - u) * s0 + u * s1);
    /* both ends of the cell chose the same interval, on which g is monotone (else the record
     * is NaN, and so is f): the root lies between them, and the residual shows the guess
     * converged to it */
    const long8 fast = fabs(f) <= 1e-7 * fmax(1.0, rh);
    const double8 lam = select((double8)(NAN), rho / rh, fast);
    store_radial8(map, slow + py * get_global_size(0) + get_global_id(0), py * w_out + px0,
                  w_out - px0, center, lam, dx, dy, fast);
}

/* The full selection for the pixels radial_map left (NaN in a flagged group); arguments as
 * radial_map's, n_groups the flags per row. Work-item (i, y) scans FULL_SPAN pixels of row y
 * (a multiple of LANES; few are left: a tight scalar scan beats one work-item per pixel). */
#ifndef FULL_SPAN
#define FULL_SPAN 64
#endif
__kernel void radial_map_full(__global float2 *map, __global const uchar *slow, const int n_groups,
                              const int w_out, const int h_out, const double2 origin,
                              const double step,
                              const double2 center, __constant const double *k,
                              __constant const double4 *iv, const int n_iv,
                              const double lambda_max)
{
    const int g0 = get_global_id(0) * (FULL_SPAN / LANES);
    const int py = get_global_id(1);
    if (py >= h_out)
        return;
    const int x1 = min((g0 + FULL_SPAN / LANES) * LANES, w_out);
    __global const uchar *row = slow + py * n_groups;
    __global const float *mrow = (__global const float *)(map + py * w_out);
    for (int px = g0 * LANES; px < x1; ++px) {
        /* a group of LANES pixels at a time where none is left */
        if (px % LANES == 0 && !row[px / LANES]) {
            px += LANES - 1;
            continue;
        }
        if (!isnan(mrow[2 * px]))
            continue;
        const double2 d = origin + step * (double2)((double)px, (double)py) - center;
        const double rh = length(d);
        int m;
        const double rho = select_root(k, iv, n_iv, rh, lambda_max, &m);
        map[py * w_out + px] = source_point(center, d, rh, rho, k);
    }
}

/* P(w) and P'(w) of an even model, L(rho) = P(rho^2): P(w) = sum_i k_2i w^i. */
inline double2 even_poly(__constant const double *k, const double w)
{
    double p = k[2 * ((NCOEF - 1) / 2)];
    double dp = 0.0;
    #pragma unroll
    for (int i = (NCOEF - 1) / 2 - 1; i >= 0; --i) {
        dp = dp * w + p;
        p = p * w + k[2 * i];
    }
    return (double2)(p, dp);
}

/* -- Even models (k_j = 0 for every odd j, the usual (k2, k4) fit): the same solve in the
 * squared radius u = rh^2, without a square root or a division per pixel. With w = lambda^2 u
 * and P(w) = sum_i k_2i w^i, P(lambda) of the seed (section 5.4) is, up to sign,
 *   polynomial: F(lambda, u) = lambda P(w) - 1,   dF/dlambda = P(w) + 2 w P'(w)
 *   division:   F(lambda, u) = P(w) - lambda,     dF/dlambda = 2 w P'(w) / lambda - 1
 * and F = (g(rho) - rh) / rh (polynomial) or a like relative residual (division). */
inline double2 even_residual(__constant const double *k, const double lam, const double u)
{
    const double w = lam * lam * u;
    const double2 pp = even_poly(k, w);
    const double p = pp.x, dp = pp.y;
#if MODEL_KIND == 0
    return (double2)(lam * p - 1.0, p + 2.0 * w * dp);
#else
    return (double2)(p - lam, 2.0 * w * dp / lam - 1.0);
#endif
}

/* Table in u: lambda at u_j = j du (j >= 1; rh = 0 is resolved per pixel), the Newton slope
 * 1 / dF/dlambda there, and the interval of the selected root. */
__kernel void radial_table_even(__global double *table, __global int *which, const int n,
                                const double du, __constant const double *k,
                                __constant const double4 *iv, const int n_iv,
                                const double lambda_max)
{
    const int j = get_global_id(0);
    if (j >= n)
        return;
    const double rh = sqrt(j * du);
    int m;
    const double rho = select_root(k, iv, n_iv, rh, lambda_max, &m);
    const double lam = (j > 0 && isfinite(rho)) ? rho / rh : 1.0;
    table[2 * j] = lam;
    table[2 * j + 1] = 1.0 / even_residual(k, lam, j * du).y;
    which[j] = (j == 0) ? -1 : m;
}

/* radial_map for even models: arguments as radial_map's, the table and du in u = rh^2, the
 * cells radial_table_cells_even's; eight pixels per work-item, as radial_map. */
__kernel void radial_map_even(__global float *map, __global uchar *slow, const int w_out,
                              const int h_out, const double2 origin, const double step,
                              const double2 center, __constant const double *k,
                              __global const double2 *cells, const int n_table,
                              const double du, const double inv_du)
{
    const int px0 = get_global_id(0) * LANES, py = get_global_id(1);
    if (px0 >= w_out || py >= h_out)
        return;
    const double8 dx = origin.x + step * (LANE_X + (double)px0) - center.x;
    const double dy = origin.y + step * py - center.y;
    const double8 u2 = dx * dx + dy * dy;
    const double8 t = table_position8(u2 * inv_du, n_table);
    const int8 j = convert_int8(t);
    const double8 a = t - convert_double8(j);
    double8 dlam, slope;
    const double8 lam0 = load_cells8_even(cells, j, &dlam, &slope);
    /* linear guess (lambda is smooth in u for an even model), one Newton step with the
     * table's slope; accepted when the guess's relative residual is below 1e-7 (NaN: the
     * cell's ends chose different intervals) */
    double8 lam = lam0 + a * dlam;
    /* F(lambda, u) of even_residual, eight lanes */
    const double8 w = lam * lam * u2;
    double8 p = (double8)(k[2 * ((NCOEF - 1) / 2)]);
    #pragma unroll
    for (int m = (NCOEF - 1) / 2 - 1; m >= 0; --m)
        p = p * w + k[2 * m];
#if MODEL_KIND == 0
    const double8 f = lam * p - 1.0;
#else
    const double8 f = p - lam;
#endif
    lam -= f * slope;
    const long8 fast = fabs(f) <= 1e-7;
    store_radial8(map, slow + py * get_global_size(0) + get_global_id(0), py * w_out + px0,
                  w_out - px0, center, select((double8)(NAN), lam, fast), dx, dy, fast);
}

#ifndef EVEN
#define EVEN 0
#endif

/* -- The interpolated map (radial_hermite_*): where every cell of a table of lambda over s
 * (s = rh, or u = rh^2 for an even model) keeps one interval of monotony and passes the
 * midpoint check below, lambda is a cubic Hermite interpolant of the table, exact values and
 * exact derivatives at both ends, and each pixel evaluates it: no root, no flag, no second
 * pass. The interpolant's error, h^4 t^2 (1 - t)^2 lambda''''(xi) / 4!, peaks at the cell's
 * midpoint t = 1/2: radial_hermite_cells measures it there (and at t = 1/4, 3/4) by one Newton
 * step of the exact inverse and refuses the cell (status 0) when it exceeds tol_px in the
 * source radius; the
 * host then builds the map by radial_map + radial_map_full instead.
 *
 * lambda and dlambda/ds from F(lambda, s) = 0, F = lambda L(rho) - 1 (polynomial) or
 * lambda - L(rho) (division), rho = lambda rh (seed, section 5.4): dlambda/drh = -F_rh / F_lam
 * with F_lam = g'(rho) (polynomial) or 1 - rh L'(rho) (division), F_rh = lambda^2 L'(rho)
 * (polynomial) or -lambda L'(rho) (division); dlambda/du = dlambda/drh / (2 rh), written
 * without the division so that it holds at rh = 0 (L'(rho) = 2 rho P'(w) for an even L).
 * Returns (F / F_lam, the Newton correction of lambda, and dlambda/ds). */
inline double2 lambda_slope(__constant const double *k, const double lam, const double rh)
{
    const double rho = lam * rh;
    const double2 l = poly_and_deriv(k, rho);
#if EVEN
    const double dl = lam * even_poly(k, rho * rho).y;      /* L'(rho) / (2 rh) */
#else
    const double dl = l.y;
#endif
#if MODEL_KIND == 0
    const double f_lam = l.x + rho * l.y;
    return (double2)((lam * l.x - 1.0) / f_lam, -lam * lam * dl / f_lam);
#else
    const double f_lam = 1.0 - rh * l.y;
    return (double2)((lam - l.x) / f_lam, lam * dl / f_lam);
#endif
}

/* Table j = 0 .. n - 1 at s_j = j ds: (lambda, dlambda/ds * ds) and the interval of the
 * selected root (-1: none). At s = 0, lambda's limit 1 / k_0 (polynomial) or k_0 (division),
 * on the interval of s_1's root, when k_0 > 0. EVEN: s = rh^2. */
__kernel void radial_hermite_table(__global double2 *table, __global int *which, const int n,
                                   const double ds, __constant const double *k,
                                   __constant const double4 *iv, const int n_iv,
                                   const double lambda_max)
{
    const int j = get_global_id(0);
    if (j >= n)
        return;
    const double s = j * ds;
    const double rh = EVEN ? sqrt(s) : s;
    int m;
    double lam;
    if (j == 0) {
        const double rh1 = EVEN ? sqrt(ds) : ds;
        select_root(k, iv, n_iv, rh1, lambda_max, &m);
        m = (k[0] > 0.0) ? m : -1;
        lam = (MODEL_KIND == 0) ? 1.0 / k[0] : k[0];
    } else {
        lam = select_root(k, iv, n_iv, rh, lambda_max, &m) / rh;
    }
    const double slope = isfinite(lam) ? lambda_slope(k, lam, rh).y : NAN;
    table[j] = (double2)(lam, slope * ds);
    which[j] = isfinite(lam) && isfinite(slope) ? m : -1;
}

/* Whether the table entries i0 .. i1 (clipped to 0 .. n - 1) all chose interval which[j]. */
inline bool one_interval(__global const int *which, const int n, const int j, const int i0,
                         const int i1)
{
    bool ok = which[j] >= 0;
    for (int i = max(i0, 0); i <= min(i1, n - 1); ++i)
        ok = ok && which[i] == which[j];
    return ok;
}

/* The radius at s = (j + t) ds (clamped to s >= 0), and the distance of the interpolant c of
 * cell j there to the root, in lambda (one Newton step of F). */
inline double radius_at(const int j, const double t, const double ds)
{
    const double s = fmax((j + t) * ds, 0.0);
    return EVEN ? sqrt(s) : s;
}

inline double lambda_error(__constant const double *k, const double4 c, const int j,
                           const double t, const double ds)
{
    const double lam = c.x + t * (c.y + t * (c.z + t * c.w));
    return fabs(lambda_slope(k, lam, radius_at(j, t, ds)).x);
}

/* Cell j (j < n - 1): the cubic lambda(s_j + t ds) = c.x + t (c.y + t (c.z + t c.w)) of the
 * Hermite interpolant of its ends, and its status bits:
 *   1  both ends chose the same interval and the interpolant at t = 1/4, 1/2, 3/4 is within
 *      tol_px of the root in the source radius (one Newton step of F). The midpoint bounds the
 *      remainder; the quarters also catch a wrong slope, to which the midpoint is blind when
 *      the error is the same at both ends.
 *   2, 4  besides, the same holds on the cell widened by reach.x (bit 2), reach.y (bit 4)
 *      cells on each side, t = -reach .. 1 + reach (s >= 0), every table entry there on that
 *      interval: the cubic then serves every pixel of a lane group whose centre lies in the
 *      cell (radial_hermite_map_grouped). The remainder h^4 t^2 (1 - t)^2 lambda^(4)(xi) / 4!
 *      peaks at the widened ends, where its lambda error is checked times the largest radius
 *      of the widening (a bound in px anywhere inside). */
__kernel void radial_hermite_cells(__global const double2 *table, __global const int *which,
                                   __global double4 *cells, __global uchar *status, const int n,
                                   const double ds, const double tol_px,
                                   __constant const double *k, const double2 reach)
{
    const int j = get_global_id(0);
    if (j >= n - 1)
        return;
    const double2 a = table[j], b = table[j + 1];
    const double d = b.x - a.x;
    const double4 c = (double4)(a.x, a.y, 3.0 * d - 2.0 * a.y - b.y, a.y + b.y - 2.0 * d);
    cells[j] = c;
    bool ok = one_interval(which, n, j, j, j + 1);
    for (int q = 1; q <= 3; ++q)
        ok = ok && lambda_error(k, c, j, 0.25 * q, ds) * radius_at(j, 0.25 * q, ds) <= tol_px;
    uchar bits = ok ? 1 : 0;
    for (int g = 0; g < 2; ++g) {
        /* the ends of the widening (not below s = 0), in lambda times the largest radius */
        const double r = g == 0 ? reach.x : reach.y;
        const int m = (int)ceil(r);
        const double t0 = fmax(-r, -(double)j), rh1 = radius_at(j, 1.0 + r, ds);
        const bool wide = ok && one_interval(which, n, j, j - m, j + 1 + m)
                          && lambda_error(k, c, j, t0, ds) * rh1 <= tol_px
                          && lambda_error(k, c, j, 1.0 + r, ds) * rh1 <= tol_px;
        bits |= wide ? (uchar)(2 << g) : (uchar)0;
    }
    status[j] = bits;
}

/* The map from the Hermite cells: arguments as radial_map's, cells radial_hermite_cells',
 * inv_ds 1 / ds; every cell has status 1 (the host checks). Eight pixels per work-item. */
__kernel void radial_hermite_map(__global float *map, const int w_out, const int h_out,
                                 const double2 origin, const double step, const double2 center,
                                 __global const double4 *cells, const int n_table,
                                 const double inv_ds)
{
    const int px0 = get_global_id(0) * LANES, py = get_global_id(1);
    if (px0 >= w_out || py >= h_out)
        return;
    const double8 dx = origin.x + step * (LANE_X + (double)px0) - center.x;
    const double dy = origin.y + step * py - center.y;
    const double8 u2 = dx * dx + dy * dy;
#if EVEN
    const double8 s = u2;
#else
    const double8 s = sqrt(u2);
#endif
    const double8 t = table_position8(s * inv_ds, n_table);
    const int8 j = convert_int8(t);
    const double8 a = t - convert_double8(j);
    const cells8 c = load_cells8(cells, j);
    const double8 lam = c.x + a * (c.y + a * (c.z + a * c.w));
    store_map8(map + 2 * (py * w_out + px0), convert_float8(center.x + lam * dx),
               convert_float8(center.y + lam * dy), w_out - px0);
}

/* The map from the widened Hermite cells (status bit 2 or 4 of radial_hermite_cells, the host
 * checks): arguments as radial_hermite_map's. Each group of GROUP lanes (4 or 8) of a
 * work-item reads the one cell holding its centre s_c = (s_first + s_last) / 2, a broadcast
 * load instead of one gathered record per lane; every lane of the group lies within the
 * widened cell (the host's reach bounds |s - s_c| over GROUP pixels). Lanes past the row end
 * take the row's last pixel, so that the centre stays on the grid the table covers. */
#ifndef GROUP
#define GROUP 8
#endif
__kernel void radial_hermite_map_grouped(__global float *map, const int w_out, const int h_out,
                                         const double2 origin, const double step,
                                         const double2 center, __global const double4 *cells,
                                         const int n_table, const double inv_ds)
{
    const int px0 = get_global_id(0) * LANES, py = get_global_id(1);
    if (px0 >= w_out || py >= h_out)
        return;
    const double8 x = fmin(LANE_X + (double)px0, (double)(w_out - 1));
    const double8 dx = origin.x + step * x - center.x;
    const double dy = origin.y + step * py - center.y;
    const double8 u2 = dx * dx + dy * dy;
#if EVEN
    const double8 s = u2 * inv_ds;
#else
    const double8 s = sqrt(u2) * inv_ds;
#endif
    const double last = (double)(n_table - 2);
#if GROUP == 8
    const int j = (int)fmin(0.5 * (s.s0 + s.s7), last);
    const double4 c = cells[j];
    const double8 a = s - (double)j;
    const double8 lam = c.x + a * (c.y + a * (c.z + a * c.w));
#elif GROUP == 4
    const int j0 = (int)fmin(0.5 * (s.s0 + s.s3), last);
    const int j1 = (int)fmin(0.5 * (s.s4 + s.s7), last);
    const double4 c0 = cells[j0], c1 = cells[j1];
    const double8 a = s - (double8)((double4)((double)j0), (double4)((double)j1));
    const double8 cx = (double8)((double4)(c0.x), (double4)(c1.x));
    const double8 cy = (double8)((double4)(c0.y), (double4)(c1.y));
    const double8 cz = (double8)((double4)(c0.z), (double4)(c1.z));
    const double8 cw = (double8)((double4)(c0.w), (double4)(c1.w));
    const double8 lam = cx + a * (cy + a * (cz + a * cw));
#else
#error "GROUP: expected 4 or 8"
#endif
    store_map8(map + 2 * (py * w_out + px0), convert_float8(center.x + lam * dx),
               convert_float8(center.y + lam * dy), w_out - px0);
}

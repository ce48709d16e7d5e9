/* camera_map.cl -- the map of the pinhole camera with OpenCV's distortion model (seed note
 * eqs. 5-6, 15-18; OpenCV's initUndistortRectifyMap with R and P): the distorted source of every
 * output (undistorted, rectified) pixel.
 *
 * For an output pixel p = (px, py): the ray in the camera frame is
 *   (x, y, w) = Hinv (px, py, 1),  x /= w, y /= w         (Hinv = (P R)^-1)
 * its distorted point by the forward model, in closed form (no root needed):
 *   r2 = x^2 + y^2, L = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
 *   x'' = x L + 2 p1 x y + p2 (r2 + 2 x^2) + s1 r2 + s2 r2^2
 *   y'' = y L + p1 (r2 + 2 y^2) + 2 p2 x y + s3 r2 + s4 r2^2
 *   (xd, yd, 1) ~ T (x'', y'', 1)                          (T the tilted-sensor matrix)
 * and the source pixel (u, v) = (fx xd + skew yd + cx, fy yd + cy).
 * Invalid (NaN): w <= 0 (behind the camera) or r2 >= r2_max, the first fold of the radial part,
 * past which the forward model no longer has one source per ray (+inf when it never folds).
 *
 * Needs: DIST_TERMS (5: Brown-Conrady; 8: + rational k4..k6; 12: + thin prism s1..s4;
 *        14: + tilt; default 14), the structure of the model: which terms are evaluated.
 *        PROJECTIVE (default 1): 0 when Hinv's last row is (0, 0, 1) (no rectification: w = 1,
 *        no division; the same values, bit for bit, as the division by 1).
 * Kernel: camera_map -- see its argument list; work-item (i, y) maps the LANES = 8 output
 * pixels x = 8 i .. 8 i + 7 of row y, in explicit double8 vectors (PoCL leaves the scalar
 * form of this kernel unvectorised: measured 3.5x slower, bench/bench_undistort.py).
 * Convention: pixel (0, 0) is the centre of the top-left pixel, x right, y down.
 * Precision: float64 throughout; the map is stored float32.
 */
#include "common.clh"

#define LANES 8

#ifndef DIST_TERMS
#define DIST_TERMS 14               /* every term: right for any model, only slower */
#endif
#ifndef PROJECTIVE
#define PROJECTIVE 1
#endif

/* Arguments:
 *   map          out, float2 per output pixel, row-major (w_out * h_out): source (u, v) or NaN,
 *                read as floats (x, y interleaved)
 *   w_out, h_out output grid size
 *   prm          37 doubles: Hinv (9, row-major), fx, skew, cx, fy, cy, the 14 coefficients
 *                k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tau_x, tau_y (OpenCV's
 *                order; only DIST_TERMS are read), T (9, row-major; read when DIST_TERMS = 14)
 *   r2_max       squared normalised radius of the first fold (may be +inf)
 * Global size: (ceil(w_out / LANES), h_out), padded.
 */
__kernel void camera_map(__global float *map, const int w_out, const int h_out,
                         __constant const double *prm, const double r2_max)
{
    const int px0 = get_global_id(0) * LANES;
    const int py = get_global_id(1);
    if (px0 >= w_out || py >= h_out)
        return;
    const double8 u = (double8)((double)px0) + (double8)(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0,
                                                          7.0);
    const double v = (double)py;
    const double8 hx = prm[0] * u + prm[1] * v + prm[2];
    const double8 hy = prm[3] * u + prm[4] * v + prm[5];
#if PROJECTIVE
    const double8 hw = prm[6] * u + prm[7] * v + prm[8];
    const double8 x = hx / hw, y = hy / hw;
#else
    const double8 x = hx, y = hy;
#endif
    const double8 r2 = x * x + y * y;
    __constant const double *k = prm + 14;
    double8 l = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
#if DIST_TERMS >= 8
    l /= 1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7]));
#endif
    const double8 xy2 = 2.0 * x * y;
    double8 xd = x * l + k[2] * xy2 + k[3] * (r2 + 2.0 * x * x);
    double8 yd = y * l + k[2] * (r2 + 2.0 * y * y) + k[3] * xy2;
#if DIST_TERMS >= 12
    xd += r2 * (k[8] + r2 * k[9]);
    yd += r2 * (k[10] + r2 * k[11]);
#endif
#if DIST_TERMS >= 14
    __constant const double *t = prm + 28;
    const double8 tw = t[6] * xd + t[7] * yd + t[8];
    const double8 tx = (t[0] * xd + t[1] * yd + t[2]) / tw;
    yd = (t[3] * xd + t[4] * yd + t[5]) / tw;
    xd = tx;
#endif
    /* invalid: behind the camera or past the fold */
#if PROJECTIVE
    const int8 ok = convert_int8((hw > 0.0) & (r2 < r2_max));
#else
    const int8 ok = convert_int8(r2 < r2_max);
#endif
    const float8 none = (float8)(NAN);
    const float8 sx = select(none, convert_float8(prm[9] * xd + prm[10] * yd + prm[11]), ok);
    const float8 sy = select(none, convert_float8(prm[12] * yd + prm[13]), ok);
    store_map8(map + 2 * (py * w_out + px0), sx, sy, w_out - px0);
}

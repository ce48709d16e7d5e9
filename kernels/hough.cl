/* hough.cl -- the distortion-aware Hough transform (after Aleman-Flores, Alvarez, Gomez,
 * Santana-Cedres, "Automatic lens distortion correction using one-parameter division models",
 * IPOL 2014): for each candidate strength k of the one-parameter division model
 *     x_u = c + (x - c) / L(r),  L(r) = 1 + k r^2,  r = |x - c|,
 * every edge point and its orientation are corrected, and the point votes in the (theta, rho)
 * accumulator of that strength for the few angles theta near its corrected normal.
 *
 * Orientation (the differential of the model): the edge tangent t = (-ny, nx) maps to
 *     t' = J t = t / L - (L'(r) / (r L^2)) (d . t) d,   d = x - c,  L'(r) / r = 2 k,
 * and the corrected normal is n' = (t'_y, -t'_x) / |t'|.
 * Lines: rho = (x_u - c) . (cos theta, sin theta), theta in [0, pi) (bin j covers
 * [j, j + 1) pi / n_theta), rho in [-R_q, R_q] over n_rho bins; R_q (per strength) is the
 * corrected radius of the farthest image corner, so every strength gets the same number of bins
 * across the image. A theta window crossing 0 or pi continues on the other side (bin j is
 * always the angle theta_j, rho = u . n_j); neighbours across the wrap are (theta, rho) and
 * (theta +- pi, -rho), hence the mirrored rho of hough_peaks.
 *
 * Needs: nothing at build time (sizes and strengths are arguments).
 * Kernels: hough_vote, hough_peaks.
 * Convention: pixel (0, 0) is the centre of the top-left pixel, x right, y down.
 */

/* Arguments:
 *   pts      n edge points (x, y, nx, ny): position (pixels) and unit gradient direction
 *   n        number of points
 *   center   distortion centre c (pixels)
 *   ks       n_k strengths k (1 / pixel^2); k = 0 votes the points as they are
 *   radius   n_k half-ranges R_q of rho (pixels)
 *   n_k, n_theta, n_rho   accumulator sizes
 *   trig     n_theta (cos, sin) of the bin centres theta_j = (j + 1/2) pi / n_theta
 *   win      half window: a point votes in theta bins j0 - win .. j0 + win
 *   acc      n_k x n_theta x n_rho uint votes (zeroed by the host)
 * Work-item (i, q): point i, strength q. Points whose L <= 0 (beyond a pole) do not vote. */
__kernel void hough_vote(__global const float4 *pts, const int n, const float2 center,
                         __global const float *ks, __global const float *radius, const int n_k,
                         const int n_theta, const int n_rho, __global const float2 *trig,
                         const int win, volatile __global uint *acc)
{
    const int i = get_global_id(0);
    const int q = get_global_id(1);
    if (i >= n || q >= n_k)
        return;
    const float4 p = pts[i];
    const float k = ks[q];
    const float2 d = (float2)(p.x, p.y) - center;
    const float lr = fma(k, dot(d, d), 1.0f);
    if (!(lr > 0.0f))
        return;
    const float inv = 1.0f / lr;
    const float2 u = d * inv;
    const float2 t = (float2)(-p.w, p.z);
    const float2 tc = t * inv - (2.0f * k * inv * inv * dot(d, t)) * d;
    float2 nc = (float2)(tc.y, -tc.x);
    /* theta in [0, pi): the normal's sign is irrelevant to the line */
    nc = nc.y < 0.0f || (nc.y == 0.0f && nc.x < 0.0f) ? -nc : nc;
    const float theta = atan2(nc.y, nc.x);
    /* clamped: theta is in [0, pi] for finite input (the host refuses other) */
    const int j0 = clamp((int)(theta * ((float)n_theta / M_PI_F)), 0, n_theta - 1);
    const float bins = (float)n_rho / (2.0f * radius[q]);
    volatile __global uint *slice = acc + (size_t)q * n_theta * n_rho;
    for (int o = -win; o <= win; ++o) {
        const int jr = j0 + o;
        const int j = jr + (jr < 0 ? n_theta : 0) - (jr >= n_theta ? n_theta : 0);
        /* bin j holds lines of normal angle theta_j in [0, pi): rho = u . n_j wherever the
         * window came from (a window crossing 0 / pi simply continues on the other side) */
        const float rho = dot(u, trig[j]);
        const int b = clamp((int)floor(fma(rho, bins, 0.5f * (float)n_rho)), 0, n_rho - 1);
        atomic_inc(&slice[j * n_rho + b]);
    }
}

/* Local maxima of the accumulators, smoothed along rho: the value of cell (q, j, b) is
 * V = acc[b - 1] + acc[b] + acc[b + 1] (the votes of a line whose points straddle a bin border
 * count whole). A cell with V >= min_votes is a maximum when it beats its eight neighbours in
 * the strict order (V, then the smaller index), theta neighbours wrapping across 0 / pi with
 * rho mirrored (b -> n_rho - 1 - b); cells within two bins of the rho border are never maxima.
 * Arguments: acc, n_k, n_theta, n_rho as hough_vote; min_votes; capacity;
 *   peaks (capacity uint4): (q, j, b, V); count (one uint, zeroed by the host; may exceed
 *   capacity, the host then retries with more room); strip: cells per work-item.
 * Work-item (s, j, q): the cells b = 2 + s strip ... 2 + (s + 1) strip - 1 of row (q, j), their
 * smoothed values by a running sum (one read per cell; the neighbours are read only for a cell
 * of min_votes or more). */
inline uint smoothed(__global const uint *slice, const int cell)
{
    return slice[cell - 1] + slice[cell] + slice[cell + 1];
}

/* Whether cell (j, b) of value v loses to one of its eight neighbours (see above). */
inline int beaten_at(__global const uint *slice, const int n_theta, const int n_rho,
                     const int j, const int b, const uint v)
{
    const int me = j * n_rho + b;
    int beaten = 0;
    for (int dj = -1; dj <= 1; ++dj) {
        const int jr = j + dj;
        const int wrap = jr < 0 || jr >= n_theta;
        const int jj = jr < 0 ? jr + n_theta : (jr >= n_theta ? jr - n_theta : jr);
        for (int db = -1; db <= 1; ++db) {
            const int bb = wrap ? n_rho - 1 - (b + db) : b + db;
            const int other = jj * n_rho + bb;
            const uint vo = smoothed(slice, other);
            beaten |= (other != me) & ((vo > v) | ((vo == v) & (other < me)));
        }
    }
    return beaten;
}

__kernel void hough_peaks(__global const uint *acc, const int n_k, const int n_theta,
                          const int n_rho, const uint min_votes, const uint capacity,
                          __global uint4 *peaks, volatile __global uint *count,
                          const int strip)
{
    const int s = get_global_id(0), j = get_global_id(1), q = get_global_id(2);
    const int b0 = 2 + s * strip;
    const int b1 = min(b0 + strip, n_rho - 2);
    if (b0 >= b1 || j >= n_theta || q >= n_k)
        return;
    __global const uint *slice = acc + (size_t)q * n_theta * n_rho;
    __global const uint *row = slice + (size_t)j * n_rho;
    uint v = row[b0 - 2] + row[b0 - 1] + row[b0];     /* advanced to b0 below */
    for (int b = b0; b < b1; ++b) {
        v += row[b + 1] - row[b - 2];                  /* acc[b - 1] + acc[b] + acc[b + 1] */
        if (v < min_votes || beaten_at(slice, n_theta, n_rho, j, b, v))
            continue;
        const uint slot = atomic_inc(count);
        if (slot < capacity)
            peaks[slot] = (uint4)((uint)q, (uint)j, (uint)b, v);
    }
}

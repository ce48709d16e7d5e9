/* plane_map.cl -- the map of a subsampled (chroma) plane of a video frame, from the luma map.
 *
 * Needs: no build options (sizes, subsampling and siting are arguments).
 * Kernel: scale_map -- see its argument list.
 * Convention: pixel (0, 0) is the centre of the top-left pixel of a plane, x right, y down;
 * maps are row-major float2, map[y, x] = source (x, y), NaN where none.
 * Precision: float32 (the maps are float32).
 */
/* Map of a subsampled plane (docs/conventions.md, "Chroma siting"). Chroma sample (i, j) sits
 * at luma position (sx i + ox, sy j + oy); its source is the luma map there (bilinear in the
 * luma map, linear extrapolation past the last row/column, a zero-weight neighbour ignored so
 * that co-sited samples read the luma entry itself), taken back to chroma coordinates:
 * ((X - ox) / sx, (Y - oy) / sy). NaN where a contributing luma entry is NaN.
 * Arguments:
 *   lmap           float2 luma map, w_l * h_l, row-major
 *   cmap           out, float2 map of the plane, w_c * h_c, row-major
 *   sub            (sx, sy) subsampling factors (1 or 2)
 *   off            (ox, oy) siting offset of chroma sample (0, 0), luma pixels
 */
inline float2 lerp_map(const float2 a, const float2 b, const float t)
{
    return (t == 0.0f) ? a : a + t * (b - a);
}

__kernel void scale_map(__global const float2 *lmap, const int w_l, const int h_l,
                        __global float2 *cmap, const int w_c, const int h_c,
                        const int2 sub, const float2 off)
{
    const int i = get_global_id(0), j = get_global_id(1);
    if (i >= w_c || j >= h_c)
        return;
    const float px = (float)(sub.x * i) + off.x, py = (float)(sub.y * j) + off.y;
    const int x0 = clamp((int)floor(px), 0, max(w_l - 2, 0));
    const int y0 = clamp((int)floor(py), 0, max(h_l - 2, 0));
    const int x1 = min(x0 + 1, w_l - 1), y1 = min(y0 + 1, h_l - 1);
    const float tx = (x1 == x0) ? 0.0f : px - (float)x0;
    const float ty = (y1 == y0) ? 0.0f : py - (float)y0;
    const float2 top = lerp_map(lmap[y0 * w_l + x0], lmap[y0 * w_l + x1], tx);
    const float2 bot = lerp_map(lmap[y1 * w_l + x0], lmap[y1 * w_l + x1], tx);
    const float2 s = lerp_map(top, bot, ty);
    cmap[j * w_c + i] = (float2)((s.x - off.x) / (float)sub.x, (s.y - off.y) / (float)sub.y);
}

"""kernels/planes.cl and PlaneEngine against their numpy twins (gpudist.reference), chroma
siting, fill colours, and Undistorter.frames.

Tolerances: the fixed-point kernel equals its integer twin exactly; against the float64
reference on the same float32 map it is within 1 level (the map is rounded to 1/1024 px, and
the kernel rounds half up where the reference rounds half to even); cubic (float32
arithmetic) within 1 level; chroma maps within 1e-5 px of the float64 twin.
"""
import numpy as np
import pytest

av = pytest.importorskip("av")

from gpudist import RadialModel, Undistorter, reference as ref  # noqa: E402
from gpudist.video import PlaneEngine  # noqa: E402
from gpudist.video.formats import fill_values, layout, siting_offset  # noqa: E402
from helpers import planes_of  # noqa: E402


def _frame(lay, w, h, rng):
    """A random av.VideoFrame of layout ``lay`` and its planes as (h, w, C) arrays."""
    f = av.VideoFrame(w, h, lay.name)
    planes = []
    top = (1 << lay.bits) - 1
    for p in lay.planes:
        pw, ph = p.size(w, h)
        dt = np.uint8 if p.itemsize == 1 else np.uint16
        a = np.frombuffer(f.planes[p.index], dt).reshape(ph, -1)
        vals = (rng.integers(0, top + 1, (ph, pw * p.channels)) << lay.lsb_shift).astype(dt)
        a[:, :pw * p.channels] = vals
        planes.append(vals.reshape(ph, pw, p.channels))
    return f, planes


CASES = [("yuv420p", (67, 45), "linear"), ("yuv420p", (64, 32), "nearest"),
         ("nv12", (66, 35), "linear"), ("yuv420p10le", (51, 31), "linear"),
         ("p010le", (40, 22), "linear"), ("yuv422p", (48, 30), "linear"),
         ("yuv444p", (40, 30), "nearest"), ("gray", (33, 17), "linear"),
         ("gbrp", (30, 20), "linear"), ("yuv420p", (67, 45), "cubic"),
         ("nv12", (40, 24), "cubic"), ("yuv422p10le", (30, 20), "cubic"),
         # tiny frames: chroma planes of 1 or 2 samples a side, every tap near a border
         ("yuv420p", (3, 3), "cubic"), ("nv12", (2, 2), "linear"),
         ("yuv420p10le", (5, 2), "cubic"), ("yuv420p", (2, 5), "nearest")]


@pytest.mark.parametrize("fmt,size,interp", CASES)
def test_plane_kernels_match_twins(fmt, size, interp, rng):
    w, h = size
    model = RadialModel((w / 2 + 1.3, h / 2 - 0.7), [1, 0, 3e-4 * (64 / w) ** 2])
    u = Undistorter(model, size, interpolation=interp, fill=(10, 200, 30), output="fit")
    eng = PlaneEngine(u, fmt)
    lay = layout(fmt)
    frame, planes = _frame(lay, w, h, rng)
    frame.pts = 7
    out = eng(frame)
    assert out.pts == 7 and out.format.name == fmt and (out.width, out.height) == size
    got = planes_of(out, lay)
    maps = eng.plane_maps()
    luma = u.map
    for k, (p, pmap) in enumerate(maps):
        pw, ph = p.size(w, h)
        if (p.shift_x, p.shift_y) != (0, 0):
            twin = ref.scale_map(luma, (pw, ph), (1 << p.shift_x, 1 << p.shift_y),
                                 siting_offset(eng.siting, p.shift_x, p.shift_y))
            np.testing.assert_array_equal(np.isnan(twin), np.isnan(pmap))
            assert np.nanmax(np.abs(twin - pmap)) < 1e-5
        else:
            np.testing.assert_array_equal(pmap, luma)
        fill = eng.fills[k]
        if interp != "cubic":
            exact = ref.remap_plane_fixed(planes[k], pmap, fill=fill,
                                          nearest=interp == "nearest")
            np.testing.assert_array_equal(got[k], exact)
        flt = ref.to_dtype(ref.remap(planes[k], pmap, interp, fill=np.array(fill, float)),
                           got[k].dtype)
        diff = np.abs(flt.astype(np.int64) - got[k].astype(np.int64))
        scale = 1 << lay.lsb_shift
        assert diff.max() <= scale, (p.component, diff.max())
        # an empty border exists (output="fit": sources beyond the frame) and holds the fill
        mx, my = pmap[..., 0], pmap[..., 1]
        with np.errstate(invalid="ignore"):
            empty = ~((mx > -2) & (mx < pw + 1) & (my > -2) & (my < ph + 1))
        assert np.all(got[k][empty] == np.array(fill))


@pytest.mark.parametrize("output", ["same", "fit"])
def test_chroma_lands_where_luma_does(output):
    """The same blob drawn in luma and (at the chroma sample positions of the left siting)
    in chroma comes out at the same place in both, to a small fraction of a pixel; with a
    scaled output grid (fit) too. (A wrong siting moves chroma by only (step - 1) / 4 px here:
    test_chroma_map_follows_the_model tells the conventions apart.)"""
    w, h = 160, 96
    model = RadialModel((80.5, 47.5), [1, 0, 2.5e-5])
    u = Undistorter(model, (w, h), output=output)
    eng = PlaneEngine(u, "yuv420p")
    cx, cy, sigma = 112.3, 65.6, 4.0

    def blob(x, y):
        return 16 + 200 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma ** 2))

    f = av.VideoFrame(w, h, "yuv420p")
    ys, xs = np.mgrid[0:h, 0:w].astype(float)
    np.frombuffer(f.planes[0], np.uint8).reshape(h, -1)[:, :w] = np.rint(blob(xs, ys))
    ox, oy = siting_offset("left", 1, 1)
    cj, ci = np.mgrid[0:h // 2, 0:w // 2].astype(float)
    lx, ly = 2 * ci + ox, 2 * cj + oy                  # luma position of each chroma sample
    for k in (1, 2):
        np.frombuffer(f.planes[k], np.uint8).reshape(h // 2, -1)[:, :w // 2] = np.rint(
            blob(lx, ly))
    out = eng(f)
    y = np.frombuffer(out.planes[0], np.uint8).reshape(h, -1)[:, :w].astype(float)
    cb = np.frombuffer(out.planes[1], np.uint8).reshape(h // 2, -1)[:, :w // 2].astype(float)

    def centroid(img, gx, gy, near):
        wgt = np.clip(img - 16, 0, None) * (np.hypot(gx - near[0], gy - near[1]) < 14)
        return np.array([(wgt * gx).sum(), (wgt * gy).sum()]) / wgt.sum()

    peak = np.unravel_index(np.argmax(y), y.shape)
    c_luma = centroid(y, xs, ys, (peak[1], peak[0]))
    c_chroma = centroid(cb, lx, ly, c_luma)
    # the blob moved (the model is not the identity) ...
    assert np.hypot(*(c_luma - [cx, cy])) > 0.8
    # ... and both planes agree on where to
    assert np.hypot(*(c_luma - c_chroma)) < 0.1


@pytest.mark.parametrize("fmt,siting", [("yuv420p", None), ("yuvj420p", None),
                                        ("nv12", "topleft"), ("yuv422p", None)])
def test_chroma_map_follows_the_model(fmt, siting):
    """Each chroma sample's source, from the model itself: the sample sits at luma position
    P = (sx i + ox, sy j + oy) of the output grid, its distorted source X = model inverse at
    origin + step P, its chroma coordinate ((X - ox) / sx, (Y - oy) / sy). The device map
    (interpolated from the luma map) matches to 0.01 px, while the other siting would miss
    by more: the test tells the conventions apart."""
    w, h = 96, 64
    model = RadialModel((47.5, 31.5), [1, 0, 6e-5])
    u = Undistorter(model, (w, h), output="fit")
    eng = PlaneEngine(u, fmt, chroma_siting=siting)
    (p, cmap), = [(p, m) for p, m in eng.plane_maps() if p.shift_x or p.shift_y][:1]
    sx, sy = 1 << p.shift_x, 1 << p.shift_y
    cw, ch = p.size(w, h)

    def exact(sit):
        ox, oy = siting_offset(sit, p.shift_x, p.shift_y)
        jj, ii = np.mgrid[0:ch, 0:cw].astype(float)
        pts = np.column_stack([(sx * ii + ox).ravel(), (sy * jj + oy).ravel()])
        src = model.distort_points(u.origin + u.step * pts)
        return ((src - [ox, oy]) / [sx, sy]).reshape(ch, cw, 2)

    err = np.abs(cmap - exact(eng.siting))
    assert np.nanmax(err) < 0.01
    other = "center" if eng.siting != "center" else "left"
    assert np.nanmax(np.abs(cmap - exact(other))) > 0.03


def test_fill_colour_is_converted_to_yuv():
    lay = layout("yuv420p")
    # BT.601 limited range: black, white and red
    assert fill_values(lay, (0, 0, 0), height=480) == [(16,), (128,), (128,)]
    assert fill_values(lay, (255, 255, 255), height=480) == [(235,), (128,), (128,)]
    assert fill_values(lay, (255, 0, 0), height=480) == [(81,), (90,), (240,)]
    # BT.709 (HD), 10-bit, full-range JPEG formats, NV12 pairs, P010's high bits
    assert fill_values(lay, (255, 0, 0), height=1080) == [(63,), (102,), (240,)]
    assert fill_values(layout("yuv420p10le"), (0, 0, 0)) == [(64,), (512,), (512,)]
    assert fill_values(layout("yuvj420p"), (255, 255, 255)) == [(255,), (128,), (128,)]
    assert fill_values(layout("nv12"), (0, 0, 0)) == [(16,), (128, 128)]
    assert fill_values(layout("p010le"), (0, 0, 0)) == [(64 << 6,), (512 << 6, 512 << 6)]
    # the engine writes them where there is no source (output="fit" of a strong pincushion
    # leaves the middle of each edge empty)
    w, h = 64, 48
    u = Undistorter(RadialModel((32, 24), [1, 0, 4e-4]), (w, h), fill=(255, 0, 0),
                    output="fit")
    out = PlaneEngine(u, "yuv420p")(av.VideoFrame(w, h, "yuv420p"))
    y, cb, cr = (np.frombuffer(out.planes[k], np.uint8).reshape(s[1], -1)[:, :s[0]]
                 for k, s in enumerate([(w, h), (w // 2, h // 2), (w // 2, h // 2)]))
    assert (y[0, w // 2], cb[0, w // 4], cr[0, w // 4]) == (81, 90, 240)
    assert (y[h // 2, 0], cb[h // 4, 0], cr[h // 4, 0]) == (81, 90, 240)


def test_engine_refuses_wrong_frames():
    u = Undistorter(RadialModel((16, 8), [1, 0, 1e-4]), (32, 16))
    eng = PlaneEngine(u, "yuv420p")
    with pytest.raises(ValueError, match="yuv420p, got nv12"):
        eng(av.VideoFrame(32, 16, "nv12"))
    with pytest.raises(ValueError, match="32x16, got 34x16"):
        eng(av.VideoFrame(34, 16, "yuv420p"))
    with pytest.raises(TypeError, match="av.VideoFrame"):
        eng(np.zeros((16, 32), np.uint8))
    with pytest.raises(ValueError, match="native planar formats"):
        PlaneEngine(u, "rgb24")
    with pytest.raises(ValueError, match="RGB colour"):
        PlaneEngine(Undistorter(RadialModel((16, 8), [1, 0, 1e-4]), (32, 16), fill=300),
                    "yuv420p")


def test_frames_streams_in_order_and_reraises(rng):
    u = Undistorter(RadialModel((20, 15), [1, 0, 1e-4]), (40, 30))
    frames = [rng.integers(0, 256, (30, 40, 3), dtype=np.uint8) for _ in range(7)]
    outs = list(u.frames(iter(frames)))
    assert len(outs) == 7
    for o, f in zip(outs, frames):
        np.testing.assert_array_equal(o, u(f))
    assert len({id(o) for o in outs}) == 7             # fresh arrays, safe to keep

    def bad():
        yield frames[0]
        yield np.zeros((5, 5), np.uint8)                # wrong size: the engine refuses

    gen = u.frames(bad())
    next(gen)
    with pytest.raises(ValueError, match="40x30"):
        next(gen)


@pytest.mark.parametrize("fmt,interp", [("yuv420p", "linear"), ("nv12", "cubic"),
                                        ("yuv420p10le", "nearest")])
def test_in_place_and_download_paths_agree(fmt, interp, rng):
    """Writing into the output frame in place (host-unified devices) and downloading from
    device planes (the other devices) give the same frame; odd sizes, padded lines."""
    w, h = 75, 41
    u = Undistorter(RadialModel((37.2, 20.9), [1, 0, 2e-4]), (w, h), interpolation=interp)
    lay = layout(fmt)
    frame, _ = _frame(lay, w, h, rng)
    a = PlaneEngine(u, fmt, zero_copy=True)(frame)
    b = PlaneEngine(u, fmt, zero_copy=False)(frame)
    for pa, pb in zip(planes_of(a, lay), planes_of(b, lay)):
        np.testing.assert_array_equal(pa, pb)


@pytest.mark.parametrize("zero_copy", [True, False])
def test_a_transfer_queue_gives_the_same_frames_in_order(zero_copy, rng):
    """Uploads and downloads on a queue of their own (a GPU's overlap of copy and compute),
    ordered by events: five distinct frames through two slots, all submitted before any wait
    (each slot reused while its last frame may be in flight), come out bit for bit as
    through one in-order queue, each frame its own."""
    w, h = 75, 41
    u = Undistorter(RadialModel((37.2, 20.9), [1, 0, 2e-4]), (w, h), interpolation="cubic")
    lay = layout("nv12")
    frames = [_frame(lay, w, h, rng)[0] for _ in range(5)]
    one = PlaneEngine(u, "nv12", zero_copy=zero_copy, transfer_queue=False)
    two = PlaneEngine(u, "nv12", zero_copy=zero_copy, transfer_queue=True, slots=2)
    assert two.transfer_queue is not two.queue and one.transfer_queue is one.queue
    expect = [planes_of(one(f), lay) for f in frames]
    pending = [two.submit(f) for f in frames]
    got = [planes_of(p.wait(), lay) for p in pending]
    for e, g in zip(expect, got):
        for pe, pg in zip(e, g):
            np.testing.assert_array_equal(pe, pg)
    assert any(not np.array_equal(a, b) for a, b in zip(expect[0], expect[1]))


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv420p10le"])
def test_block_kernel_stops_at_the_end_of_short_lines(fmt, rng):
    """remap_plane_block (16 pixels per work-item) writing in place into planes whose lines
    are as long as the plane is wide (67 and 34, not whole blocks): the pixels of the last
    block beyond a line's end are not written (the next line's first pixels, and after the
    last line a canary, keep their values), and the plane equals its integer twin."""
    from gpudist.video.planes import LOCAL_BLOCK
    import pyopencl as cl
    w, h = 67, 45
    u = Undistorter(RadialModel((w / 2 + 1.3, h / 2 - 0.7), [1, 0, 3e-4]), (w, h),
                    fill=(10, 200, 30), output="fit")
    eng = PlaneEngine(u, fmt, zero_copy=False)
    lay = layout(fmt)
    frame, planes = _frame(lay, w, h, rng)
    eng(frame)                                      # slot 0 now holds the frame's planes
    srcs, _ = eng._slots[0]
    dt = eng._dtype
    bits = 8 * dt.itemsize
    maps = eng.plane_maps()
    k = 0
    for g, (src, _) in zip(eng._geoms, eng._slots[0]):
        kern = eng._k("remap_plane_block", PIXEL_T="uchar" if bits == 8 else "ushort",
                      PIXEL_BITS=bits, CHANNELS=1, NPLANES=g.nplanes, WIDE_TAPS=1, GUARD=1)
        ow, oh = g.out_size
        canary = 77
        host = [np.full(ow * oh + 32, canary, dt) for _ in range(g.nplanes)]
        bufs = [cl.Buffer(eng.context, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR,
                          hostbuf=a) for a in host]
        d1 = bufs[-1]
        kern(eng.queue, (g.grid[0] // 16, g.grid[1]), LOCAL_BLOCK, src[0], src[-1],
             np.int32(g.stride_px), g.map_packed, bufs[0], d1, np.int32(ow),
             np.int32(g.grid[0]), np.int32(ow), np.int32(oh))
        for a, b in zip(host, bufs):
            cl.enqueue_copy(eng.queue, a, b)
            assert np.all(a[ow * oh:] == canary)
            p, pmap = maps[k]
            twin = ref.remap_plane_fixed(planes[k], pmap, fill=eng.fills[k])
            np.testing.assert_array_equal(a[:ow * oh].reshape(oh, ow), twin[..., 0])
            k += 1
